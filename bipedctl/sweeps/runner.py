"""Running a sweep on Dask distributed: resumable, fault-tolerant, with progress.

By default an embedded ``LocalCluster`` of processes runs the sweep (one worker
process per core, one thread each: a run holds the GIL); ``scheduler`` sends the
same tasks to an existing cluster. Before the first run the client checks what
every run needs: the number of runs and the memory they take, and every draw's
scenario, built here once (:func:`plan_tasks`), so that a bad draw fails before
any computing. Each task is one run (:func:`run_one`): it simulates the scenario
it carries and returns its metrics row; a run that raises is a row with its
error. Rows reach the store in part files as they complete. A worker lost
mid-run has its tasks rescheduled by Dask on another worker; a re-run of the
same results folder skips the run ids already stored.

Dask, tqdm and the simulator are imported on first use: planning a sweep and reading
its store need none of them.
"""

from __future__ import annotations

import dataclasses
import io
import logging
import multiprocessing
import os
import shutil
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bipedctl.errors import BipedctlError, RunAborted
from bipedctl.outputs.run_folder import writer_lock
from bipedctl.provenance import __version__
from bipedctl.scenarios.scenario import ControllerConfig, Scenario
from bipedctl.sweeps.shipping import ShippedFiles, ship_controller, ship_robot, worker_report
from bipedctl.sweeps.store import ResultStore
from bipedctl.sweeps.sweep_spec import (
    Run,
    SweepError,
    SweepSpec,
    SweepWarning,
    apply_values,
    load_base,
    read_spec_toml,
    runs,
    spec_toml,
)

if TYPE_CHECKING:
    from bipedctl.outputs.summary import Summary

#: Rows are written as a part file at least this often [s] (and every PART_ROWS rows).
PART_INTERVAL_S = 10.0
PART_ROWS = 200

#: Client memory per planned run [bytes]: the run, its scenario, its Dask task (the
#: LocalCluster's scheduler lives in the client) and its result until stored. Measured:
#: 14 kB per run of ``paper-robustness`` at 20 000 runs; rounded up.
MEMORY_PER_RUN_BYTES = 20_000

#: A sweep may plan at most this fraction of the machine's available memory.
MEMORY_FRACTION = 0.5


@dataclass(frozen=True)
class Task:
    """One run as a worker receives it: everything it needs, built on the client.

    Attributes:
        run: The run (id, draw, controller).
        scenario: Its scenario: the base with the draw applied, under the run's
            controller (checked on the client: a worker reads no sweep or base file).
        robot: The robot's spec and URDF if the scenario names it by path (None: a
            shipped robot's name).
        controller: A file plug-in controller's source (None: imported by name).
    """

    run: Run
    scenario: Scenario
    robot: ShippedFiles | None = None
    controller: ShippedFiles | None = None

    def unpacked(self) -> Scenario:
        """The scenario with the shipped files written here and named (on the worker)."""
        scenario = self.scenario
        if self.robot is not None:
            scenario = dataclasses.replace(scenario, robot=self.robot.unpack())
        if self.controller is not None:
            controller = ControllerConfig(name=self.controller.unpack())
            scenario = dataclasses.replace(scenario, controller=controller)
        return scenario

    def restore(self, text: str) -> str:
        """``text`` with the worker's paths of the shipped files named as the client named them."""
        for shipped in (self.robot, self.controller):
            if shipped is not None:
                text = shipped.restore(text)
        return text


def plan_tasks(spec: SweepSpec, todo: list[Run]) -> list[Task]:
    """The tasks of ``todo``: every draw's scenario built once, here, before any run.

    A robot or controller named by a path is read here and shipped with the task
    (:mod:`bipedctl.sweeps.shipping`).

    Raises:
        SweepError: A draw the scenario refuses (a normal distribution's tail below
            a key's range, say), naming the sample, the parameter and the value.
        RobotNotFoundError, SpecError, URDFError: A robot that does not load.
    """
    base = load_base(spec)
    draws: dict[tuple[int, tuple[tuple[str, Any], ...]], Scenario] = {}
    robots: dict[str, ShippedFiles | None] = {}
    controllers = {name: ship_controller(name) for name in spec.controllers}
    tasks = []
    for run in todo:
        key = (run.sample, tuple(run.values.items()))
        if key not in draws:
            drawn = ", ".join(f"{name} = {value!r}" for name, value in run.values.items())
            draws[key] = apply_values(base, run.values, spec, f"sample {run.sample} ({drawn})")
        scenario = dataclasses.replace(draws[key], controller=ControllerConfig(name=run.controller))
        if Path(scenario.robot).suffix in (".toml", ".urdf"):  # as scenario_toml writes it
            scenario = dataclasses.replace(scenario, robot=str(Path(scenario.robot).resolve()))
        if scenario.robot not in robots:
            robots[scenario.robot] = ship_robot(scenario.robot)
        tasks.append(Task(run, scenario, robots[scenario.robot], controllers[run.controller]))
    return tasks


def check_memory(spec: SweepSpec) -> None:
    """Refuse a sweep whose planned runs would take more than half the available memory.

    Raises:
        SweepError: Naming the runs, the estimate and what the machine has.
    """
    available = available_memory_bytes()
    needed = spec.planned_runs * MEMORY_PER_RUN_BYTES
    if available is not None and needed > MEMORY_FRACTION * available:
        most = max(1, int(MEMORY_FRACTION * available / MEMORY_PER_RUN_BYTES)
                   // (spec.planned_runs // spec.samples))  # fmt: skip
        raise SweepError(
            f"sweep '{spec.name}' plans {spec.planned_runs:,} runs, about {_size(needed)} on"
            f" this machine ({_size(MEMORY_PER_RUN_BYTES)} each), and {_size(available)} are"
            " available",
            f"give at most {most:,} sample{'s' if most > 1 else ''} here, or run the sweep"
            " from a machine with more memory",
        )


def _size(count_bytes: float) -> str:
    """A byte count for people: kB, MB or GB."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6)):
        if count_bytes >= scale:
            return f"{count_bytes / scale:.1f} {unit}"
    return f"{count_bytes / 1e3:.0f} kB"


def available_memory_bytes() -> int | None:
    """The memory available to new processes (``MemAvailable``), or None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def run_one(
    task: Task, spec: SweepSpec, keep_trajectory: bool = False
) -> tuple[dict[str, Any], bytes | None]:
    """One run: its metrics row, and its ``trajectory.npz`` bytes if it fell or failed.

    Args:
        task: The run and its scenario.
        spec: Its sweep (the metrics kept, the trajectory policy).
        keep_trajectory: Return the trajectory of this run whatever its outcome.

    Returns:
        (row, npz bytes or None). Never raises for a failing run: its ``error``
        column says why (a controller that fails, a plug-in missing, or a bug).
    """
    from bipedctl.hybrid import simulate
    from bipedctl.outputs.metrics import headline_figures, summarize

    started = time.perf_counter()
    run = task.run
    row: dict[str, Any] = {"run_id": run.run_id, "sample": run.sample,
                           "controller": run.controller, **run.values}  # fmt: skip
    traj = None
    try:
        scenario = task.unpacked()
        try:
            traj = simulate(scenario)
        except RunAborted as exc:  # a failing controller: its samples still have metrics
            traj = exc.trajectory  # type: ignore[assignment]
            row["error"] = task.restore(exc.problem)
    except BipedctlError as exc:
        row.update(outcome="error", error=task.restore(exc.problem))
    except Exception as exc:  # a bug, or a plug-in's: recorded, and the sweep goes on
        row.update(outcome="error", error=task.restore(f"internal error: {exc!r}"))
    if traj is not None:
        record = traj.record  # the robot and scenario as the client names them
        robot = replace(record.robot, source=task.restore(record.robot.source))
        traj = replace(traj, record=replace(
            record, robot=robot, scenario_toml=task.restore(record.scenario_toml)
        ))  # fmt: skip
        summary = summarize(traj)
        figures = headline_figures(summary)
        figures.update(mean_speed=summary.mean_speed, sim_time=summary.sim_time)
        walked = summary.outcome == "walked"
        row.update(
            outcome=summary.outcome,
            walked=walked,
            fell=summary.fell,
            physically_valid=summary.physically_valid,
            success=walked and summary.physically_valid,
            cause=None if (cause := _cause(summary)) is None else task.restore(cause),
            simulate_s=summary.wall_time,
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


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep will do in its results folder, decided before anything is written.

    Attributes:
        out: The results folder.
        stored: Runs already stored there (resumed).
        tasks: The runs left, each with its scenario.
        replace: The folder holds another sweep's results, to delete (``overwrite``).
    """

    out: Path
    stored: int
    tasks: list[Task]
    replace: bool


def plan_sweep(spec: SweepSpec, out: Path, *, overwrite: bool = False) -> SweepPlan:
    """Check everything the sweep needs and list what is left, writing nothing.

    Raises:
        SweepError: ``out`` is a file or holds another sweep (without
            ``overwrite``), the runs need more memory than the machine has, or a
            draw's scenario is refused (:func:`plan_tasks`).
    """
    replace = _check_folder(spec, out, overwrite=overwrite)
    check_memory(spec)
    done = set() if replace else ResultStore(out, spec).done_ids()
    todo = [run for run in runs(spec) if run.run_id not in done]
    tasks = plan_tasks(spec, todo)
    ResultStore(out, spec).check_storable([task.run.values for task in tasks])
    return SweepPlan(out, len(done), tasks, replace)


def execute(
    spec: SweepSpec,
    out: Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    overwrite: bool = False,
    on_client: Callable[[Any], None] | None = None,
    plan: SweepPlan | None = None,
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
        plan: The plan of :func:`plan_sweep` if the caller made it already.

    Raises:
        SweepError: ``out`` holds a different sweep (without ``overwrite``), a
            check of :func:`plan_sweep` fails, or the scheduler cannot be reached.
        KeyboardInterrupt: After storing every row finished so far (resume later).
    """
    if multiprocessing.current_process().name != "MainProcess" and "__mp_main__" in sys.modules:
        raise SweepError(
            "a sweep was started while a Dask worker process imported the script that starts"
            " the sweep (a worker process imports its parent's main script)",
            _GUARD_FIX,
        )
    plan = plan or plan_sweep(spec, out, overwrite=overwrite)
    if not plan.tasks:
        return ResultStore(out, spec)
    try:
        import dask.distributed  # noqa: F401
    except ImportError as exc:
        raise SweepError(
            f"sweeps run on Dask distributed, which is not installed ({exc})",
            "pip install 'bipedctl[sweep]'",
        ) from exc
    with writer_lock(out):
        _run_plan(spec, plan, scheduler, workers, progress, on_client)
    return ResultStore(out, spec)


def _run_plan(
    spec: SweepSpec,
    plan: SweepPlan,
    scheduler: str | None,
    workers: int | None,
    progress: bool,
    on_client: Callable[[Any], None] | None,
) -> None:
    """:func:`execute`'s work once the folder is locked: start or join the cluster, run."""
    from dask.distributed import Client, as_completed

    store = _claim_folder(spec, plan)
    out = plan.out
    cluster = None
    try:
        if scheduler is None:
            cluster = local_cluster(workers)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="20s")
    except OSError as exc:
        raise SweepError(
            f"cannot reach the Dask scheduler {scheduler!r}: {exc}",
            "start one (`dask scheduler`) and give its address, e.g. tcp://127.0.0.1:8786",
        ) from exc
    try:
        _check_workers(client, plan.tasks)
        if on_client is not None:
            on_client(client)
        keys = [f"bipedctl-run-{spec.fingerprint}-{task.run.run_id}" for task in plan.tasks]
        futures = client.map(run_one, plan.tasks, spec=spec, key=keys, pure=False, retries=2)
        _collect(as_completed(futures, with_results=True), len(futures), store, out, progress)
        _store_outliers(spec, store, out, client)
    finally:
        with _quiet("distributed"):  # closing races heartbeats; they log tracebacks
            client.close()
            if cluster is not None:
                cluster.close()


_GUARD_FIX = (
    'in a script, put the sweep under `if __name__ == "__main__":` (docs/sweeps.md): the'
    " local cluster's worker processes import the script that starts them"
)


def local_cluster(workers: int | None) -> Any:
    """A LocalCluster of ``workers`` processes (default one per core), one thread each.

    Raises:
        SweepError: Its workers fail to start (a script without the ``__main__`` guard).
    """
    from dask.distributed import LocalCluster

    try:
        return LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            # No dashboard, but the scheduler's HTTP server (health, metrics) is always
            # started, by default on port 8787: two sweeps on one machine would compete.
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.CRITICAL,  # a worker's heartbeat at shutdown is no error
            preload=[__name__],  # dask_setup: the workers leave Ctrl-C to the client
        )
    except RuntimeError as exc:  # "Nanny failed to start.": the reason is in the worker
        raise SweepError(f"the local cluster's workers did not start ({exc})", _GUARD_FIX) from exc


def dask_setup(worker: Any) -> None:
    """Dask preload of the LocalCluster's workers: Ctrl-C and SIGTERM are the client's.

    A terminal's Ctrl-C reaches every process of its group: the workers would die
    mid-task printing tracebacks while the client is storing the finished rows and
    closing the cluster, which ends them in order. A worker whose client dies is
    ended by its nanny's pipe closing, so it needs no signal of its own.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _check_workers(client: Any, tasks: list[Task]) -> None:
    """Every connected worker runs this bipedctl and imports the controllers not shipped.

    Raises:
        SweepError: A worker without bipedctl, or without a controller's package.
    """
    by_name = sorted({task.run.controller for task in tasks if task.controller is None})
    try:
        reports = client.run(worker_report, by_name)
    except Exception as exc:  # whatever a worker without bipedctl raises, unpickling the call
        raise SweepError(
            f"the Dask workers cannot run bipedctl ({type(exc).__name__}: {exc})",
            f"install bipedctl {__version__} with its sweep extra in every worker's environment:"
            " pip install 'bipedctl[sweep]'",
        ) from exc
    for address, (version, problems) in sorted(reports.items()):
        if problems:
            raise SweepError(
                f"worker {address} cannot run the sweep: {problems[0]}",
                "install the controller's package on every worker, as here; or give the"
                " controller as a file, path/law.py:Class, which the tasks carry",
            )
        if version != __version__:
            warnings.warn(
                f"worker {address} runs bipedctl {version}, this client {__version__}: its"
                " runs may differ from this machine's",
                SweepWarning,
                stacklevel=3,
            )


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
    plan = plan_sweep(spec, out)
    with writer_lock(out):
        store = _claim_folder(spec, plan)
        results = ((None, run_one(task, spec)) for task in plan.tasks)
        _collect(results, len(plan.tasks), store, out, progress)
        _store_outliers(spec, store, out, None)
    return store


def _check_folder(spec: SweepSpec, out: Path, *, overwrite: bool = False) -> bool:
    """Whether ``out`` holds another sweep's results, to delete; raise if it may not.

    Raises:
        SweepError: ``out`` is a file, or holds another sweep (a different
            fingerprint) or other files, and ``overwrite`` is not set.
    """
    if out.exists() and not out.is_dir():
        raise SweepError(f"results folder '{out}' is a file", "give a folder with --out")
    marker = out / "sweep.toml"
    if marker.is_file():
        stored = read_spec_toml(marker.read_text(errors="replace"), str(marker))
        if stored.fingerprint == spec.fingerprint:
            return False
        if not overwrite:
            raise SweepError(
                f"'{out}' holds the results of another sweep ('{stored.name}', fingerprint"
                f" {stored.fingerprint}; this one is {spec.fingerprint})",
                "give another --out, or add --overwrite to delete those results",
            )
        return True
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise SweepError(
                f"'{out}' exists and holds no sweep.toml",
                "give another --out, or add --overwrite to delete what it holds",
            )
        return True
    return False


def _claim_folder(spec: SweepSpec, plan: SweepPlan) -> ResultStore:
    """Make the plan's folder the sweep's: delete what it replaces, write ``sweep.toml``."""
    out = plan.out
    if plan.replace:
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(out / "sweep.toml", spec_toml(spec).encode())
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
    todo = plan_tasks(spec, [by_id[i] for i in missing if i in by_id])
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
    try:
        partial.write_bytes(data)
        os.replace(partial, path)
    except BaseException:  # a full disk, Ctrl-C: no half-written file left behind
        partial.unlink(missing_ok=True)
        raise
