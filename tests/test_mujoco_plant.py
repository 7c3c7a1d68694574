"""The MuJoCo plant against Pinocchio and closed forms.

The model MuJoCo builds from a robot must be the robot: its mass matrix and bias
forces are Pinocchio's (crba, nonLinearEffects) at random states of every shipped
robot, and so are its contact points and its contact-free step (semi-implicit
Euler of aba). Its floor is Coulomb's, softened: the block of tests/test_frictional.py
pushed below μmg stays (creeping at most 0.2 µm/s), above it slides at (F − μmg)/m;
on an incline it stays iff tan α ≤ μ. Its reported forces are the ones it applies:
Newton's and Euler's laws for the whole robot (Pinocchio's centroidal momentum
rate) balance them at every step, and a standing robot's floor carries its weight.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from test_frictional import _block, _resting

import bipedctl as bc
from bipedctl.errors import ConfigurationError, URDFError
from bipedctl.plant import ContactStatus
from bipedctl.plant import mujoco as mujoco_plant
from bipedctl.plant.mujoco import MujocoContacts, MujocoPlant, MujocoPlantError, MujocoSettings
from bipedctl.robot import SIDES

G = 9.81
MU = 0.5
DT = 1e-3
MASS = 2.0  # the block's
#: A double-support posture of the seed robot (feet 0.3 m apart, as tests/test_frictional.py).
THETA_STANDING = np.array([0.4390, 0.1291, 0.0, 0.4755, -0.055])


@pytest.fixture(scope="module")
def footed() -> bc.Robot:
    return bc.load_robot("five_link").with_feet()


def _standing(robot: bc.Robot) -> tuple[np.ndarray, np.ndarray]:
    return bc.StanceCoordinates(robot, "left").to_generalized(THETA_STANDING, np.zeros(5))


# -- the model is the robot ---------------------------------------------------------------


def _variants() -> list[tuple[str, str]]:
    """(robot, variant): every shipped robot as loaded (the humanoids on their URDF feet)."""
    pairs = [(name, "as loaded") for name in sorted(bc.shipped_robot_specs())]
    return pairs + [("five_link", "with_feet"), ("rabbit", "with_virtual_ankles")]


@pytest.mark.parametrize(("name", "variant"), _variants())
def test_mass_matrix_bias_forces_and_contact_points_equal_pinocchios(name, variant):
    robot = bc.load_robot(name)
    robot = robot if variant == "as loaded" else getattr(robot, variant)()
    plant = MujocoPlant(robot)
    model, data = robot.model, robot.model.createData()
    mj_model, mj_data = plant.contacts.mj_model, plant.contacts.mj_data
    assert mj_model.nq == mj_model.nv == model.nq == model.nv
    for j in range(1, model.njoints):  # the same coordinates, in the same order
        assert mj_model.joint(f"{model.names[j]}_0").qposadr[0] == model.joints[j].idx_q
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, v = rng.uniform(-1.0, 1.0, model.nq), rng.uniform(-3.0, 3.0, model.nv)
        mj_data.qpos[:], mj_data.qvel[:] = q, v
        mujoco.mj_forward(mj_model, mj_data)
        mass = np.zeros((model.nv, model.nv))
        for row, unit in zip(mass, np.eye(model.nv), strict=True):  # M eᵢ: any MuJoCo version
            mujoco.mj_mulM(mj_model, mj_data, row, unit)
        expected = pin.crba(model, data, q)
        expected = np.triu(expected) + np.triu(expected, 1).T
        np.testing.assert_allclose(mass, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
        bias = pin.nonLinearEffects(model, data, q, v)
        np.testing.assert_allclose(mj_data.qfrc_bias, bias, rtol=0, atol=1e-12 * np.abs(bias).max())
        pin.forwardKinematics(model, data, q)
        for point in plant.points:
            position = data.oMi[point.joint_id].act(point.placement.translation)
            np.testing.assert_allclose(
                mj_data.geom_xpos[mj_model.geom(point.name).id], position, rtol=0, atol=1e-14
            )


@pytest.mark.parametrize(("dt_s", "substeps"), [(DT, 4), (3.7e-4, 2), (1e-4, 1)])
def test_a_step_in_the_air_is_semi_implicit_euler_of_pinocchios_aba(footed, dt_s, substeps):
    """Steps of h = dt/n: v ← v + h·aba(q, v, τ), q ← q + h·v, n the fewest with h ≤ 0.25 ms."""
    plant = MujocoPlant(footed)
    model, data = footed.model, footed.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-0.5, 0.5, model.nq)
        q[1] = 2.0  # high above the floor
        v, tau = rng.uniform(-2.0, 2.0, model.nv), rng.uniform(-30.0, 30.0, model.nv)
        q_next, v_next = plant.step(q, v, tau, dt_s)
        q_euler, v_euler, h = q.copy(), v.copy(), dt_s / substeps
        for _ in range(substeps):
            v_euler = v_euler + h * pin.aba(model, data, q_euler, v_euler, tau)
            q_euler = q_euler + h * v_euler
        np.testing.assert_allclose(v_next, v_euler, rtol=0, atol=1e-12)
        np.testing.assert_allclose(q_next, q_euler, rtol=0, atol=1e-14)
        assert set(plant.point_status) == {ContactStatus.OPEN}
        assert not plant.point_forces_N.any()


def test_the_gap_mujoco_measures_is_the_points_height_at_any_foot_pitch(footed):
    """The sphere on the point and the floor at −r: the contact's distance is z_p itself."""
    plant = MujocoPlant(footed)
    mj_model, mj_data = plant.contacts.mj_model, plant.contacts.mj_data
    q, _ = _standing(footed)
    rng = np.random.default_rng(11)
    for _ in range(5):
        q_k = q.copy()
        q_k[[footed.leg(side).ankle_v for side in SIDES]] += rng.uniform(-0.3, 0.3, 2)
        q_k[1] -= plant.point_positions_m(q_k)[:, 1].max() + 1e-4  # all 0.1 mm or more down
        mj_data.qpos[:] = q_k
        mujoco.mj_forward(mj_model, mj_data)
        assert mj_data.ncon == len(plant.points)
        gaps = {mj_model.geom(int(geom)).name: gap
                for geom, gap in zip(mj_data.contact.geom[:, 1], mj_data.contact.dist,
                                     strict=True)}  # fmt: skip
        measured = [gaps[point.name] for point in plant.points]
        np.testing.assert_allclose(measured, plant.point_positions_m(q_k)[:, 1], atol=1e-15)


# -- the floor is Coulomb's ---------------------------------------------------------------


def _contacts(points: str, gravity: np.ndarray | None = None) -> MujocoContacts:
    model, points_ = _block(points, gravity)
    return MujocoContacts(model, points_, MujocoSettings(friction_coefficient=MU))


@pytest.mark.parametrize("push", [0.5, 0.9, 1.5, 3.0])
def test_a_pushed_block_sticks_below_mu_m_g_and_slides_with_the_closed_form_acceleration(push):
    """Below μmg it creeps at most 0.2 µm/s; above, every loaded point is on the cone's edge.

    MuJoCo's friction is a function of the slip velocity, so a stuck point creeps
    (here 0.08 µm/s at 0.5 μmg: 100 times less than at impratio 1). Sliding, its
    convex model (normal and friction in one cost) lets the contact separate a
    little, up to 0.3 mm at 1 m/s: the acceleration is (F − μmg)/m within 2 %
    (measured 1e-2 at 1.5 μmg, 2e-3 at 3 μmg).
    """
    contacts = _contacts("bottom")
    force = push * MU * MASS * G
    q, v = _resting("bottom"), np.zeros(3)
    tau = np.array([force, 0.0, 0.0])
    duration = 0.3
    for _ in range(round(duration / DT)):
        q, v = contacts.step(q, v, tau, DT)
        forces = contacts.point_forces_N
        loaded = forces[:, 1] > 0.0
        if push > 1.0:
            np.testing.assert_allclose(forces[loaded, 0], -MU * forces[loaded, 1], rtol=1e-9)
            assert set(contacts.point_status[loaded]) <= {ContactStatus.SLIP}
    if push <= 1.0:
        assert abs(v[0]) < 2e-7 and abs(q[0]) < 2e-6
        assert contacts.point_forces_N[:, 0].sum() == pytest.approx(-force, rel=1e-9)
        assert set(contacts.point_status) == {ContactStatus.STICK}
    else:
        acceleration = (force - MU * MASS * G) / MASS
        assert v[0] / duration == pytest.approx(acceleration, rel=2e-2)


@pytest.mark.parametrize("ratio", [0.9, 1.1])
def test_a_block_on_an_incline_stays_iff_tan_alpha_is_at_most_mu(ratio):
    """The incline as tilted gravity on flat ground: the same forces in the ground's frame."""
    alpha = np.arctan(ratio * MU)
    contacts = _contacts("bottom", G * np.array([np.sin(alpha), 0.0, -np.cos(alpha)]))
    q, v = _resting("bottom"), np.zeros(3)
    duration = 0.5
    for _ in range(round(duration / DT)):
        q, v = contacts.step(q, v, np.zeros(3), DT)
    if ratio <= 1.0:
        assert abs(v[0]) < 2e-7
    else:
        expected = G * (np.sin(alpha) - MU * np.cos(alpha))
        assert v[0] / duration == pytest.approx(expected, rel=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(4))
def test_a_dropped_block_comes_to_rest_carrying_its_weight(seed):
    """The soft floor gives: a corner landing at v goes less than v·t_c deep (measured ~v·t_c/2)."""
    rng = np.random.default_rng(seed)
    model, points = _block("corners")
    settings = MujocoSettings(friction_coefficient=MU)
    contacts = MujocoContacts(model, points, settings)
    data = model.createData()
    q = np.array([0.0, rng.uniform(0.1, 0.3), rng.uniform(-0.2, 0.2)])
    v = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-2, 0), rng.uniform(-1, 1)])
    corner = np.hypot(0.2, 0.05)
    landing_mps = np.hypot(v[1], np.sqrt(2 * G * q[1])) + abs(v[0]) + abs(v[2]) * corner
    deepest = 0.0
    for _ in range(1200):
        q, v = contacts.step(q, v, np.zeros(3), DT)
        pin.forwardKinematics(model, data, q)
        deepest = min(deepest, *(data.oMi[p.joint_id].act(p.placement.translation)[2]
                                 for p in points))  # fmt: skip
    assert -landing_mps * settings.timeconst_s < deepest < 0.0
    assert np.abs(v).max() < 1e-9
    assert contacts.point_forces_N[:, 1].sum() == pytest.approx(MASS * G, rel=1e-9)


# -- the reported forces are the ones applied ---------------------------------------------


def _posture_torques(robot, q, v, q_hold):
    """PD on every joint toward q_hold plus the joints' gravity share.

    The ankles' damping is small: an explicit damper on a light foot (3e-3 kg·m²
    about the ankle) is stable only for K_d < 2 I/dt, and on a soft floor the foot is
    not held rigidly as it is on the frictional one.
    """
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    joints, ankles = [], []
    for side in SIDES:
        leg = robot.leg(side)
        joints += [leg.hip_v, leg.knee_v, leg.ankle_v]
        ankles.append(leg.ankle_v)
    damping = np.full(robot.model.nv, 40.0)
    damping[ankles] = 1.0
    tau = np.zeros(robot.model.nv)
    tau[joints] = (-400.0 * (q[joints] - q_hold[joints]) - damping[joints] * v[joints]
                   + gravity[joints])  # fmt: skip
    return tau


def test_the_reported_forces_and_foot_moments_balance_the_robots_momentum_rate(footed):
    """At every step of a drop onto the soles and a sway on them: Newton and Euler.

    m c̈ = Σ f + m g, and L̇_G = Σ_feet (r_ankle − c) × F_foot + M_foot (y), with the
    plant's point forces and foot moments about the ankles (τ acts on the joints
    only). One MuJoCo step per plant step, so that Pinocchio's rate of the step's
    velocity change is exactly that step's.
    """
    plant = MujocoPlant(footed, MujocoSettings(max_substep_s=DT))
    model, data = footed.model, footed.model.createData()
    q_hold, v = _standing(footed)
    q = q_hold.copy()
    q[1] += 0.002  # dropped from 2 mm
    weight = footed.total_mass_kg * model.gravity.linear[[0, 2]]
    loaded_steps = 0
    for k in range(400):
        sway = q_hold.copy()
        sway[footed.leg("left").hip_v] += 0.1 * np.sin(2 * np.pi * k * DT)
        ankles = [plant.foot_state(q, v, side)[0] for side in SIDES]
        q_next, v_next = plant.step(q, v, _posture_torques(footed, q, v, sway), DT)
        pin.computeCentroidalMomentumTimeVariation(model, data, q, v, (v_next - v) / DT)
        com = data.com[0][[0, 2]]
        forces = plant.point_forces_N.sum(axis=0)
        # To rounding: the forces pass through MuJoCo's and Pinocchio's solves with M.
        scale = 1e-10 * max(np.abs(forces).max(), np.abs(weight).max())
        np.testing.assert_allclose(data.dhg.linear[[0, 2]], forces + weight, rtol=0, atol=scale)
        moment = plant.foot_moments_Nm().sum() + sum(
            (ankle[1] - com[1]) * force[0] - (ankle[0] - com[0]) * force[1]
            for ankle, force in zip(ankles, plant.foot_forces_N(), strict=True)
        )  # fmt: skip
        assert data.dhg.angular[1] == pytest.approx(moment, abs=scale)
        loaded_steps += bool(plant.point_status.any())
        q, v = q_next, v_next
    assert loaded_steps > 350


@pytest.mark.slow
def test_a_standing_robot_carries_its_weight_with_the_cop_under_the_com(footed):
    plant = MujocoPlant(footed)
    q_hold, v = _standing(footed)
    q = q_hold.copy()
    for _ in range(1200):
        q, v = plant.step(q, v, _posture_torques(footed, q, v, q_hold), DT)
    assert np.abs(v).max() < 1e-5  # at rest, but for the creep
    forces = plant.point_forces_N
    weight = footed.total_mass_kg * footed.gravity_mps2
    assert forces[:, 1].sum() == pytest.approx(weight, rel=1e-6)
    assert abs(forces[:, 0].sum()) < 1e-6 * weight
    points = plant.point_positions_m(q)
    assert (-1e-5 < points[:, 1]).all() and (points[:, 1] < 0.0).all()  # sunk by µm
    cop = (points[:, 0] * forces[:, 1]).sum() / forces[:, 1].sum()
    com = pin.centerOfMass(footed.model, footed.model.createData(), q)
    assert abs(cop - com[0]) < 1e-3
    assert set(plant.point_status.tolist()) == {ContactStatus.STICK}


# -- state, settings and errors --------------------------------------------------------------


def test_with_robot_carries_the_warm_start_and_counters_and_builds_the_new_robot(footed):
    plant = MujocoPlant(footed)
    q_hold, v = _standing(footed)
    q = q_hold.copy()
    for _ in range(50):
        q, v = plant.step(q, v, _posture_torques(footed, q, v, q_hold), DT)
    tau = _posture_torques(footed, q, v, q_hold)
    same = plant.with_robot(footed)
    old, new = plant.contacts, same.contacts
    np.testing.assert_array_equal(new.mj_data.qacc_warmstart, old.mj_data.qacc_warmstart)
    assert (new.steps, new.unconverged_steps) == (old.steps, old.unconverged_steps) != (0, 0)
    expected = plant.step(q, v, tau, DT)
    for actual, wanted in zip(same.step(q, v, tau, DT), expected, strict=True):
        np.testing.assert_array_equal(actual, wanted)
    heavier = footed.with_payload("torso", 5.0)
    moved = plant.with_robot(heavier)
    assert moved.robot is heavier
    subtree_mass = moved.contacts.mj_model.body_subtreemass[0]
    assert subtree_mass == pytest.approx(heavier.total_mass_kg, rel=1e-14)


def test_the_phase_machine_calls_change_nothing(footed):
    plant = MujocoPlant(footed)
    v = np.arange(footed.model.nv, dtype=float)
    v_plus, impulses = plant.touch_down(np.zeros(footed.model.nq), v, SIDES)
    assert v_plus is v and impulses.shape == (2, 2) and not impulses.any()


@pytest.mark.parametrize(
    "change",
    [{"cone": "conic"}, {"solver": "lbfgs"}, {"friction_coefficient": -0.1},
     {"timeconst_s": 0.0}, {"impedance_max": 1.0}, {"iterations": 0}],
)  # fmt: skip
def test_a_setting_out_of_range_is_refused_with_its_name(footed, change):
    with pytest.raises(ConfigurationError, match=next(iter(change)).split("_")[0]):
        MujocoPlant(footed, MujocoSettings(**change))


def test_a_joint_mujoco_cannot_model_is_refused():
    with pytest.raises(URDFError, match="JointModelSpherical"):
        mujoco_plant._dofs(pin.JointModelSpherical())


def test_without_mujoco_the_plant_says_how_to_install_it(monkeypatch, footed):
    """A fresh copy of the module imported as if mujoco were not installed."""
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco: ImportError
    spec = importlib.util.spec_from_file_location("mujoco_plant_copy", mujoco_plant.__file__)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)  # its dataclasses look it up
    spec.loader.exec_module(module)
    with pytest.raises(module.MujocoPlantError, match=r'pip install "bipedctl\[mujoco\]"'):
        module.MujocoPlant(footed)
    assert issubclass(module.MujocoPlantError, bc.BipedctlError)
    assert MujocoPlantError is not module.MujocoPlantError  # the installed module untouched


# -- the walk --------------------------------------------------------------------------------


@pytest.mark.slow
def test_the_paper_walk_on_a_physical_floor_walks_its_ten_steps_on_mujoco():
    """Closed loop on MuJoCo: ten steps, every contact force inside the friction cone."""
    scenario = bc.load_scenario("paper-walk-physical").on_plant("mujoco")
    mu = scenario.plant.friction_coefficient
    simulator = bc.Simulator(scenario)
    assert isinstance(simulator.loop.plant, MujocoPlant)
    traj = simulator.run()
    assert traj.record.plant.contact_model == "mujoco" and not traj.record.plant.holds_feet
    assert traj.outcome == "walked" and traj.result.steps_completed == 10
    forces = traj.contact_point_forces_N
    assert (forces[..., 1] >= 0.0).all()
    assert (np.abs(forces[..., 0]) <= mu * forces[..., 1] * (1 + 1e-9) + 1e-9).all()


def test_a_mujoco_run_records_mujoco_as_what_stepped_its_plant():
    """MuJoCo steps its plant on the compiled path too: the record says so, not "compiled"."""
    scenario = bc.load_scenario("paper-walk-physical").on_plant("mujoco")
    for backend in ("compiled", "python"):
        simulation = dataclasses.replace(scenario.simulation, backend=backend, max_time_s=0.01)
        traj = bc.Simulator(dataclasses.replace(scenario, simulation=simulation)).run()
        assert traj.record.plant.backend == "mujoco"
