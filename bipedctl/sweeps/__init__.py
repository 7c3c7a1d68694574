"""Robustness studies: a scenario over thousands of perturbed runs, on Dask.

::

    import bipedctl as bc
    table = bc.sweep("paper-robustness", "runs/robustness", samples=50)  # a pyarrow.Table
    table.to_pandas()                                                      # if pandas is there

Modules: :mod:`~bipedctl.sweeps.sweep_spec` (sweep files and their draws),
:mod:`~bipedctl.sweeps.runner` (Dask execution, resume, failures),
:mod:`~bipedctl.sweeps.store` (the Parquet results), :mod:`~bipedctl.sweeps.sweep_report`
(success rates, quantiles, figures). ``docs/sweeps.md`` has the details.

The runner (Dask), the store (pyarrow) and the report (matplotlib) are imported on
first use: loading a sweep file needs none of them.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from bipedctl.sweeps.sweep_spec import (
    SweepError,
    SweepSpec,
    SweepWarning,
    load_sweep,
    read_spec_toml,
    shipped_sweeps,
)

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = [
    "SweepError",
    "SweepSpec",
    "SweepWarning",
    "load_sweep",
    "report_sweep",
    "shipped_sweeps",
    "sweep",
]


def sweep(
    spec: str | Path | SweepSpec,
    out: str | Path,
    *,
    samples: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    overwrite: bool = False,
    report: bool = True,
) -> pa.Table:
    """Run (or resume) a sweep into the results folder ``out``; return its table.

    Args:
        spec: A shipped sweep's name, a sweep TOML path, or a :class:`SweepSpec`.
        out: The results folder (resumed if it holds the same sweep).
        samples: Override the sweep's number of draws.
        workers: Worker processes of the local cluster (default: one per core).
        scheduler: Address of an existing Dask scheduler instead of a local cluster.
        progress: Show a progress bar.
        overwrite: Delete a folder holding another sweep's results.
        report: Also write ``summary.md`` and ``figures/``.

    Returns:
        One row per run (``pyarrow.Table``; ``.to_pandas()`` for a DataFrame). A run
        that ended in an error has outcome "error" and its ``error``; a
        :class:`SweepWarning` says how many did (calling again retries them).

    Raises:
        SweepError: A check before the first run failed (the message names it).
    """
    from bipedctl.sweeps.runner import execute
    from bipedctl.sweeps.sweep_report import error_summary, write_report

    resolved = spec if isinstance(spec, SweepSpec) else load_sweep(spec)
    if samples is not None:
        resolved = resolved.with_samples(samples)
    store = execute(resolved, Path(out), scheduler=scheduler, workers=workers,
                    progress=progress, overwrite=overwrite)  # fmt: skip
    table = store.table()
    if report:
        write_report(table, resolved, Path(out))
    errors = error_summary(table)
    if errors is not None:
        warnings.warn(errors, SweepWarning, stacklevel=2)
    return table


def report_sweep(out: str | Path, map_over: tuple[str, str] | None = None) -> Path:
    """Rebuild ``summary.md`` and ``figures/`` of a results folder from its store alone.

    Raises:
        SweepError: ``out`` holds no sweep.toml.
    """
    from bipedctl.sweeps.store import ResultStore
    from bipedctl.sweeps.sweep_report import write_report

    folder = Path(out)
    marker = folder / "sweep.toml"
    if not marker.is_file():
        raise SweepError(
            f"'{folder}' holds no sweep.toml: not a sweep's results folder",
            "give the --out folder of a `bipedctl sweep` run",
        )
    spec = read_spec_toml(marker.read_text(errors="replace"), str(marker))
    return write_report(ResultStore(folder, spec).table(), spec, folder, map_over)
