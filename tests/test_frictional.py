"""The frictional contact model against closed forms: sliding blocks, inclines, drops, Coulomb.

A planar block (x, z, pitch) stands in for a foot: its closed-form answers are
textbook (a = (F − μmg)/m, tan α ≤ μ), and the same :class:`CoulombContacts` runs
under the biped's frictional plant, which is then checked on the seed robot with
feet: statics at rest, heel lift, and agreement with the ideal plant.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from fixed_phase import run_fixed_phase, sinusoidal_reference

import bipedctl as bc
from bipedctl.model import SIDES
from bipedctl.model.robot import planar_root_joint
from bipedctl.plant import (
    ContactPoint,
    ContactStatus,
    CoulombContacts,
    FrictionalPlant,
    FrictionalSettings,
)

G = 9.81
MU = 0.5
DT = 1e-3
MASS = 2.0
WIDTH, HEIGHT = 0.4, 0.1
#: Solver tolerance [N·s] → the relative accuracy its forces are held to against the
#: closed forms: a tight solve to 1e-6, the default (1e-8 N·s) to 2e-4 (measured: 1.2e-4), as
#: docs/simulation.md states it ("Contact solver tolerance").
ACCURACY = {1e-12: 1e-6, FrictionalSettings().tolerance_Ns: 2e-4}


def _block(
    points: str = "corners", gravity: np.ndarray | None = None
) -> tuple[pin.Model, list[ContactPoint]]:
    """A 2 kg box 0.4 m × 0.1 m on a planar root, and its contact points.

    The points: its bottom corners, all four corners, or one point at its COM
    ("com": no moment, a sliding particle).
    """
    model = pin.Model()
    joint = model.addJoint(0, planar_root_joint(), pin.SE3.Identity(), "root")
    model.appendBodyToJoint(
        joint, pin.Inertia.FromBox(MASS, WIDTH, 0.1, HEIGHT), pin.SE3.Identity()
    )
    if gravity is not None:
        model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    corners = {
        "com": [(0.0, 0.0)],
        "bottom": [(-WIDTH / 2, -HEIGHT / 2), (WIDTH / 2, -HEIGHT / 2)],
        "corners": [(x * WIDTH / 2, z * HEIGHT / 2) for x in (-1, 1) for z in (-1, 1)],
    }[points]
    contacts = [
        ContactPoint(f"p{k}", "left", joint, pin.SE3(np.eye(3), np.array([x, 0.0, z])))
        for k, (x, z) in enumerate(corners)
    ]
    return model, contacts


def _resting(points: str) -> np.ndarray:
    return np.array([0.0, 0.0 if points == "com" else HEIGHT / 2, 0.0])


@pytest.mark.slow
@pytest.mark.parametrize("tolerance_Ns", ACCURACY)
@pytest.mark.parametrize("points", ["com", "bottom"])
@pytest.mark.parametrize("push", [0.5, 0.99, 1.5, 3.0])
def test_a_pushed_block_sticks_below_mu_m_g_and_slides_with_the_closed_form_acceleration(
    points, push, tolerance_Ns
):
    model, contacts = _block(points)
    settings = FrictionalSettings(friction_coefficient=MU, tolerance_Ns=tolerance_Ns)
    solver = CoulombContacts(model, contacts, settings)
    rel = ACCURACY[tolerance_Ns]
    force = push * MU * MASS * G
    q, v = _resting(points), np.zeros(3)
    tau = np.array([force, 0.0, 0.0])
    duration = 0.3
    for _ in range(round(duration / DT)):
        q, v = solver.step(q, v, tau, DT)
    friction = solver.point_forces_N[:, 0].sum()
    if push <= 1.0:
        assert abs(v[0]) < rel and abs(q[0]) < rel
        assert friction == pytest.approx(-force, rel=rel)
        assert set(solver.point_status) == {ContactStatus.STICK}
    else:
        acceleration = (force - MU * MASS * G) / MASS
        assert v[0] / duration == pytest.approx(acceleration, rel=1e-3)
        assert friction == pytest.approx(-MU * MASS * G, rel=rel)
        assert set(solver.point_status) == {ContactStatus.SLIP}
    assert abs(q[1] - _resting(points)[1]) < 1e-6 and abs(q[2]) < 1e-6  # no sinking, no tipping


@pytest.mark.parametrize("ratio", [0.9, 1.1])
def test_a_block_on_an_incline_stays_iff_tan_alpha_is_at_most_mu(ratio):
    """The incline as tilted gravity on flat ground: the same forces in the ground's frame."""
    alpha = np.arctan(ratio * MU)
    gravity = G * np.array([np.sin(alpha), 0.0, -np.cos(alpha)])
    model, contacts = _block("bottom", gravity)
    solver = CoulombContacts(model, contacts, FrictionalSettings(friction_coefficient=MU))
    q, v = _resting("bottom"), np.zeros(3)
    duration = 0.5
    for _ in range(round(duration / DT)):
        q, v = solver.step(q, v, np.zeros(3), DT)
    if ratio <= 1.0:
        assert abs(v[0]) < 1e-6
    else:
        expected = G * (np.sin(alpha) - MU * np.cos(alpha))
        assert v[0] / duration == pytest.approx(expected, rel=1e-3)


def _kinetic(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray) -> float:
    return float(pin.computeKineticEnergy(model, data, q, v))


@pytest.mark.slow
@pytest.mark.parametrize("tolerance_Ns", ACCURACY)
@pytest.mark.parametrize("seed", range(6))
def test_a_dropped_block_comes_to_rest_without_bounce(seed, tolerance_Ns):
    """Dropped nearly flat, slow spin: plastic landings, then the block never leaves the floor.

    (A fast-spinning rigid block landing on a corner may hop: its centripetal
    acceleration about the corner can exceed g. That is physics, not a bounce, and
    is left to the energy test below.)
    """
    rng = np.random.default_rng(seed)
    model, contacts = _block("corners")
    settings = FrictionalSettings(friction_coefficient=MU, tolerance_Ns=tolerance_Ns)
    solver = CoulombContacts(model, contacts, settings)
    q = np.array([0.0, rng.uniform(0.1, 0.3), rng.uniform(-0.2, 0.2)])
    v = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-2, 0), rng.uniform(-1, 1)])
    touched = False
    lowest_after_touch = -np.inf
    for _ in range(round(2.0 / DT)):
        q, v = solver.step(q, v, np.zeros(3), DT)
        assert solver.heights_m.min() > -1e-3  # penetration at most 1 mm
        if touched:  # heights at the start of this step, after the first landing
            lowest_after_touch = max(lowest_after_touch, solver.heights_m.min())
        touched = touched or bool((solver.point_status != ContactStatus.OPEN).any())
    assert touched
    # Once down, some point stays on the floor: no flight. (A loaded point can float a few
    # µm while the block turns: q⁺ = q + dt v⁺ moves it along a tangent, O(dt² ω² r).)
    assert lowest_after_touch < 1e-4
    rel = ACCURACY[tolerance_Ns]
    assert np.abs(v).max() < rel  # at rest
    assert solver.point_forces_N[:, 1].sum() == pytest.approx(MASS * G, rel=rel)


def test_a_solve_stopped_at_the_iteration_limit_is_counted_with_its_residual():
    """Four corners at rest make an indeterminate split: 3 ADMM iterations cannot reach 1e-12."""
    model, contacts = _block("corners")
    q, v = np.array([0.0, HEIGHT / 2, 0.0]), np.zeros(3)
    counts = {}
    for iterations in (3, 500):
        settings = FrictionalSettings(friction_coefficient=MU, max_iterations=iterations)
        solver = CoulombContacts(model, contacts, settings)
        q_k, v_k = q, v
        for _ in range(50):
            q_k, v_k = solver.step(q_k, v_k, np.zeros(3), DT)
        counts[iterations] = solver.unconverged_steps
        assert solver.steps == 50
        if solver.unconverged_steps:
            assert solver.worst_residual > settings.tolerance_Ns
        else:
            assert solver.worst_residual == 0.0
    assert counts[3] > 0 and counts[500] == 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_contact_impulses_never_add_kinetic_energy(seed):
    """Random throws with fast spins: at every step ½v⁺ᵀMv⁺ ≤ ½v*ᵀMv* (v* the contact-free v)."""
    rng = np.random.default_rng(50 + seed)
    model, contacts = _block("corners")
    data = model.createData()
    solver = CoulombContacts(model, contacts, FrictionalSettings(friction_coefficient=MU))
    pitch = rng.uniform(-np.pi, np.pi)
    half_height = 0.5 * (WIDTH * abs(np.sin(pitch)) + HEIGHT * abs(np.cos(pitch)))
    q = np.array([0.0, half_height + rng.uniform(0.01, 0.2), pitch])  # clear of the floor
    v = np.array([rng.uniform(-2, 2), rng.uniform(-3, 1), rng.uniform(-10, 10)])
    events = 0
    for _ in range(round(1.0 / DT)):
        q, v = solver.step(q, v, np.zeros(3), DT)
        if (solver.point_status != ContactStatus.OPEN).any():
            events += 1
            assert (
                _kinetic(model, data, q, v)
                <= _kinetic(model, data, q, solver.free_velocity) + 1e-12
            )
    assert events > 0


def _check_coulomb(solver: CoulombContacts, dt_s: float, tolerance_Ns: float) -> None:
    """λ_n ≥ 0, |λ_t| ≤ μλ_n, λ_n = 0 where the point separates, λ_t opposes sliding."""
    mu = solver.settings.friction_coefficient
    impulses = solver.impulses_Ns.reshape(-1, 3)
    velocities = solver.point_velocities_mps.reshape(-1, 3)
    normal_gap_rate = velocities[:, 2] + solver.heights_m / dt_s  # σ_n: ≥ 0 by complementarity
    for (lam_t, lam_y, lam_n), (v_t, _, _), sigma_n in zip(
        impulses, velocities, normal_gap_rate, strict=True
    ):
        assert lam_n >= -tolerance_Ns and lam_y == 0.0
        assert abs(lam_t) <= mu * lam_n + tolerance_Ns
        assert sigma_n >= -1e-6
        if sigma_n > 1e-6:  # the point leaves (or stays off) the ground: no force
            assert lam_n <= tolerance_Ns
        if abs(v_t) > 1e-6 and lam_n > 1e3 * tolerance_Ns:  # sliding: on the cone's edge
            assert lam_t * v_t <= 0.0
            assert abs(lam_t) == pytest.approx(mu * lam_n, rel=1e-4, abs=tolerance_Ns)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_every_step_satisfies_the_coulomb_conditions_at_every_point(seed):
    rng = np.random.default_rng(100 + seed)
    model, contacts = _block("corners")
    settings = FrictionalSettings(friction_coefficient=MU)
    solver = CoulombContacts(model, contacts, settings)
    q = np.array([0.0, rng.uniform(0.06, 0.2), rng.uniform(-0.5, 0.5)])
    v = rng.normal(0.0, 1.0, 3)
    statuses = set()
    for _ in range(600):
        tau = rng.normal(0.0, 15.0, 3)  # random pushes and twists
        q, v = solver.step(q, v, tau, DT)
        assert solver.converged
        _check_coulomb(solver, DT, 10 * settings.tolerance_Ns)
        statuses |= set(solver.point_status.tolist())
    assert statuses == {ContactStatus.OPEN, ContactStatus.STICK, ContactStatus.SLIP}


# -- the biped on a real floor ------------------------------------------------------------

#: A double-support posture (feet 0.3 m apart) and a single-support one whose CoP
#: stays inside the sole under the motion below.
THETA_STANDING = np.array([0.4390, 0.1291, 0.0, 0.4755, -0.055])
THETA_ONE_FOOT = np.array([0.12, -0.05, 0.0, 0.10, -0.10])


@pytest.fixture(scope="module")
def footed() -> bc.Robot:
    return bc.load_robot("five_link").with_feet()


def _posture_torques(robot, q, v, q_hold, joints):
    """PD on every joint toward q_hold, plus the joints' share of gravity (torque on joints)."""
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    tau = np.zeros(robot.model.nv)
    tau[joints] = -400.0 * (q[joints] - q_hold[joints]) - 40.0 * v[joints] + gravity[joints]
    return tau


def _joints(robot):
    legs = [robot.leg(side) for side in ("left", "right")]
    return [i for leg in legs for i in (leg.hip_v, leg.knee_v, leg.ankle_v)]


def _stand(footed, steps):
    """The robot on both soles under the posture PD for ``steps`` contact steps."""
    coords = bc.StanceCoordinates(footed, "left")
    q, v = coords.to_generalized(THETA_STANDING, np.zeros(5))
    q_hold, joints = q.copy(), _joints(footed)
    plant = FrictionalPlant(footed)
    for _ in range(steps):
        q, v = plant.step(q, v, _posture_torques(footed, q, v, q_hold, joints), DT)
    return plant, q, v, q_hold, joints


@pytest.mark.slow
def test_standing_robot_carries_its_weight_with_the_cop_under_the_com(footed):
    plant, q, v, _, _ = _stand(footed, 3000)
    assert np.abs(v).max() < 1e-6  # at rest
    forces = plant.point_forces_N
    weight = footed.total_mass_kg * G
    assert forces[:, 1].sum() == pytest.approx(weight, rel=1e-6)
    assert abs(forces[:, 0].sum()) < 1e-6 * weight
    points = plant.point_positions_m(q)
    cop = (points[:, 0] * forces[:, 1]).sum() / forces[:, 1].sum()
    com = pin.centerOfMass(footed.model, footed.model.createData(), q)
    assert abs(cop - com[0]) < 1e-3
    assert set(plant.point_status.tolist()) == {ContactStatus.STICK}


@pytest.mark.slow
def test_an_ankle_torque_beyond_toe_times_load_lifts_the_heel(footed):
    """The heel lifts when the foot's moment balance puts the CoP at the toe.

    That is u = m_f g c_x − x_toe F_z (u the ankle torque on the shank, F_z the
    foot's load at that instant).
    """
    plant, q, v, q_hold, joints = _stand(footed, 2000)
    left = footed.leg("left")
    foot, sole = footed.spec.foot, footed.spec.sole
    ramp_Nm_per_s = 20.0
    for k in range(1, 4000):
        tau = _posture_torques(footed, q, v, q_hold, joints)
        tau[left.ankle_v] += left.ankle_axis_sign * ramp_Nm_per_s * k * DT  # u = −that
        u_ankle = -tau[left.ankle_v] / left.ankle_axis_sign
        q, v = plant.step(q, v, tau, DT)
        if plant.point_status[0] == ContactStatus.OPEN:
            break
    else:
        pytest.fail("the heel never lifted")
    heel, toe = plant.point_status[:2]
    assert heel == ContactStatus.OPEN and toe != ContactStatus.OPEN
    load = plant.foot_forces_N()[0, 1]
    predicted = foot.mass_kg * G * foot.com_m[0] - sole.toe_m[0] * load
    assert u_ankle == pytest.approx(predicted, rel=0.02)
    assert u_ankle < -10.0  # a real threshold, not a foot that was already loose


@pytest.mark.slow
def test_ideal_and_frictional_plants_agree_where_the_ideal_forces_are_feasible(footed):
    """One foot down, a slow sway under computed torque: CoP inside the sole, cone respected."""
    amplitude = np.array([0.0, 0.02, 0.03, 0.08, 0.08])
    reference = sinusoidal_reference(THETA_ONE_FOOT, amplitude, 1.0)
    runs = {
        contact: run_fixed_phase(
            bc.make_controller("ctc"), nominal=footed, plant_robot=footed, phase="ssp",
            theta_0=THETA_ONE_FOOT, dtheta_0=reference(0.0)[1], reference=reference,
            duration_s=0.6, plant_dt_s=1e-3, contact=contact,
        )
        for contact in ("ideal", "frictional")
    }  # fmt: skip
    ideal, frictional = runs["ideal"], runs["frictional"]
    stance = ideal.forces_N[:, 0]
    cop_m = -ideal.moments_Nm[:, 0] / stance[:, 1]  # relative to the ankle (sole at its height)
    sole = footed.spec.sole
    # The premise: the ideal (bilateral) forces are feasible on a real floor everywhere.
    assert stance[:, 1].min() > 0.0
    assert (np.abs(stance[:, 0]) / stance[:, 1]).max() < 0.7
    assert sole.heel_m[0] + 0.02 < cop_m.min() and cop_m.max() < sole.toe_m[0] - 0.02
    np.testing.assert_allclose(frictional.theta, ideal.theta, atol=0.01, rtol=0)
    data = footed.model.createData()

    def feet(q):
        pin.framesForwardKinematics(footed.model, data, q)
        return np.array([data.oMf[footed.leg(s).foot_frame_id].translation for s in SIDES])

    gap = max(np.abs(feet(a) - feet(b)).max() for a, b in zip(ideal.q, frictional.q, strict=True))
    assert gap <= 1e-3
    assert np.abs(ideal.q[:, :2] - frictional.q[:, :2]).max() <= 1e-3
