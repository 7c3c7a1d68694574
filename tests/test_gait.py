"""Gait planning: polynomials, leg IK, the paper gait (reading R1) and its feasibility.

Independent references used here: Pinocchio forward kinematics through
``StanceCoordinates`` (hip and swing-foot positions, velocities, J̇θ̇), the
closed chain Σ l_i e_i written out in this file, central finite differences,
and the paper's printed θ(0) and geometry (leg 0.634 m, hip at 0.6 m).
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_state

import bipedctl
from bipedctl.errors import ConfigurationError, GaitInfeasible
from bipedctl.gait import PaperGait
from bipedctl.gait.gait_check import evaluate_gait
from bipedctl.gait.leg_ik import PointMotion, solve_leg
from bipedctl.gait.polynomials import Condition, Polynomial
from bipedctl.model import Robot, load_robot
from bipedctl.model.coordinates import T_SWITCH, StanceCoordinates
from bipedctl.model.robot import shipped_robots_dir

SEED_URDF = shipped_robots_dir() / "five_link_biped.urdf"  # installed or source checkout
SEED_TOML = SEED_URDF.with_suffix(".toml")
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("five_link")


@pytest.fixture(scope="module")
def gait(robot: Robot) -> PaperGait:
    return PaperGait(robot)


def _step_times(gait: PaperGait, n: int = 141) -> np.ndarray:
    return np.linspace(0.0, gait.step_duration_s, n)


# -- polynomials ----------------------------------------------------------------------


def test_polynomial_meets_random_hermite_conditions() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        # Times at least 0.2 s apart, as in a gait (close times make any basis ill-conditioned).
        times = np.sort(
            rng.choice(np.linspace(0.0, 1.0, 6), size=rng.integers(1, 4), replace=False)
        )
        conditions = [
            Condition(float(t), float(rng.normal()), order)
            for t in times
            for order in range(int(rng.integers(1, 4)))
        ]
        poly = Polynomial.from_conditions(conditions)
        assert poly.degree == len(conditions) - 1
        for c in conditions:
            # Backward stable: the residual is round-off of Σ|terms| of the condition's row.
            derivative = np.polynomial.polynomial.polyder(poly.coefficients, c.order)
            terms = np.polynomial.polynomial.polyval(c.time_s, np.abs(derivative))
            assert abs(poly.residual(c)) < 1e-13 * max(1.0, float(terms))


def test_polynomial_derivatives_match_finite_differences() -> None:
    rng = np.random.default_rng(1)
    poly = Polynomial(tuple(rng.normal(size=6)))
    t, h = rng.uniform(-1.0, 1.0, size=20), 1e-6
    for order in (1, 2, 3):
        fd = (poly(t + h, order - 1) - poly(t - h, order - 1)) / (2 * h)
        np.testing.assert_allclose(poly(t, order), fd, rtol=1e-7, atol=1e-7)


def test_polynomial_rejects_undetermined_conditions() -> None:
    with pytest.raises(ConfigurationError, match="do not determine"):
        Polynomial.from_conditions([Condition(0.1, 1.0), Condition(0.1, 2.0)])


# -- leg inverse kinematics -----------------------------------------------------------


def _e(theta: np.ndarray, sigma: float) -> np.ndarray:
    return np.stack([np.sin(theta), sigma * np.cos(theta)], axis=-1)


def _motion(position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> PointMotion:
    return PointMotion(position, velocity, acceleration)


def test_leg_ik_closes_the_chain_with_the_knee_forward() -> None:
    rng = np.random.default_rng(2)
    n = 200
    thigh, shank = 0.35, 0.42
    foot = rng.uniform(-0.5, 0.5, size=(n, 2))
    distance = rng.uniform(abs(thigh - shank) + 1e-3, thigh + shank - 1e-3, size=n)
    angle = rng.uniform(-1.2, 1.2, size=n)  # leg direction from the upward vertical
    hip = foot + distance[:, None] * _e(angle, 1.0)
    zeros = np.zeros((n, 2))
    for role, sigma in (("stance", 1.0), ("swing", -1.0)):
        sol = solve_leg(role, _motion(hip, zeros, zeros), _motion(foot, zeros, zeros), thigh, shank)
        a, b = sol.angles_rad[:, 0], sol.angles_rad[:, 1]
        if role == "stance":
            knee = foot + shank * _e(a, sigma)
            tip = knee + thigh * _e(b, sigma)
            np.testing.assert_allclose(tip, hip, atol=1e-12)
        else:
            knee = hip + thigh * _e(a, sigma)
            tip = knee + shank * _e(b, sigma)
            np.testing.assert_allclose(tip, foot, atol=1e-12)
        np.testing.assert_allclose(
            sol.reach_margin_m,
            np.minimum(thigh + shank - distance, distance - abs(thigh - shank)),
            atol=1e-12,
        )
        # Knee ahead of the hip-foot line: cross(foot->hip, foot->knee) < 0 in (x, z).
        d, k = hip - foot, knee - foot
        assert np.all(d[:, 0] * k[:, 1] - d[:, 1] * k[:, 0] < 0)
        assert np.all(sol.knee_bend_rad > 0)


def test_leg_ik_reports_the_shortfall_out_of_reach() -> None:
    thigh, shank = 0.302, 0.332
    foot = np.array([[0.0, 0.0], [0.0, 0.0]])
    hip = np.array([[0.3, 0.6], [0.01, 0.02]])  # too far; too close (|d| < l_s − l_t)
    zeros = np.zeros((2, 2))
    sol = solve_leg("stance", _motion(hip, zeros, zeros), _motion(foot, zeros, zeros), thigh, shank)
    distance = np.hypot(hip[:, 0], hip[:, 1])
    expected = [thigh + shank - distance[0], distance[1] - (shank - thigh)]
    np.testing.assert_allclose(sol.reach_margin_m, expected, atol=1e-15)
    assert np.all(sol.reach_margin_m < 0)
    for array in (sol.angles_rad, sol.rates_rad_s, sol.accelerations_rad_s2):
        assert np.all(np.isfinite(array))


def test_leg_ik_rates_match_finite_differences() -> None:
    rng = np.random.default_rng(3)
    thigh, shank, h = 0.3, 0.33, 1e-5
    for role in ("stance", "swing"):
        for _ in range(20):
            hip0 = np.array([rng.uniform(-0.15, 0.15), rng.uniform(0.5, 0.58)])
            foot0 = np.array([rng.uniform(-0.15, 0.15), rng.uniform(0.0, 0.05)])
            hip_v, foot_v = rng.normal(size=2), rng.normal(size=2)
            hip_a, foot_a = rng.normal(size=2), rng.normal(size=2)

            def at(t: float, h0=hip0, f0=foot0, hv=hip_v, fv=foot_v, ha=hip_a, fa=foot_a):
                hip = _motion(h0 + hv * t + ha * t**2 / 2, hv + ha * t, ha)
                foot = _motion(f0 + fv * t + fa * t**2 / 2, fv + fa * t, fa)
                return solve_leg(role, hip, foot, thigh, shank)  # noqa: B023

            now, ahead, behind = at(0.0), at(h), at(-h)
            assert now.reach_margin_m > 0
            fd_rate = (ahead.angles_rad - behind.angles_rad) / (2 * h)
            fd_acc = (ahead.rates_rad_s - behind.rates_rad_s) / (2 * h)
            np.testing.assert_allclose(now.rates_rad_s, fd_rate, rtol=1e-6, atol=1e-6)
            np.testing.assert_allclose(now.accelerations_rad_s2, fd_acc, rtol=1e-6, atol=1e-5)


# -- the paper gait -------------------------------------------------------------------


def test_r1_defaults_and_derived_parameters(gait: PaperGait) -> None:
    p = gait.resolved
    assert (p.step_length_m, p.ssp_duration_s, p.dsp_duration_s) == (0.6, 0.6, 0.1)
    assert p.clearance_time_s == pytest.approx(0.3)
    assert p.hip_speed_mps == pytest.approx(0.3 / 0.7)
    assert p.hip_dsp_start_m == pytest.approx(-0.12 + 0.6 * 0.3 / 0.7)
    # With these defaults the hip cubics are one straight line (zero quadratic and cubic terms).
    for poly in (gait.hip_x_ssp, gait.hip_x_dsp):
        np.testing.assert_allclose(poly.coefficients[2:], 0.0, atol=1e-12)
    assert gait.thigh_length_m == gait.robot.leg("left").thigh_length_m
    assert gait.shank_length_m == gait.robot.leg("right").shank_length_m


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"clearance_time_s": 0.25, "clearance_m": 0.04, "step_length_m": 0.5},
        {"hip_speed_mps": 0.5, "hip_speed_ssp_start_mps": 0.3, "hip_speed_dsp_start_mps": 0.6},
        {"hip_dsp_start_m": 0.1, "ssp_duration_s": 0.5, "dsp_duration_s": 0.2},
    ],
)
def test_gait_polynomials_meet_their_conditions(robot: Robot, params: dict[str, float]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        gait = PaperGait(robot, **params)
    p = gait.resolved
    t_s, t_d, sl = p.ssp_duration_s, p.dsp_duration_s, p.step_length_m
    t_m = p.clearance_time_s
    assert t_m is not None
    checks = [
        (gait.swing_x, [(0, 0, -sl / 2), (t_s, 0, sl / 2), (0, 1, 0), (t_s, 1, 0)]),
        (
            gait.swing_z,
            [(0, 0, 0), (t_s, 0, 0), (0, 1, 0), (t_s, 1, 0), (t_m, 0, p.clearance_m), (t_m, 1, 0)],
        ),
        (
            gait.hip_x_ssp,
            [
                (0, 0, -p.hip_start_m),
                (0, 1, p.hip_speed_ssp_start_mps),
                (t_s, 0, p.hip_dsp_start_m),
                (t_s, 1, p.hip_speed_dsp_start_mps),
            ],
        ),
        (
            gait.hip_x_dsp,
            [
                (0, 0, p.hip_dsp_start_m),
                (0, 1, p.hip_speed_dsp_start_mps),
                (t_d, 0, sl / 2 - p.hip_start_m),
                (t_d, 1, p.hip_speed_ssp_start_mps),
            ],
        ),
    ]
    for poly, conditions in checks:
        for t, order, value in conditions:
            assert abs(float(poly(t, order)) - value) < 1e-12
    residual = float(gait.swing_x(t_m)) - p.clearance_x_m
    assert gait.swing_x_residual_m == pytest.approx(residual, abs=1e-15)


def test_off_centre_clearance_warns_with_the_residual(robot: Robot) -> None:
    with pytest.warns(UserWarning, match="clearance_x_m") as record:
        gait = PaperGait(robot, clearance_time_s=0.2)
    assert gait.swing_x_residual_m < -0.05  # the foot is still behind S_m = 0 at T_m < T_S/2
    assert f"{gait.swing_x_residual_m:.3g}" in str(record[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert abs(PaperGait(robot).swing_x_residual_m) < 1e-12


def test_swing_foot_leaves_and_lands_at_rest_and_hip_height_is_constant(gait: PaperGait) -> None:
    t_s = gait.resolved.ssp_duration_s
    k = gait.kinematics(np.array([0.0, t_s]))
    np.testing.assert_allclose(k.foot.position_m, [[-0.3, 0.0], [0.3, 0.0]], atol=1e-12)
    np.testing.assert_allclose(k.foot.velocity_mps, 0.0, atol=1e-12)
    lift = gait.reference(0.0)
    land = gait.reference(t_s * (1 - 1e-12))
    assert lift.phase == land.phase == "ssp"
    np.testing.assert_allclose([lift.foot_velocity_mps, land.foot_velocity_mps], 0.0, atol=1e-10)
    dense = gait.kinematics(_step_times(gait, 701))
    np.testing.assert_array_equal(dense.hip.position_m[:, 1], gait.resolved.hip_height_m)
    np.testing.assert_array_equal(dense.hip.velocity_mps[:, 1], 0.0)
    np.testing.assert_array_equal(dense.hip.acceleration_mps2[:, 1], 0.0)
    assert dense.foot.position_m[:, 1].max() == pytest.approx(gait.resolved.clearance_m, abs=1e-6)


def test_initial_angles_reproduce_the_paper(gait: PaperGait) -> None:
    theta = gait.reference(0.0).theta
    printed = [0.055, -0.4755, 0.0, -0.1291, -0.4390]  # θ4 with the decimal corrected
    decimals = [3, 4, 0, 4, 4]
    for value, target, places in zip(theta, printed, decimals, strict=True):
        assert round(float(value), places) == pytest.approx(target, abs=1e-12)
    assert abs(theta[3] - (-0.01291)) > 0.1  # the value as printed is not the gait's


def _closed_chain_hip(theta, dtheta, ddtheta, gait):
    """Hip = l1 e1 + l2 e2 and its first two derivatives (e' = (cos, −σ sin), e'' = −e)."""
    lengths = np.array([gait.shank_length_m, gait.thigh_length_m])
    e = _e(theta[:2], 1.0)
    de = np.stack([np.cos(theta[:2]), -np.sin(theta[:2])], axis=-1)
    position = lengths @ e
    velocity = (lengths * dtheta[:2]) @ de
    acceleration = (lengths * ddtheta[:2]) @ de - (lengths * dtheta[:2] ** 2) @ e
    return position, velocity, acceleration


def _assert_fk_hits_references(gait: PaperGait, times: np.ndarray) -> None:
    model = gait.robot.model
    data = model.createData()
    for t in times:
        ref = gait.reference(float(t))
        coords = StanceCoordinates(gait.robot, ref.stance)
        q, v = coords.to_generalized(ref.theta, ref.dtheta)
        pin.forwardKinematics(model, data, q, v)
        hip_id = gait.robot.leg(ref.stance).hip_joint_id
        np.testing.assert_allclose(
            data.oMi[hip_id].translation[[0, 2]], ref.hip_position_m, atol=1e-10
        )
        hip_velocity = pin.getVelocity(model, data, hip_id, LWA).linear[[0, 2]]
        np.testing.assert_allclose(hip_velocity, ref.hip_velocity_mps, atol=1e-10)
        hip_acceleration = _closed_chain_hip(ref.theta, ref.dtheta, ref.ddtheta, gait)[2]
        np.testing.assert_allclose(hip_acceleration, ref.hip_acceleration_mps2, atol=1e-10)
        foot, jacobian, drift = coords.swing_foot(ref.theta, ref.dtheta)
        np.testing.assert_allclose(foot, ref.foot_position_m, atol=1e-10)
        np.testing.assert_allclose(jacobian @ ref.dtheta, ref.foot_velocity_mps, atol=1e-10)
        np.testing.assert_allclose(
            jacobian @ ref.ddtheta + drift, ref.foot_acceleration_mps2, atol=1e-9
        )
        assert ref.theta[2] == 0.0


def test_forward_kinematics_reproduces_the_cartesian_references(gait: PaperGait) -> None:
    # Two steps: stance left then right, SSP and DSP of each.
    _assert_fk_hits_references(gait, np.linspace(0.0, 2 * gait.step_duration_s, 97))


def test_rates_match_finite_differences_of_the_reference(gait: PaperGait) -> None:
    rng = np.random.default_rng(4)
    t_s, step, h = gait.resolved.ssp_duration_s, gait.step_duration_s, 1e-6
    taus = np.concatenate(
        [rng.uniform(1e-4, t_s - 1e-4, 15), rng.uniform(t_s + 1e-4, step - 1e-4, 8)]
    )
    for tau in taus:
        t = float(tau + step * rng.integers(0, 3))
        ref, ahead, behind = gait.reference(t), gait.reference(t + h), gait.reference(t - h)
        np.testing.assert_allclose(ref.dtheta, (ahead.theta - behind.theta) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(ref.ddtheta, (ahead.dtheta - behind.dtheta) / (2 * h), atol=1e-5)


def test_ssp_to_dsp_is_continuous(gait: PaperGait) -> None:
    t_s = gait.resolved.ssp_duration_s
    k = gait.kinematics(np.array([t_s - 1e-10, t_s]))
    assert bool(k.in_ssp[0]) and not bool(k.in_ssp[1])
    np.testing.assert_allclose(k.theta[0], k.theta[1], atol=1e-8)
    np.testing.assert_allclose(k.dtheta[0], k.dtheta[1], atol=1e-8)
    assert gait.reference(t_s).phase == "dsp"


def test_state_at_end_of_dsp_relabels_to_the_next_ssp_start(gait: PaperGait) -> None:
    step = gait.step_duration_s
    end = gait.kinematics(np.array([step]))
    start = gait.reference(step)
    assert (start.step, start.stance, start.phase) == (1, "right", "ssp")
    np.testing.assert_allclose(T_SWITCH @ end.theta[0], start.theta, atol=1e-12)
    np.testing.assert_allclose(T_SWITCH @ end.dtheta[0], start.dtheta, atol=1e-12)
    q_end, v_end = StanceCoordinates(gait.robot, "left").to_generalized(end.theta[0], end.dtheta[0])
    q_new, v_new = StanceCoordinates(gait.robot, "right").to_generalized(
        start.theta, start.dtheta, (gait.resolved.step_length_m / 2, 0.0)
    )
    np.testing.assert_allclose(q_end, q_new, atol=1e-12)
    np.testing.assert_allclose(v_end, v_new, atol=1e-12)


def test_dsp_from_an_actual_touchdown_ends_where_the_next_step_starts(gait: PaperGait) -> None:
    # The new stance leg and the hip meet the next SSP; the new swing foot starts from
    # the old rear foot, off the planned −S_L/2 by the touchdown error (documented).
    x_f = 0.31
    end = gait.kinematics(np.array([gait.step_duration_s]), front_foot_x_m=x_f)
    start = gait.reference(gait.step_duration_s)
    np.testing.assert_allclose(end.hip.position_m[0] - [x_f, 0.0], start.hip_position_m, atol=1e-12)
    np.testing.assert_allclose(end.hip.velocity_mps[0], start.hip_velocity_mps, atol=1e-12)
    np.testing.assert_allclose((T_SWITCH @ end.theta[0])[:3], start.theta[:3], atol=1e-12)
    np.testing.assert_allclose((T_SWITCH @ end.dtheta[0])[:3], start.dtheta[:3], atol=1e-12)


def test_dsp_reference_closes_the_chain_at_the_actual_touchdown(gait: PaperGait) -> None:
    coords = StanceCoordinates(gait.robot, "left")
    for x_f in (0.28, 0.3, 0.315):
        dsp = np.linspace(gait.resolved.ssp_duration_s, gait.step_duration_s, 11, endpoint=False)
        for tau in dsp:
            ref = gait.reference(float(tau), front_foot_x_m=x_f)
            assert ref.phase == "dsp"
            foot, jacobian, drift = coords.swing_foot(ref.theta, ref.dtheta)
            np.testing.assert_allclose(foot, [x_f, 0.0], atol=1e-10)
            np.testing.assert_allclose(jacobian @ ref.dtheta, 0.0, atol=1e-10)
            np.testing.assert_allclose(jacobian @ ref.ddtheta + drift, 0.0, atol=1e-9)


def test_steps_alternate_and_repeat(gait: PaperGait, robot: Robot) -> None:
    rng = np.random.default_rng(5)
    step = gait.step_duration_s
    for tau in rng.uniform(0.0, step, 10):
        first = gait.reference(float(tau))
        for k in (1, 2, 5):
            later = gait.reference(float(tau + k * step))
            assert later.step == k
            assert later.stance == ("left" if k % 2 == 0 else "right")
            np.testing.assert_allclose(later.theta, first.theta, atol=1e-9)
    assert PaperGait(robot, first_stance="right").reference(0.0).stance == "right"
    with pytest.raises(ValueError):
        first.theta[0] = 1.0  # the reference is frozen, arrays included


# -- parameters and robots ------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("ssp_duration_s", 0.0),
        ("dsp_duration_s", -0.1),
        ("step_length_m", -0.6),
        ("clearance_m", 0.0),
        ("hip_height_m", 0.0),
        ("clearance_time_s", 0.6),
        ("clearance_time_s", 0.0),
        ("hip_speed_mps", math.nan),
        ("hip_start_m", math.inf),
        ("first_stance", "middle"),
    ],
)
def test_bad_parameters_are_named(robot: Robot, name: str, value: object) -> None:
    with pytest.raises(bipedctl.BipedctlError, match=name if name != "first_stance" else "side"):
        PaperGait(robot, **{name: value})


def test_unknown_parameter_lists_the_allowed_ones(robot: Robot) -> None:
    with pytest.raises(ConfigurationError, match="unknown gait parameter 'step_length'") as info:
        PaperGait(robot, step_length=0.6)
    assert "step_length_m" in str(info.value)


def _write_robot(tmp_path: Path, scale: float, scaled_joints: set[str] | None = None) -> Path:
    """Copy of the seed URDF with joint/inertial/visual offsets scaled, and its spec."""
    tree = ET.parse(SEED_URDF)
    for element in tree.getroot():
        if scaled_joints is not None and element.get("name") not in scaled_joints:
            continue
        for origin in element.iter("origin"):
            xyz = [float(v) * scale for v in origin.get("xyz", "0 0 0").split()]
            origin.set("xyz", " ".join(f"{v:.12g}" for v in xyz))
        for cylinder in element.iter("cylinder"):
            cylinder.set("length", f"{float(cylinder.get('length', '0')) * scale:.12g}")
    urdf = tmp_path / "scaled.urdf"
    tree.write(urdf)
    spec = tmp_path / "scaled.toml"
    text = re.sub(
        r'^urdf = ".*"$', f'urdf = "{urdf.as_posix()}"', SEED_TOML.read_text(), flags=re.M
    )
    spec.write_text(text.replace('name = "five_link"', 'name = "five_link_scaled"'))
    return spec


def test_gait_is_planned_from_the_robots_own_lengths(tmp_path: Path, gait: PaperGait) -> None:
    big = load_robot(_write_robot(tmp_path, 1.1))
    assert big.leg("left").thigh_length_m == pytest.approx(1.1 * 0.302, abs=1e-12)
    scaled = PaperGait(big)
    assert scaled.shank_length_m == pytest.approx(1.1 * gait.shank_length_m, abs=1e-12)
    times = np.linspace(0.0, gait.step_duration_s, 29)
    difference = max(
        np.abs(scaled.reference(t).theta - gait.reference(t).theta).max() for t in times
    )
    assert difference > 0.05
    _assert_fk_hits_references(scaled, times)
    assert scaled.check().min_reach_margin_m > gait.check().min_reach_margin_m
    # Checking the seed gait's parameters on the big robot re-plans them with its lengths.
    assert gait.check(big).min_reach_margin_m == scaled.check().min_reach_margin_m


def test_asymmetric_legs_are_refused(tmp_path: Path) -> None:
    lopsided = load_robot(_write_robot(tmp_path, 1.1, scaled_joints={"right_foot_joint"}))
    with pytest.raises(ConfigurationError, match="asymmetric legs"):
        PaperGait(lopsided)


# -- feasibility ----------------------------------------------------------------------


@pytest.mark.slow
def test_r1_gait_is_feasible_and_its_margins_are_right(gait: PaperGait) -> None:
    report = gait.check()
    assert report.feasible and report.first_failure is None
    # Independent reach margin: leg length minus hip–foot distance at every 1 ms sample.
    leg = gait.thigh_length_m + gait.shank_length_m
    refs = [gait.reference(float(t)) for t in np.arange(0.0, gait.step_duration_s + 1e-9, 1e-3)]
    margins = [
        leg - np.linalg.norm(r.hip_position_m - foot)
        for r in refs
        for foot in (np.zeros(2), r.foot_position_m)
    ]
    assert report.min_reach_margin_m == pytest.approx(min(margins), abs=1e-12)
    assert report.min_reach_margin_m > 0
    # Joint-limit margin at the reported time, recomputed from to_generalized.
    worst = report.margin("joint limits")
    ref = gait.reference(worst.time_s)
    model = gait.robot.model
    best = np.inf
    for stance in ("left", "right"):
        q = StanceCoordinates(gait.robot, stance).to_generalized(ref.theta, ref.dtheta)[0]
        for name in gait.robot.spec.actuated_joints():
            i = model.joints[model.getJointId(name)].idx_q
            best = min(best, q[i] - model.lowerPositionLimit[i], model.upperPositionLimit[i] - q[i])
    assert worst.minimum == pytest.approx(best, abs=1e-9)
    assert report.min_knee_bend_rad > 0
    assert report.min_swing_height_m == pytest.approx(0.0, abs=1e-12)
    limits = gait.robot.spec.paper_limits
    assert limits is not None
    lower, upper = np.asarray(limits.theta_lower_rad), np.asarray(limits.theta_upper_rad)
    assert report.min_paper_limit_margin_rad == pytest.approx(
        min(min((r.theta - lower).min(), (upper - r.theta).min()) for r in refs), abs=1e-12
    )


def test_paper_step_length_is_infeasible_with_the_numbers(robot: Robot) -> None:
    literal = PaperGait(robot, step_length_m=0.7)
    with pytest.raises(GaitInfeasible) as info:
        literal.check()
    message = str(info.value)
    # At t = 0 the swing foot is 0.35 m behind the stance foot, the hip 0.12 m behind.
    shortfall = math.hypot(0.35 - 0.12, 0.6) - (0.302 + 0.332)
    assert "reach: first fails at t = 0.000 s (SSP)" in message
    assert f"{shortfall:.4g} m short" in message
    best = info.value.max_step_length_m
    assert best is not None and f"step_length_m = {best:.4f} m" in message
    # The largest feasible step length is feasible, 0.2 mm more is not, and it lies
    # below the static bound 2 (√(L² − H²) + S_S0) at lift-off.
    assert evaluate_gait(PaperGait(robot, step_length_m=best)).feasible
    assert not evaluate_gait(PaperGait(robot, step_length_m=best + 2e-4)).feasible
    assert 0.6 < best < 2 * (math.sqrt(0.634**2 - 0.6**2) + 0.12)
    # The errata's claim: unreachable for the first ~0.08 s of SSP and the last ~0.05 s of DSP.
    report = info.value.report
    intervals = report.margin("reach").violated_intervals_s
    assert intervals[0][0] == 0.0 and 0.06 < intervals[0][1] < 0.10
    assert intervals[-1][1] == pytest.approx(0.7) and 0.03 < 0.7 - intervals[-1][0] < 0.07


def test_limit_violations_name_the_constraint(robot: Robot) -> None:
    with pytest.raises(GaitInfeasible, match=r"paper limits: first fails .* θ1 upper") as info:
        PaperGait(robot, hip_height_m=0.45).check()
    best = info.value.max_step_length_m
    assert (
        best is not None
        and evaluate_gait(PaperGait(robot, hip_height_m=0.45, step_length_m=best)).feasible
    )
    with pytest.warns(UserWarning):
        dipping = PaperGait(robot, clearance_time_s=0.15, clearance_m=0.02)
    report = evaluate_gait(dipping)
    assert report.margin("swing height").minimum < 0  # the quintic goes below the ground
    assert report.min_swing_height_m == pytest.approx(
        float(dipping.swing_z(np.linspace(0, 0.6, 601)).min()), abs=1e-6
    )


def test_joint_configurations_are_the_joint_rows_of_to_generalized(robot, rng):
    for stance in ("left", "right"):
        coords = StanceCoordinates(robot, stance)
        thetas = np.array([random_state(rng)[0] for _ in range(20)])
        batch = coords.joint_configurations(thetas)
        for theta, q_batch in zip(thetas, batch, strict=True):
            q, _ = coords.to_generalized(theta, np.zeros(5))
            np.testing.assert_allclose(q_batch[2:], q[2:], rtol=0, atol=1e-14)
    with pytest.raises(ConfigurationError, match="N, 5"):
        coords.joint_configurations(np.zeros(5))


def test_the_cached_feasibility_report_is_the_computed_one(robot, monkeypatch):
    from bipedctl.gait import gait_check as feasibility

    gait = PaperGait(robot)
    computed = feasibility._evaluate(gait, feasibility.SAMPLE_PERIOD_S)
    calls = []
    monkeypatch.setattr(feasibility, "_evaluate", lambda *a: calls.append(a) or computed)
    monkeypatch.setattr(feasibility, "_reports", type(feasibility._reports)())
    first = feasibility.evaluate_gait(gait)
    again = feasibility.evaluate_gait(PaperGait(load_robot("five_link")))  # a new Robot
    assert first == computed and again is first and len(calls) == 1
    feasibility.evaluate_gait(gait.with_parameters(step_length_m=0.5))  # other parameters
    feasibility.evaluate_gait(PaperGait(robot.with_feet()))  # other kinematics
    feasibility.evaluate_gait(gait, sample_period_s=2e-3)
    assert len(calls) == 4


def test_the_cache_key_follows_the_kinematics(robot):
    from bipedctl.gait.gait_check import kinematic_key

    assert kinematic_key(load_robot("five_link")) == kinematic_key(robot)
    # the name (which the report names) is all a change of inertias changes
    assert kinematic_key(robot.perturbed(mass_scale=1.2))[1:] == kinematic_key(robot)[1:]
    assert kinematic_key(robot.with_feet()) != kinematic_key(robot)
    assert kinematic_key(load_robot("rabbit")) != kinematic_key(robot)


def test_a_repeated_setup_does_not_check_the_gait_again(monkeypatch):
    from bipedctl.gait import gait_check as feasibility

    scenario = bipedctl.load_scenario("paper")
    bipedctl.Simulator(scenario)
    calls = []
    original = feasibility._evaluate
    monkeypatch.setattr(feasibility, "_evaluate", lambda *a: calls.append(a) or original(*a))
    bipedctl.Simulator(scenario)
    assert calls == []
