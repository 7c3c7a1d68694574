"""The results store: a Parquet dataset of one row per run, written in atomic part files.

A results folder holds ``sweep.toml`` (the sweep as run), ``runs/part-*.parquet``
(each written to a temporary name and renamed, so a killed sweep leaves only
complete parts), ``trajectories/run-<id>.npz`` for falls and outliers,
``summary.md`` and ``figures/``. Reading the store keeps the first row of every
run id (its first result: a row of a run that ended in an error gives way to a later
result), so a run a lost worker's retry repeated is counted once. A part that
cannot be read (truncated by a full disk, damaged by a copy) is moved to
``runs/damaged/``, never deleted, with a :class:`~bipedctl.sweeps.sweep_spec.SweepWarning`
naming it: the store goes on with the other parts, and a resume runs its runs again.
"""

from __future__ import annotations

import os
import time
import uuid
import warnings
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from bipedctl.sweeps.sweep_spec import RUN_COLUMNS, SweepError, SweepSpec, SweepWarning

_RUN_TYPES = {"run_id": pa.int64(), "sample": pa.int64(), "run_s": pa.float64(),
              "simulate_s": pa.float64(), "walked": pa.bool_(), "fell": pa.bool_(),
              "physically_valid": pa.bool_(), "success": pa.bool_()}  # fmt: skip

#: Columns every row has besides the parameters and the kept metrics (strings unless typed).
BASE_COLUMNS: list[tuple[str, pa.DataType]] = [
    (name, _RUN_TYPES.get(name, pa.string())) for name in RUN_COLUMNS
]


def schema(spec: SweepSpec) -> pa.Schema:
    """The table's columns: run fields, then each parameter, then the kept metrics."""
    columns = list(BASE_COLUMNS)
    for parameter in spec.parameters:
        columns.append((parameter.name, _parameter_type(parameter.kind, parameter.values)))
    columns += [(name, pa.int64() if name == "steps" else pa.float64()) for name in spec.metrics]
    return pa.schema(columns)


def _parameter_type(kind: str, values: Any) -> pa.DataType:
    if kind in ("uniform", "normal"):
        return pa.float64()
    if all(isinstance(v, bool) for v in values):
        return pa.bool_()
    if all(isinstance(v, str) for v in values):
        return pa.string()
    return pa.float64()


class ResultStore:
    """The Parquet part files of one results folder.

    Args:
        folder: The results folder (its ``runs/`` holds the parts).
        spec: The sweep (its columns).
    """

    def __init__(self, folder: Path, spec: SweepSpec) -> None:
        """Nothing is read until asked."""
        self.folder = folder
        self.parts = folder / "runs"
        self.schema = schema(spec)
        self._count = 0

    def append(self, rows: list[dict[str, Any]]) -> Path | None:
        """Write ``rows`` as one new part file (temporary name, then rename); None if empty."""
        if not rows:
            return None
        self.parts.mkdir(parents=True, exist_ok=True)
        self._count += 1  # the time orders parts; the random suffix keeps any two apart
        stamp = time.strftime("%Y%m%d-%H%M%S")
        name = f"part-{stamp}-{self._count:05d}-{uuid.uuid4().hex[:12]}.parquet"
        path = self.parts / name
        partial = self.parts / f".{name}.partial"
        columns = {field.name: [row.get(field.name) for row in rows] for field in self.schema}
        try:
            pq.write_table(pa.table(columns, schema=self.schema), partial)
            os.replace(partial, path)
        except OSError as exc:  # pyarrow's names no file: name the part
            partial.unlink(missing_ok=True)
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        except BaseException:  # Ctrl-C: no half-written part left behind
            partial.unlink(missing_ok=True)
            raise
        return path

    def check_storable(self, values: list[dict[str, Any]]) -> None:
        """Raise SweepError unless every draw's parameter ``values`` fit their columns.

        Called before the first run, so that no run is lost to a row the store refuses.
        """
        drawn = {name for row in values for name in row}
        for name in (field.name for field in self.schema if field.name in drawn):
            try:
                pa.array([row.get(name) for row in values], type=self.schema.field(name).type)
            except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, ValueError) as exc:
                raise SweepError(
                    f"the draws of parameter '{name}' do not fit its results column of type"
                    f" {self.schema.field(name).type} ({exc})",
                    "give the parameter values of one type, the type of the key it sets",
                ) from exc

    def table(self) -> pa.Table:
        """Every stored run, one row per run id (the first written), sorted by run id."""
        files = sorted(self.parts.glob("part-*.parquet")) if self.parts.is_dir() else []
        parts = [part for part in map(self._read, files) if part is not None]
        if not parts:
            return self.schema.empty_table()
        table = pa.concat_tables(parts)
        ids = table.column("run_id").to_pylist()
        first: dict[int, int] = {}
        for row, run_id in enumerate(ids):
            first.setdefault(run_id, row)
        table = table.take(sorted(first.values()))
        return table.sort_by("run_id")

    def _read(self, path: Path) -> pa.Table | None:
        """One part in the store's schema; None (and the part moved aside) if unreadable."""
        try:
            return pq.read_table(path).select(self.schema.names).cast(self.schema)
        except (pa.ArrowException, OSError, KeyError, ValueError) as exc:
            damaged = self.parts / "damaged" / path.name
            try:
                damaged.parent.mkdir(exist_ok=True)
                os.replace(path, damaged)
                where = f"moved to {damaged}"
            except OSError as move:
                where = f"left in place (moving it failed: {move.strerror or move})"
            warnings.warn(
                f"results part {path} cannot be read ({exc}); {where}. The other parts are"
                " used; resuming the sweep runs its runs again",
                SweepWarning,
                stacklevel=3,
            )
            return None

    def done_ids(self) -> set[int]:
        """Run ids with a stored row."""
        return set(self.table().column("run_id").to_pylist())
