"""The feasibility layer: its QP answers, checked against the floating-base model.

Every check recomputes what the layer predicts with something independent: the
ground wrench of the returned torques from the full model with the feet held
(:class:`~bipedctl.plant.IdealPlant`, Pinocchio's constraintDynamics), the motion
from the reduced dynamics.
"""

from __future__ import annotations

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.actuation.feasibility_layer import FeasibilityLayer, FeasibilityStatus
from bipedctl.controllers import NominalModel
from bipedctl.plant import IdealPlant

MU = 0.7


@pytest.fixture(scope="module")
def footed() -> bc.Robot:
    return bc.load_robot("five_link").with_feet()


@pytest.fixture(scope="module")
def gait() -> bc.PaperGait:
    return bc.PaperGait()


def _states(gait: bc.PaperGait, phase: str, count: int, rng: np.random.Generator):
    """Reference states of the phase (consistent with its contacts), rates perturbed in SSP."""
    p = gait.resolved
    low, high = (
        (0.0, p.ssp_duration_s) if phase == "ssp" else (p.ssp_duration_s, gait.step_duration_s)
    )
    for tau in rng.uniform(low, high, count):
        k = gait.kinematics(np.array([tau]))
        dtheta = k.dtheta[0] + (rng.normal(0.0, 0.3, 5) if phase == "ssp" else 0.0)
        yield k.theta[0], dtheta


def _full_model_wrench(robot: bc.Robot, phase: str, theta, dtheta, u) -> np.ndarray:
    """(F_x, F_z, M) per foot down from the full model with those feet held flat."""
    coords = bc.StanceCoordinates(robot, "left")
    q, v = coords.to_generalized(theta, dtheta)
    plant = IdealPlant(robot)
    sides = ["left"] if phase == "ssp" else ["left", "right"]
    plant.hold(q, sides)
    plant.forward(q, v, coords.actuator_selection @ u)
    forces, moments = plant.foot_forces_N(), plant.foot_moments_Nm()
    if not robot.has_soles:  # a point foot's ground moment is its (virtual) ankle torque
        moments = moments + np.asarray(u)[[4, 5]]
    rows = [0] if phase == "ssp" else [0, 1]
    return np.column_stack((forces[rows], moments[rows]))


@pytest.mark.parametrize(
    ("robot_fixture", "phase"),
    [("footed", "dsp"), ("robot", "ssp")],
    ids=["soles-dsp", "point-ssp"],
)
def test_the_layer_predicts_the_full_models_ground_wrench(request, gait, rng, robot_fixture, phase):
    """DSP on soles; SSP on the seed robot's point feet (virtual ankle, no foot body to hold)."""
    robot = request.getfixturevalue(robot_fixture)
    layer = FeasibilityLayer(robot, robot.torque_limits_Nm(), MU)
    coords = bc.StanceCoordinates(robot, "left")
    for theta, dtheta in _states(gait, phase, 8, rng):
        model = NominalModel(coords, theta, dtheta)
        u = rng.normal(0.0, 20.0, 6)
        if phase == "ssp":
            u[5] = 0.0  # the swing ankle
        predicted = layer.ground_wrenches(phase, model, u)
        np.testing.assert_allclose(predicted, _full_model_wrench(robot, phase, theta, dtheta, u),
                                   atol=1e-7)  # fmt: skip


@pytest.mark.parametrize("phase", ["ssp", "dsp"])
def test_every_answer_meets_every_constraint(footed, gait, rng, phase):
    """Random commands, some far out: feasible answers meet every row to 1e-8."""
    layer = FeasibilityLayer(footed, footed.torque_limits_Nm(), MU)
    coords = bc.StanceCoordinates(footed, "left")
    fixed = {5: 0.3} if phase == "ssp" else None  # the swing foot's servo
    statuses = set()
    for theta, dtheta in _states(gait, phase, 25, rng):
        model = NominalModel(coords, theta, dtheta)
        T_theta = model.h + rng.normal(0.0, 40.0, 5)
        answer = layer.joint_torques(phase, model, T_theta, fixed)
        statuses.add(answer.status)
        assert np.all(np.abs(answer.u) <= footed.torque_limits_Nm() + 1e-12)
        if answer.status != FeasibilityStatus.INFEASIBLE:
            margins = layer.margins(phase, model, answer.u, fixed)
            assert min(margins.values()) >= -1e-8, min(margins, key=margins.get)
    assert FeasibilityStatus.MODIFIED in statuses


def test_a_deliverable_command_passes_unchanged(footed, rng):
    """Standing on both feet, a small command near gravity compensation is left alone."""
    layer = FeasibilityLayer(footed, footed.torque_limits_Nm(), MU)
    coords = bc.StanceCoordinates(footed, "left")
    theta = np.array([0.4390, 0.1291, 0.0, 0.4755, -0.055])
    model = NominalModel(coords, theta, np.zeros(5))
    for _ in range(5):
        T_theta = model.constrained_h + rng.normal(0.0, 2.0, 5)
        answer = layer.joint_torques("dsp", model, T_theta)
        assert answer.status == FeasibilityStatus.EXACT and answer.binding is None
        # The motion is Tθ's: B u − Tθ is a front-foot force Jᵀν (no motion).
        P = model.projector
        np.testing.assert_allclose(P @ (coords.actuation_matrix @ answer.u), P @ T_theta,
                                   atol=1e-9)  # fmt: skip


@pytest.mark.slow
def test_on_the_papers_double_support_both_feet_press_and_the_motion_is_kept(simulated):
    """The paper's DSP (its own split pulls, −236 N) needs no pull, only another split."""
    traj = simulated(bc.load_scenario("paper"))
    robot = bc.load_robot("five_link")  # the paper's point feet, virtual (stance) ankles
    layer = FeasibilityLayer(robot, np.full(6, np.inf), MU)
    dsp = np.flatnonzero(traj.phase == 1)
    assert traj.contact_forces_N[dsp, :, 1].min() < 0  # the paper's own split pulls
    for k in dsp:
        stance = ("left", "right")[traj.stance[k]]
        coords = bc.StanceCoordinates(robot, stance)
        model = NominalModel(coords, traj.theta[k], traj.dtheta[k])
        answer = layer.joint_torques("dsp", model, traj.T_theta[k])
        assert answer.status != FeasibilityStatus.INFEASIBLE
        wrenches = layer.ground_wrenches("dsp", model, answer.u)
        assert wrenches[:, 1].min() > 0.0
        P = model.projector
        np.testing.assert_allclose(P @ (coords.actuation_matrix @ answer.u),
                                   P @ traj.T_theta[k], atol=1e-8)  # fmt: skip


def test_an_impossible_command_gets_the_least_violation_and_names_what_binds(footed, rng):
    """5 N·m motors, the robot spinning at 8 rad/s: no torque keeps the foot from sliding."""
    limits = np.full(6, 5.0)
    layer = FeasibilityLayer(footed, limits, MU)
    coords = bc.StanceCoordinates(footed, "left")
    theta = np.array([0.055, -0.4755, 0.0, -0.1291, -0.4390])
    model = NominalModel(coords, theta, 8.0 * np.array([1.0, 1.0, 1.0, -1.0, -1.0]))
    fixed = {5: 0.0}
    answer = layer.joint_torques("ssp", model, model.h, fixed)
    assert answer.status == FeasibilityStatus.INFEASIBLE
    assert np.all(np.abs(answer.u) <= limits + 1e-12)  # the motors' limits stay hard
    margins = layer.margins("ssp", model, answer.u, fixed)
    worst = min(margins, key=margins.get)
    assert answer.binding == worst and "friction" in worst
    assert answer.violation == pytest.approx(-margins[worst], rel=1e-3)

    def squared_violation(u):
        values = np.array(list(layer.margins("ssp", model, u, fixed).values()))
        return float(np.square(np.minimum(values, 0.0)).sum())

    best = squared_violation(answer.u)
    for _ in range(300):  # no torque within the limits violates less
        u = rng.uniform(-limits, limits)
        u[5] = 0.0
        assert squared_violation(u) >= best * (1 - 1e-6)


def test_an_ankle_torque_beyond_the_sole_is_clipped_to_what_the_sole_carries(footed):
    layer = FeasibilityLayer(footed, footed.torque_limits_Nm(), MU)
    coords = bc.StanceCoordinates(footed, "left")
    model = NominalModel(coords, np.array([0.055, -0.4755, 0.0, -0.1291, -0.4390]), np.zeros(5))
    command = model.h + np.array([800.0, 0, 0, 0, 0])  # the paper's first sample asks ~800
    answer = layer.joint_torques("ssp", model, command, {5: 0.0})
    assert answer.status == FeasibilityStatus.MODIFIED
    assert abs(answer.u[4]) < 100.0  # far below the 800 N·m asked
    force_x, force_z, moment = layer.ground_wrenches("ssp", model, answer.u, {5: 0.0})[0]
    cop = -moment / force_z  # the sole's plane is the ankle's
    sole = footed.spec.sole
    assert sole.heel_m[0] + 0.01 - 1e-9 <= cop <= sole.toe_m[0] - 0.01 + 1e-9
    assert min(abs(cop - (sole.heel_m[0] + 0.01)), abs(cop - (sole.toe_m[0] - 0.01))) < 1e-9


@pytest.mark.parametrize(
    ("bad", "says"),
    [(np.nan, "not five finite numbers"), (1e308, "joint torques")],  # 1e308: overflows in u
    ids=["nan", "overflow"],
)
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # the 1e308 case's
def test_a_controller_returning_nan_is_stopped_before_the_plant_naming_it(monkeypatch, bad, says):
    from bipedctl.controllers import Controller

    class Broken(Controller):
        name = "broken"

        def reset(self) -> None:
            """Nothing."""

        def compute(self, observation):
            """The bad value after 5 ms."""
            return np.full(5, bad) if observation.t_s > 0.005 else observation.model.h

    stepped = []
    original = IdealPlant.step

    def spy(self, q, v, tau, dt_s):
        assert np.isfinite(tau).all(), "the plant was given a non-finite torque"
        stepped.append(1)
        return original(self, q, v, tau, dt_s)

    monkeypatch.setattr(IdealPlant, "step", spy)
    with pytest.raises(bc.ControllerError, match="controller 'broken'") as info:
        bc.simulate(bc.load_scenario("paper"), controller=Broken())
    assert "t = 0.0060 s" in str(info.value) and "ssp" in str(info.value)
    assert says in str(info.value)
    assert len(stepped) == 6  # samples 0..5, never the NaN one
