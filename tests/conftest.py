"""Shared fixtures: the seed robot, seeded random states, runs that several files read."""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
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


@pytest.fixture(scope="session")
def local_cluster() -> Iterator[Any]:
    """A local cluster of two workers, built as a sweep builds its own, for the session.

    Its start (two worker processes, each importing bipedctl when its first run
    comes) costs more than the small sweeps that use it; per module, it was
    started again each time a worker came back to the module.
    """
    # Imported here, not for every collection. Before the block: distributed loads its
    # defaults, which the block's end would delete, not restore, if loaded inside it.
    import dask.distributed

    from bipedctl.sweeps import runner

    with dask.config.set(QUIET_DASK):
        cluster = runner.local_cluster(2)
        try:
            yield cluster
        finally:
            cluster.close()


@pytest.fixture
def scheduler(local_cluster: Any) -> str:
    """The shared cluster's address once both its workers run (a test kills one)."""
    local_cluster.wait_for_workers(2, timeout=120)
    return local_cluster.scheduler_address


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tests on the shared cluster go to one xdist worker (``--dist loadgroup``).

    Else each worker that runs one starts a cluster of its own.
    """
    for item in items:
        if "scheduler" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("cluster"))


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
