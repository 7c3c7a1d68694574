"""The compiled terminal sliding torque equals its Python reference (ANFTSM's and NFTSM's math).

``bipedctl.controllers.sliding.compiled_sliding_torque`` (``cpp/sliding.cpp``) makes the
same operations in the same order as :func:`terminal_sliding_torque`, one rounding each:
S and the adaptation drive |S| |ė|^(β−1) must be equal to the bit, NaN where the
reference has NaN; T_eq, T_au and Tθ go through D₀ products (BLAS in NumPy, Eigen here),
whose sums may round differently, and must agree to 1e-12 of their largest entry.
"""

from __future__ import annotations

import contextlib
import dataclasses

import numpy as np
import pytest
from conftest import THETA_PAPER_0

import bipedctl as bc
from bipedctl.compiled import core
from bipedctl.controllers.observation import Observation
from bipedctl.controllers.sliding import (
    SlidingTorque,
    SurfaceParameterWarning,
    TerminalSurface,
    compiled_sliding_torque,
    terminal_sliding_torque,
)
from bipedctl.errors import ControllerError
from bipedctl.model.nominal import NominalModel

pytestmark = pytest.mark.skipif(core() is None, reason="the compiled core is not built")

#: (α, β) of the paper's SSP and DSP surfaces, and of each floored power: β > 2 floors
#: |ė|^(2−β), α < 1 floors |e|^(α−1), β < 1 floors |ė|^(β−1).
EXPONENTS = {"ssp": (2.0, 5.0 / 3.0), "dsp": (2.0, 1.9), "beta>2": (2.0, 5.3),
             "alpha<1": (0.8, 0.9)}  # fmt: skip


def _surface(name: str) -> TerminalSurface:
    alpha, beta = EXPONENTS[name]
    floored = name in ("beta>2", "alpha<1")
    with pytest.warns(SurfaceParameterWarning) if floored else contextlib.nullcontext():
        return TerminalSurface(alpha, beta, 1.3, 0.7, 0.1, 0.01, name)


def _observations(robot: bc.Robot, phase: str, count: int) -> list[Observation]:
    """Random samples near the paper's posture; a third with some joints exactly on target."""
    rng = np.random.default_rng(20221304)
    coords = bc.StanceCoordinates(robot, "left")
    samples = []
    for k in range(count):
        theta = THETA_PAPER_0 + rng.uniform(-0.05, 0.05, 5)
        dtheta = rng.uniform(-1.0, 1.0, 5)
        theta_d = theta + rng.uniform(-0.05, 0.05, 5) * (rng.uniform(size=5) < 0.8)
        dtheta_d = dtheta + rng.uniform(-0.5, 0.5, 5) * (rng.uniform(size=5) < 0.8)
        if k % 3 == 0:  # e = 0 and ė = 0 on a joint: sign(0) = 0 in both
            theta_d[k % 5], dtheta_d[(k + 1) % 5] = theta[k % 5], dtheta[(k + 1) % 5]
        samples.append(Observation(
            0.001 * k, phase, "left", theta, dtheta, theta_d, dtheta_d,
            rng.uniform(-2.0, 2.0, 5), NominalModel(coords, theta, dtheta),
        ))  # fmt: skip
    return samples


def _assert_same(reference: SlidingTorque, compiled: SlidingTorque) -> None:
    np.testing.assert_array_equal(compiled.surface, reference.surface)
    np.testing.assert_array_equal(compiled.adaptation_drive, reference.adaptation_drive)
    for name in ("equivalent", "auxiliary", "torque"):
        expected, got = getattr(reference, name), getattr(compiled, name)
        scale = max(1.0, float(np.max(np.abs(expected))))
        assert np.max(np.abs(got - expected)) <= 1e-12 * scale, name


@pytest.mark.parametrize("phase", ["ssp", "dsp"])
@pytest.mark.parametrize("surface_name", list(EXPONENTS))
@pytest.mark.parametrize("boundary_layer", [None, 0.02])
def test_the_compiled_sliding_torque_is_the_reference_at_random_samples(
    robot: bc.Robot, phase: str, surface_name: str, boundary_layer: float | None
) -> None:
    """S and the drive to the bit, the torques to 1e-12, in both phases (h₀ and h̄₀)."""
    surface = _surface(surface_name)
    reaching = np.array([95.0, 90.0, 80.0, 95.0, 100.0])
    switching = np.array([0.01, 0.2, 0.05, 0.3, 0.01])
    for observation in _observations(robot, phase, 60):
        reference = terminal_sliding_torque(observation, surface, reaching, switching,
                                            boundary_layer)  # fmt: skip
        compiled = compiled_sliding_torque(observation, surface, reaching, switching,
                                           boundary_layer)  # fmt: skip
        _assert_same(reference, compiled)


def test_a_nan_reaches_the_same_entries(robot: bc.Robot) -> None:
    """A NaN in θ is not floored away: it reaches S and Tθ where it does in the reference."""
    observation = _observations(robot, "ssp", 1)[0]
    theta = observation.theta.copy()
    theta[2] = np.nan
    nan_observation = dataclasses.replace(observation, theta=theta)
    surface, gains = _surface("ssp"), np.full(5, 95.0)
    reference = terminal_sliding_torque(nan_observation, surface, gains, gains, None)
    compiled = compiled_sliding_torque(nan_observation, surface, gains, gains, None)
    assert np.isnan(reference.surface).tolist() == [False, False, True, False, False]
    np.testing.assert_array_equal(compiled.surface, reference.surface)
    np.testing.assert_array_equal(np.isnan(compiled.torque), np.isnan(reference.torque))


def test_an_overflowing_power_is_the_references_controller_error(robot: bc.Robot) -> None:
    """|e|^α beyond the largest float: the same ControllerError, naming the same e and ė."""
    observation = _observations(robot, "ssp", 1)[0]
    theta_d = observation.theta_d.copy()
    theta_d[3] = observation.theta[3] - 1e200
    diverged = dataclasses.replace(observation, theta_d=theta_d)
    surface, gains = _surface("ssp"), np.full(5, 95.0)
    with pytest.raises(ControllerError) as reference:
        terminal_sliding_torque(diverged, surface, gains, gains, None)
    with pytest.raises(ControllerError) as compiled:
        compiled_sliding_torque(diverged, surface, gains, gains, None)
    assert "e = 1e+200 rad" in str(reference.value)
    assert str(compiled.value) == str(reference.value)


@pytest.mark.parametrize("law", ["anftsm", "nftsm", "policy"])
@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_loop_computes_the_sliding_laws_on_its_own_backend(law: str, backend: str) -> None:
    """A compiled loop's sliding law (a policy's too) uses the twin; a Python loop the reference."""
    scenario = bc.load_scenario("paper")
    simulation = dataclasses.replace(scenario.simulation, backend=backend)
    loop = bc.closed_loop(dataclasses.replace(scenario, simulation=simulation), law)
    sliding_law = getattr(loop.controller, "law", loop.controller)
    expected = compiled_sliding_torque if backend == "compiled" else terminal_sliding_torque
    assert sliding_law._sliding_torque is expected
