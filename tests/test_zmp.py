"""ZMP (contact-force and whole-body forms), reference inverse dynamics, ``bipedctl gait``.

Independent references: the plant's constrained forward dynamics
(``IdealPlant.forward``, Pinocchio ``constraintDynamics``) for forces and
accelerations; Pinocchio's ``centerOfMass`` for c̈; the gait's analytic θ̈_d;
the arithmetic (S_L/2)/(T_S + T_D) for the walking speed.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import THETA_PAPER_0

from bipedctl.actuation import single_support_torques
from bipedctl.actuation.torque_maps import allocate_double_support
from bipedctl.cli.gait import add_gait_parser
from bipedctl.errors import GaitInfeasible
from bipedctl.gait import PaperGait
from bipedctl.gait.reference_analysis import ReferenceAnalysis, analyze_reference
from bipedctl.gait.zmp import ground_reaction, whole_body_zmp_x, zmp_x
from bipedctl.model import SIDES, Robot, other_side
from bipedctl.model.coordinates import T_SWITCH, StanceCoordinates
from bipedctl.plant import IdealPlant

#: Double-support posture (pre-swap labels): the end of DSP is T_SWITCH θ(0).
THETA_DSP = T_SWITCH @ THETA_PAPER_0
SAMPLES = 12


def _random_torques(
    rng: np.random.Generator, coords: StanceCoordinates, theta, dtheta, double: bool
) -> np.ndarray:
    """Posture-holding torques (θ̈ ≈ 0) plus a random ±8 N·m on every actuator in use.

    Without the holding part the knees buckle and the ground pulls the feet.
    """
    h = coords.evaluate(theta, dtheta).h
    if double:
        u = allocate_double_support(coords, theta, h)
    else:
        u = single_support_torques(coords, h)
    u += rng.uniform(-8.0, 8.0, 6)
    if not double:
        u[SIDES.index(coords.swing) + 4] = 0.0  # no ankle torque on a foot in the air
    return u


def _zmp_pair(
    robot: Robot, plant: IdealPlant, coords: StanceCoordinates, q, v, u, sides
) -> tuple[float, float]:
    """(contact-force ZMP, whole-body ZMP) of the plant's motion under u."""
    plant.hold(q, sides)
    ddq = plant.forward(q, v, coords.actuator_selection @ u)
    in_contact = np.array([side in sides for side in SIDES])
    contact = zmp_x(
        plant.feet_positions_m(q)[None],
        plant.foot_forces_N()[None],
        u[None, 4:6],
        in_contact[None],
    )[0]
    return float(contact), whole_body_zmp_x(robot, q, v, ddq)


# -- whole-body form = contact-force form ------------------------------------------------


@pytest.mark.parametrize("stance", SIDES)
def test_whole_body_zmp_is_ankle_torque_zmp_in_single_support(robot, rng, stance):
    coords, plant = StanceCoordinates(robot, stance), IdealPlant(robot)
    for _ in range(SAMPLES):
        theta = THETA_PAPER_0 + rng.uniform(-0.15, 0.15, 5)
        dtheta = rng.uniform(-1.0, 1.0, 5)
        q, v = coords.to_generalized(theta, dtheta)
        u = _random_torques(rng, coords, theta, dtheta, double=False)
        contact, whole_body = _zmp_pair(robot, plant, coords, q, v, u, (stance,))
        force = plant.foot_forces_N()[SIDES.index(stance)]
        assert force[1] > 0
        foot_x = plant.feet_positions_m(q)[SIDES.index(stance), 0]
        ankle = u[SIDES.index(stance) + 4]
        assert contact == pytest.approx(foot_x - ankle / force[1], abs=1e-12)
        assert abs(ankle) > 1.0  # the ankle term matters: its sign is tested
        assert whole_body == pytest.approx(contact, abs=1e-9)


@pytest.mark.parametrize("rear", SIDES)
def test_whole_body_zmp_is_two_foot_centre_of_pressure_in_double_support(robot, rng, rear):
    coords, plant = StanceCoordinates(robot, rear), IdealPlant(robot)
    for _ in range(SAMPLES):
        theta = THETA_DSP + rng.uniform(-0.05, 0.05, 5)
        jacobian = coords.swing_foot(theta, np.zeros(5))[1]
        null = np.linalg.svd(jacobian)[2][2:].T
        dtheta = null @ null.T @ rng.uniform(-1.0, 1.0, 5)  # front foot at rest
        q, v = coords.to_generalized(theta, dtheta)
        u = _random_torques(rng, coords, theta, dtheta, double=True)  # both ankles loaded
        contact, whole_body = _zmp_pair(robot, plant, coords, q, v, u, SIDES)
        assert np.all(plant.foot_forces_N()[:, 1] > 0)
        assert whole_body == pytest.approx(contact, abs=1e-9)


def test_ground_reaction_is_the_sum_of_foot_forces_and_nan_in_free_fall(robot, rng):
    coords, plant = StanceCoordinates(robot, "left"), IdealPlant(robot)
    q, v = coords.to_generalized(THETA_DSP, np.zeros(5))
    u = _random_torques(rng, coords, THETA_DSP, np.zeros(5), double=True)
    plant.hold(q, SIDES)
    ddq = plant.forward(q, v, coords.actuator_selection @ u)
    reaction = ground_reaction(robot.model, q, v, ddq)  # a bare pin.Model works too
    np.testing.assert_allclose(reaction.force_N, plant.foot_forces_N().sum(axis=0), atol=1e-9)
    assert reaction.mass_kg == pytest.approx(robot.total_mass_kg)
    plant.hold(q, ())
    falling = plant.forward(q, v, np.zeros(robot.model.nv))
    assert np.isnan(whole_body_zmp_x(robot, q, v, falling))


# -- reference inverse dynamics -----------------------------------------------------------


@pytest.fixture(scope="module", params=["left", "right"])
def analysis(request) -> tuple[PaperGait, ReferenceAnalysis]:
    gait = PaperGait(first_stance=request.param)
    return gait, analyze_reference(gait)


def test_reference_torques_reproduce_the_reference_accelerations(analysis):
    gait, result = analysis
    coords, plant = StanceCoordinates(gait.robot, result.stance), IdealPlant(gait.robot)
    ddtheta_d = gait.kinematics(result.time_s).ddtheta
    boundary = int(np.flatnonzero(result.phase == "dsp")[0])
    picks = sorted({*range(0, len(result.time_s), 25), boundary - 1, boundary, -1})
    for phase in ("ssp", "dsp"):
        assert result.mask(phase).any()
        assert result.forward_residual[result.mask(phase)].max() < 1e-8
    for k in picks:
        q, v, u = result.q[k], result.v[k], result.u_Nm[k]
        sides = [s for s, on in zip(SIDES, result.in_contact[k], strict=True) if on]
        assert len(sides) == (1 if result.phase[k] == "ssp" else 2)
        plant.hold(q, sides)
        ddq = plant.forward(q, v, coords.actuator_selection @ u)
        np.testing.assert_allclose(ddq, result.a[k], atol=1e-8)
        np.testing.assert_allclose(coords.from_generalized(q, ddq)[1], ddtheta_d[k], atol=1e-8)


def test_double_support_forces_carry_the_robot_and_the_rear_ankle_is_free(analysis):
    gait, result = analysis
    model = gait.robot.model
    data = model.createData()
    rear_ankle = gait.robot.actuator_names.index(f"{result.stance}_ankle")
    swing_ankle = gait.robot.actuator_names.index(f"{other_side(result.stance)}_ankle")
    mass = gait.robot.total_mass_kg
    dsp, ssp = result.mask("dsp"), result.mask("ssp")
    for k in np.flatnonzero(dsp):
        pin.centerOfMass(model, data, result.q[k], result.v[k], result.a[k])
        com_acceleration = data.acom[0]
        assert result.contact_forces_N[k, :, 1].sum() == pytest.approx(
            mass * (com_acceleration[2] + 9.81), abs=1e-8
        )
        assert result.contact_forces_N[k, :, 0].sum() == pytest.approx(
            mass * com_acceleration[0], abs=1e-8
        )
    assert np.all(result.u_Nm[dsp, rear_ankle] == 0.0)
    assert np.all(result.u_Nm[ssp, swing_ankle] == 0.0)
    assert np.abs(result.u_Nm[dsp, swing_ankle]).max() > 1.0  # the front ankle does work
    assert result.min_normal_force_N("dsp") > 0  # R1: no foot pulls on the ground
    assert result.max_zmp_disagreement_m < 1e-9


def test_analysis_summary_numbers(analysis):
    gait, result = analysis
    p = gait.resolved
    assert result.walking_speed_mps == pytest.approx(0.3 / 0.7)
    assert result.min_reach_margin_m == gait.check().min_reach_margin_m
    low, high = result.zmp_range_m()
    assert low == pytest.approx(np.nanmin(result.zmp_x_m)) and low < high
    assert result.support_range_m("ssp") == pytest.approx((-0.05, 0.15))
    assert result.support_range_m("dsp") == pytest.approx((-0.05, p.step_length_m / 2 + 0.15))
    assert result.min_zmp_margin_m() == pytest.approx(
        np.nanmin(np.minimum(result.zmp_x_m - result.support_lower_m,
                             result.support_upper_m - result.zmp_x_m))
    )  # fmt: skip
    with pytest.raises(ValueError):
        result.mask("flight")  # type: ignore[arg-type]


def test_infeasible_gait_raises_unless_asked_not_to():
    gait = PaperGait(step_length_m=0.7)
    with pytest.raises(GaitInfeasible):
        analyze_reference(gait, dt_s=5e-3)
    result = analyze_reference(gait, dt_s=5e-3, require_feasible=False)
    assert not result.feasibility.feasible
    assert result.max_forward_residual > 1e-6  # the straight-leg stand-in breaks the contacts


# -- the command line ---------------------------------------------------------------------


def _run(argv: list[str], capsys) -> tuple[int, str]:
    parser = argparse.ArgumentParser(prog="bipedctl")
    add_gait_parser(parser.add_subparsers())
    args = parser.parse_args(argv)
    code = args.func(args)
    return code, capsys.readouterr().out


def _speed(out: str) -> float:
    match = re.search(r"walking speed: ([0-9.]+) m/s", out)
    assert match, out
    return float(match.group(1))


def test_gait_command_default_reports_speed_zmp_and_forces(capsys):
    code, out = _run(["gait"], capsys)
    assert code == 0
    assert "feasibility: OK" in out
    assert _speed(out) == pytest.approx((0.6 / 2) / (0.6 + 0.1), rel=1e-3)
    assert f"{_speed(out):.2f}" == "0.43"
    assert re.search(r"SSP: \[-?[0-9.]+, -?[0-9.]+\] m in support \[-0.0500, 0.1500\] m", out)
    assert re.search(r"DSP: min normal force [0-9.]+ N, max friction ratio", out)
    assert "reach: min margin" in out and "joint limits: min margin" in out


def test_gait_command_passes_the_gait_options(capsys):
    argv = ["gait", "--step-length", "0.5", "--dsp-duration", "0.2", "--ssp-duration", "0.5"]
    code, out = _run([*argv, "--hip-height", "0.59", "--clearance", "0.04"], capsys)
    assert code == 0
    assert _speed(out) == pytest.approx((0.5 / 2) / (0.5 + 0.2), rel=1e-3)
    assert "step_length_m=0.5, ssp_duration_s=0.5, dsp_duration_s=0.2, hip_height_m=0.59" in out


def test_gait_command_infeasible_step_length_exits_1(capsys):
    code, out = _run(["gait", "--step-length", "0.7"], capsys)
    assert code == 1
    assert "feasibility: INFEASIBLE" in out
    assert "gait infeasible on robot 'five_link' (step_length_m = 0.7 m" in out
    assert "reach: first fails" in out and "largest feasible step length" in out


@pytest.mark.slow
def test_gait_command_plot_writes_a_png(capsys, tmp_path: Path):
    target = tmp_path / "figures" / "gait.png"
    code, out = _run(["gait", "--plot", str(target)], capsys)
    assert code == 0
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert target.stat().st_size > 20_000
    assert f"wrote: {target}" in out
