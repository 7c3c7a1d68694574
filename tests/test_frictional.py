"""The frictional contact model against closed forms: sliding blocks, inclines, drops, Coulomb.

A planar block (x, z, pitch) stands in for a foot: its closed-form answers are
textbook (a = (F − μmg)/m, tan α ≤ μ), and the same :class:`CoulombContacts` runs
under the biped's frictional plant.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from bipedctl.plant import ContactPoint, ContactStatus, CoulombContacts, FrictionalSettings
from bipedctl.robot.robot import planar_root_joint

G = 9.81
MU = 0.5
DT = 1e-3
MASS = 2.0
WIDTH, HEIGHT = 0.4, 0.1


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


@pytest.mark.parametrize("points", ["com", "bottom"])
@pytest.mark.parametrize("push", [0.5, 0.99, 1.5, 3.0])
def test_a_pushed_block_sticks_below_mu_m_g_and_slides_with_the_closed_form_acceleration(
    points, push
):
    model, contacts = _block(points)
    solver = CoulombContacts(model, contacts, FrictionalSettings(friction_coefficient=MU))
    force = push * MU * MASS * G
    q, v = _resting(points), np.zeros(3)
    tau = np.array([force, 0.0, 0.0])
    duration = 0.3
    for _ in range(round(duration / DT)):
        q, v = solver.step(q, v, tau, DT)
    friction = solver.point_forces_N[:, 0].sum()
    if push <= 1.0:
        assert abs(v[0]) < 1e-6 and abs(q[0]) < 1e-6
        assert friction == pytest.approx(-force, rel=1e-6)
        assert set(solver.point_status) == {ContactStatus.STICK}
    else:
        acceleration = (force - MU * MASS * G) / MASS
        assert v[0] / duration == pytest.approx(acceleration, rel=1e-3)
        assert friction == pytest.approx(-MU * MASS * G, rel=1e-6)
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


@pytest.mark.parametrize("seed", range(6))
def test_a_dropped_block_comes_to_rest_without_bounce(seed):
    """Dropped nearly flat, slow spin: plastic landings, then the block never leaves the floor.

    (A fast-spinning rigid block landing on a corner may hop: its centripetal
    acceleration about the corner can exceed g. That is physics, not a bounce, and
    is left to the energy test below.)
    """
    rng = np.random.default_rng(seed)
    model, contacts = _block("corners")
    solver = CoulombContacts(model, contacts, FrictionalSettings(friction_coefficient=MU))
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
    assert np.abs(v).max() < 1e-6  # at rest
    assert solver.point_forces_N[:, 1].sum() == pytest.approx(MASS * G, rel=1e-6)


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
