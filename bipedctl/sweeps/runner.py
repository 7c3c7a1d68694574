"""Running a sweep on Dask distributed: resumable, fault-tolerant, with progress.

By default an embedded ``LocalCluster`` of processes runs the sweep (one worker
process per core, one thread each: a run holds the GIL); ``scheduler`` sends the
same tasks to an existing cluster. Each task is one run (:func:`run_one`): it
builds the scenario from the draw, simulates it and returns its metrics row;
a run that raises is a row with its error. Rows reach the store in part files as
they complete. A worker lost mid-run has its tasks rescheduled by Dask on
another worker; a re-run of the same results folder skips the run ids already
stored.
"""

from __future__ import annotations

import io
import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bipedctl.errors import BipedctlError
from bipedctl.sweeps.store import ResultStore
from bipedctl.sweeps.sweep_spec import (
    Run,
    SweepError,
    SweepSpec,
    apply_values,
    load_base,
    runs,
    spec_toml,
)

if TYPE_CHECKING:
    from bipedctl.outputs.summary import Summary

#: Rows are written as a part file at least this often [s] (and every PART_ROWS rows).
PART_INTERVAL_S = 10.0
PART_ROWS = 200


def run_one(
    run: Run, spec: SweepSpec, keep_trajectory: bool = False
) -> tuple[dict[str, Any], bytes | None]:
    """One run: its metrics row, and its ``trajectory.npz`` bytes if it fell or failed.

    Args:
        run: The run (id, draw, controller).
        spec: Its sweep.
        keep_trajectory: Return the trajectory of this run whatever its outcome.

    Returns:
        (row, npz bytes or None). Never raises for a failing run: its ``error``
        column says why (a bad draw, a controller failure, or a bug).
    """
    from bipedctl.errors import RunAborted
    from bipedctl.hybrid import simulate
    from bipedctl.outputs.metrics import headline_figures, summarize
    from bipedctl.scenarios.scenario import ControllerConfig

    started = time.perf_counter()
    row: dict[str, Any] = {"run_id": run.run_id, "sample": run.sample,
                           "controller": run.controller, **run.values}  # fmt: skip
    traj = None
    try:
        scenario = apply_values(load_base(spec), run.values, spec, f"run {run.run_id}")
        scenario = scenario.with_changes(controller=ControllerConfig(name=run.controller))
        try:
            traj = simulate(scenario)
        except RunAborted as exc:  # a failing controller: its samples still have metrics
            traj = exc.trajectory  # type: ignore[assignment]
            row["error"] = exc.problem
    except BipedctlError as exc:
        row.update(outcome="error", error=exc.problem)
    except Exception as exc:  # a bug, or a plug-in's: recorded, and the sweep goes on
        row.update(outcome="error", error=f"internal error: {exc!r}")
    if traj is not None:
        summary = summarize(traj)
        figures = headline_figures(summary)
        figures.update(mean_speed=summary["mean_speed"], sim_time=summary["sim_time"])
        walked = summary["outcome"] == "walked"
        row.update(
            outcome=summary["outcome"],
            walked=walked,
            fell=summary["fell"],
            physically_valid=summary["physically_valid"],
            success=walked and summary["physically_valid"],
            cause=_cause(summary),
            simulate_s=summary["wall_time"],
            **{name: figures[name] for name in spec.metrics},
        )
    else:
        row.update(walked=False, fell=False, physically_valid=False, success=False)
    row["run_s"] = time.perf_counter() - started
    npz = None
    if traj is not None and (keep_trajectory or (spec.trajectories.falls and not row["walked"])):
        buffer = io.BytesIO()
        traj.write_npz(buffer)
        npz = buffer.getvalue()
    return row, npz


def _cause(summary: Summary) -> str | None:
    """Why a run is not a success: the fall, the stop, or the first validity reason."""
    if summary.fell:
        return str(summary.fall_reason)
    if summary.stop_reason:
        return summary.stop_reason
    if summary.validity_reasons:
        return summary.validity_reasons[0]
    return None if summary.outcome == "walked" else summary.outcome


def execute(
    spec: SweepSpec,
    out: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
    on_client: Callable[[Any], None] | None = None,
) -> ResultStore:
    """Run every run of ``spec`` not yet in ``out``; returns the store.

    Args:
        spec: The sweep.
        out: Its results folder: created, or resumed if it holds the same sweep.
        scheduler: Address of a running Dask scheduler (``tcp://host:8786``);
            None starts a LocalCluster.
        workers: LocalCluster worker processes (default: one per core).
        progress: Show a progress bar (runs done, falls, ETA) on stderr.
        overwrite: Start afresh in a folder holding another sweep.
        on_client: Called with the Dask client once connected (tests use it).

    Raises:
        SweepError: ``out`` holds a different sweep (without ``overwrite``) or the
            scheduler cannot be reached.
        KeyboardInterrupt: After storing every row finished so far (resume later).
    """
    store = prepare_folder(spec, out, overwrite=overwrite)
    done = store.done_ids()
    todo = [run for run in runs(spec) if run.run_id not in done]
    if not todo:
        return store
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise SweepError(
            f"sweeps run on Dask distributed, which is not installed ({exc})",
            "pip install 'bipedctl[sweep]'",
        ) from exc

    cluster = None
    try:
        if scheduler is None:
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.CRITICAL,  # a worker's heartbeat at shutdown is no error
            )
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="20s")
    except OSError as exc:
        raise SweepError(
            f"cannot reach the Dask scheduler {scheduler!r}: {exc}",
            "start one (`dask scheduler`) and give its address, e.g. tcp://127.0.0.1:8786",
        ) from exc
    try:
        if on_client is not None:
            on_client(client)
        keys = [f"bipedctl-run-{spec.fingerprint}-{run.run_id}" for run in todo]
        futures = client.map(run_one, todo, spec=spec, key=keys, pure=False, retries=2)
        from dask.distributed import as_completed

        _collect(as_completed(futures, with_results=True), len(todo), store, out, progress)
        _store_outliers(spec, store, out, client)
    finally:
        with _quiet("distributed"):  # closing races heartbeats; they log tracebacks
            client.close()
            if cluster is not None:
                cluster.close()
    return store


@contextmanager
def _quiet(logger_name: str) -> Iterator[None]:
    """Silence a library's logger for the length of a block."""
    logger = logging.getLogger(logger_name)
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        logger.setLevel(level)


def execute_serial(spec: SweepSpec, out: Path, *, progress: bool = False) -> ResultStore:
    """:func:`execute` in this process, one run after another (the benchmark's reference)."""
    store = prepare_folder(spec, out)
    done = store.done_ids()
    todo = [run for run in runs(spec) if run.run_id not in done]
    results = ((None, run_one(run, spec)) for run in todo)
    _collect(results, len(todo), store, out, progress)
    _store_outliers(spec, store, out, None)
    return store


def prepare_folder(spec: SweepSpec, out: Path, *, overwrite: bool = False) -> ResultStore:
    """The results folder for ``spec``: new, or the same sweep's to resume.

    Raises:
        SweepError: ``out`` is a file, or holds another sweep (a different
            fingerprint) and ``overwrite`` is not set.
    """
    import shutil

    from bipedctl.sweeps.sweep_spec import read_spec_toml

    if out.exists() and not out.is_dir():
        raise SweepError(f"results folder '{out}' is a file", "give a folder with --out")
    marker = out / "sweep.toml"
    if marker.is_file():
        stored = read_spec_toml(marker.read_text(), str(marker))
        if stored.fingerprint != spec.fingerprint:
            if not overwrite:
                raise SweepError(
                    f"'{out}' holds the results of another sweep ('{stored.name}', fingerprint"
                    f" {stored.fingerprint}; this one is {spec.fingerprint})",
                    "give another --out, or add --overwrite to delete those results",
                )
            shutil.rmtree(out)
    elif out.is_dir() and any(out.iterdir()) and not overwrite:
        raise SweepError(
            f"'{out}' exists and holds no sweep.toml",
            "give another --out, or add --overwrite to delete what it holds",
        )
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(marker, spec_toml(spec).encode())
    return ResultStore(out, spec)


def _collect(
    results: Iterable[tuple[Any, tuple[dict[str, Any], bytes | None]]],
    total: int,
    store: ResultStore,
    out: Path,
    progress: bool,
) -> None:
    """Store rows as they arrive (part files), save fall trajectories, show progress."""
    from tqdm import tqdm

    rows: list[dict[str, Any]] = []
    seen: set[int] = set()
    falls = 0
    last_write = time.monotonic()
    bar = tqdm(total=total, unit="run", disable=not progress, dynamic_ncols=True)
    try:
        for _, (row, npz) in results:
            if row["run_id"] in seen:  # a retried task that had already reported
                continue
            seen.add(row["run_id"])
            rows.append(row)
            if not row["walked"]:
                falls += 1
            if npz is not None:
                _atomic_write(out / "trajectories" / f"run-{row['run_id']}.npz", npz)
            bar.update(1)
            bar.set_postfix(falls=falls, refresh=False)
            if len(rows) >= PART_ROWS or time.monotonic() - last_write > PART_INTERVAL_S:
                store.append(rows)
                rows, last_write = [], time.monotonic()
    finally:
        store.append(rows)  # also on Ctrl-C or an error: nothing finished is lost
        bar.close()


def _store_outliers(spec: SweepSpec, store: ResultStore, out: Path, client: Any) -> None:
    """Re-simulate the runs with the largest outlier metric and keep their trajectories."""
    count = spec.trajectories.outliers
    if count <= 0:
        return
    table = store.table()
    metric = spec.trajectories.outlier_metric
    if metric not in table.column_names:
        return
    values = np.array([np.nan if v is None else v for v in table.column(metric).to_pylist()])
    finite = np.flatnonzero(np.isfinite(values))
    ranked = finite[np.argsort(-values[finite], kind="stable")][:count]
    wanted = [int(table.column("run_id")[int(i)].as_py()) for i in ranked]
    missing = [i for i in wanted if not (out / "trajectories" / f"run-{i}.npz").is_file()]
    by_id = {run.run_id: run for run in runs(spec)}
    todo = [by_id[i] for i in missing if i in by_id]
    if client is None:
        results = [run_one(run, spec, True) for run in todo]
    else:
        results = client.gather(client.map(run_one, todo, spec=spec, keep_trajectory=True,
                                           pure=False))  # fmt: skip
    for row, npz in results:
        if npz is not None:
            _atomic_write(out / "trajectories" / f"run-{row['run_id']}.npz", npz)


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial-{os.getpid()}")
    partial.write_bytes(data)
    os.replace(partial, path)
