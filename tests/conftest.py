"""Shared fixtures: the seed robot, seeded random states, runs that several files read."""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import bipedctl as bc

#: The paper's initial condition with the corrected θ4 (errata §3).
THETA_PAPER_0 = np.array([0.055, -0.4755, 0.0, -0.1291, -0.4390])


@pytest.fixture(scope="session")
def robot() -> bc.Robot:
    return bc.load_robot("five_link")


@pytest.fixture(scope="session")
def simulated() -> Callable[[bc.Scenario], bc.Trajectory]:
    """``bc.simulate(scenario)``, run once per scenario for the session: each call a deep copy.

    For tests that read a run; a test of how runs are made (two runs alike, a run
    stopped, the command line, one run made two ways) makes its own. A scenario is
    found by equality (every field, the description too), so only the same inputs
    share a run; the copy keeps what one test changes from every other.
    """
    runs: list[tuple[bc.Scenario, bc.Trajectory]] = []

    def simulated(scenario: bc.Scenario) -> bc.Trajectory:
        run = next((traj for known, traj in runs if known == scenario), None)
        if run is None:
            run = bc.simulate(scenario)
            runs.append((scenario, run))
        return copy.deepcopy(run)

    return simulated


#: Dask's monitors, which no test reads, polled seldom: the statistical profiler
#: (every 10 ms), the event-loop, system and memory monitors kept the idle shared
#: cluster at 15 % of a core (under 2 % with these).
QUIET_DASK = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}


class SharedCluster:
    """A local cluster of two workers, built as a sweep builds its own, for tests in a row.

    Its start (two worker processes, each importing bipedctl when its first run
    comes) costs more than the small sweeps that use it, so consecutive tests that
    ask for it (:func:`scheduler`) share one; it is closed after the last of them
    (:func:`pytest_runtest_teardown`): a process with its threads cannot fork a
    figure writer (``bipedctl.outputs.plots``).
    """

    def __init__(self) -> None:
        """No cluster until a test asks."""
        self._open = contextlib.ExitStack()
        self._cluster: Any = None

    def address(self) -> str:
        """The scheduler's address once both workers run (a test kills one); started if need be."""
        if self._cluster is None:
            # Imported here, not for every collection. Before the config: distributed loads
            # its defaults, which the config's end would delete, not restore, if loaded after.
            import dask.distributed

            from bipedctl.sweeps import runner

            self._open.enter_context(dask.config.set(QUIET_DASK))
            self._cluster = self._open.enter_context(contextlib.closing(runner.local_cluster(2)))
        self._cluster.wait_for_workers(2, timeout=120)
        return self._cluster.scheduler_address

    def close(self) -> None:
        """Close the cluster, if one runs, and restore Dask's configuration."""
        self._cluster = None
        self._open.close()


CLUSTER = SharedCluster()


def _on_cluster(item: pytest.Item | None) -> bool:
    return item is not None and "scheduler" in getattr(item, "fixturenames", ())


@pytest.fixture
def scheduler() -> str:
    """The shared cluster's address (:class:`SharedCluster`)."""
    return CLUSTER.address()


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tests on the shared cluster go to one xdist worker (``--dist loadgroup``).

    There they run in a row, on one cluster; else each worker starts its own. The
    group is test_plots' too, which comes first (collection order): see there.
    """
    for item in items:
        if _on_cluster(item):
            item.add_marker(pytest.mark.xdist_group("cluster"))


def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> None:
    """After the last of a row of tests on the shared cluster, close it."""
    if _on_cluster(item) and not _on_cluster(nextitem):
        CLUSTER.close()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20221304)


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A walking-like posture perturbed at random, and random rates."""
    theta = THETA_PAPER_0 + rng.uniform(-0.4, 0.4, 5)
    dtheta = rng.uniform(-2.0, 2.0, 5)
    return theta, dtheta


@pytest.fixture
def undrawn_figures(monkeypatch: pytest.MonkeyPatch) -> None:
    """Figures built but written as empty files, for a test that checks which are written."""
    from bipedctl.outputs import plots

    def undrawn(fig, path):
        path.touch()
        return path

    monkeypatch.setattr(plots, "save", undrawn)


@pytest.fixture(autouse=True)
def _signal_handlers_left_as_found():
    """A test leaves the signal handlers, and the ignored and blocked signals, as it found them.

    A SIGINT left ignored or blocked would be inherited by every command a later test
    starts, which would then not stop on Ctrl-C (the process's masks: Linux's /proc).
    """
    import signal
    from pathlib import Path

    status = Path("/proc/self/status")

    def state() -> tuple[dict[int, object], list[str]]:
        lines = status.read_text().splitlines() if status.exists() else []
        handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        return handlers, [line for line in lines if line.startswith(("SigIgn", "SigBlk"))]

    before = state()
    yield
    after = state()
    assert after == before, f"signal handlers or masks changed: {before} -> {after}"
