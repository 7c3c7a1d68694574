"""The HZD law's compiled torque equals its Python reference (``hzd_torque``).

``CompiledHzdTorque`` (``cpp/hzd.cpp``) makes the reference's operations in its order:
the phase s, the Bézier terms, J_y, y, ẏ, the decoupling matrix A = J_y D⁻¹ B_a, its
condition number and u = A⁻¹(...). Its solves are LU with partial pivoting (LAPACK's
gesv in NumPy) and its singular values come from Jacobi rotations (LAPACK's gesdd), so
the results agree to rounding: 1e-12 of each quantity's largest entry.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.compiled import core
from bipedctl.errors import ControllerError
from bipedctl.hzd.hzd_gait import HZDGait, load_gait
from bipedctl.hzd.output_linearization import CompiledHzdTorque, hzd_torque
from bipedctl.hzd.zero_dynamics import actuated_columns
from bipedctl.model import StanceCoordinates

pytestmark = pytest.mark.skipif(core() is None, reason="the compiled core is not built")

GAINS = (400.0, 40.0)  # the hzd law's default K_p [1/s²], K_d [1/s]


def _gait_and_coords(name: str) -> tuple[HZDGait, StanceCoordinates]:
    return load_gait(name), StanceCoordinates(bc.load_robot(name), "left")


def _states(gait: HZDGait, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """States near the gait's surface over the step and a little beyond it (s ∈ [−0.1, 1.1])."""
    rng = np.random.default_rng(20221304)
    states = []
    for _ in range(count):
        point = gait.constraints.surface(rng.uniform(-0.1, 1.1))
        theta = point.theta + rng.uniform(-0.05, 0.05, 5)
        dtheta = point.dtheta_ds * rng.uniform(0.3, 2.0) + rng.uniform(-0.5, 0.5, 5)
        states.append((theta, dtheta))
    return states


@pytest.mark.parametrize("name", ["rabbit", "bolt"])
def test_the_compiled_torque_is_the_reference_near_the_shipped_gaits(name: str) -> None:
    """Tθ, y, ẏ and cond(A) to 1e-12 of their largest entry, at 80 states of each gait."""
    gait, coords = _gait_and_coords(name)
    actuated = actuated_columns(coords)
    compiled = CompiledHzdTorque(gait.constraints)
    for theta, dtheta in _states(gait, 80):
        state = coords.evaluate(theta, dtheta)
        reference = hzd_torque(gait.constraints, actuated, theta, dtheta, state.D, state.h,
                               *GAINS, 1e6)  # fmt: skip
        got = compiled(actuated, theta, dtheta, state.D, state.h, *GAINS, 1e6)
        for label, expected, value in zip(("T_theta", "y", "dy", "condition"), reference, got,
                                          strict=True):  # fmt: skip
            expected, value = np.atleast_1d(expected), np.atleast_1d(value)
            scale = max(1.0, float(np.max(np.abs(expected))))
            assert np.max(np.abs(value - expected)) <= 1e-12 * scale, label


def test_a_decoupling_matrix_beyond_max_condition_is_the_references_error() -> None:
    """The same ControllerError, naming the same s and condition number."""
    gait, coords = _gait_and_coords("rabbit")
    actuated = actuated_columns(coords)
    theta, dtheta = _states(gait, 1)[0]
    state = coords.evaluate(theta, dtheta)
    arguments = (actuated, theta, dtheta, state.D, state.h, *GAINS, 1.0)  # cond(A) > 1 always
    with pytest.raises(ControllerError) as reference:
        hzd_torque(gait.constraints, *arguments)
    with pytest.raises(ControllerError) as compiled:
        CompiledHzdTorque(gait.constraints)(*arguments)
    assert "decoupling matrix is singular" in str(reference.value)
    assert str(compiled.value) == str(reference.value)


def test_an_exactly_singular_decoupling_matrix_is_answered_by_the_reference() -> None:
    """A = 0 (no actuated columns): cond(A) = ∞, and with no bound the reference's solve fails."""
    gait, coords = _gait_and_coords("rabbit")
    theta, dtheta = _states(gait, 1)[0]
    state = coords.evaluate(theta, dtheta)
    arguments = (np.zeros((5, 4)), theta, dtheta, state.D, state.h, *GAINS, np.inf)
    with pytest.raises(np.linalg.LinAlgError) as reference:
        hzd_torque(gait.constraints, *arguments)
    with pytest.raises(np.linalg.LinAlgError) as compiled:
        CompiledHzdTorque(gait.constraints)(*arguments)
    assert str(compiled.value) == str(reference.value)


def test_a_wrong_shape_is_refused_at_the_boundary_naming_the_argument() -> None:
    """The Release build has no Eigen asserts: a wrong size must fail before it is read."""
    gait, coords = _gait_and_coords("rabbit")
    theta, dtheta = _states(gait, 1)[0]
    state = coords.evaluate(theta, dtheta)
    compiled = CompiledHzdTorque(gait.constraints)
    with pytest.raises(ValueError, match=r"actuated has shape \(5, 3\), expected \(5, 4\)"):
        compiled(np.zeros((5, 3)), theta, dtheta, state.D, state.h, *GAINS)
    with pytest.raises(ValueError, match=r"dtheta has shape \(4,\), expected \(5,\)"):
        compiled(actuated_columns(coords), theta, dtheta[:4], state.D, state.h, *GAINS)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_loop_computes_the_hzd_law_on_its_own_backend(backend: str) -> None:
    """A compiled loop's hzd law uses the twin, a Python loop the reference."""
    scenario = bc.load_scenario("rabbit-hzd")
    simulation = dataclasses.replace(scenario.simulation, backend=backend)
    loop = bc.closed_loop(dataclasses.replace(scenario, simulation=simulation))
    loop.begin()
    loop.step()
    torque = loop.controller._torque
    assert torque is not None
    if backend == "compiled":
        assert isinstance(torque[1], CompiledHzdTorque)
    else:
        assert getattr(torque[1], "func", None) is hzd_torque
