"""Stance coordinates: reduced dynamics against the closed form, maps, Jacobians, power."""

from __future__ import annotations

import numpy as np
import pytest
from closed_form import SEED, paper_dynamics, paper_swing_foot, paper_swing_foot_jacobian
from conftest import random_state

import bipedctl as bc
from bipedctl.actuation import single_support_torques
from bipedctl.model.coordinates import SIGMA, T_SWITCH
from bipedctl.plant import IdealPlant


def _closed_form_params(mass_scale: float, inertia_scale: float, torso_payload_kg: float) -> dict:
    params = {key: value.copy() for key, value in SEED.items()}
    params["masses"] = params["masses"] * mass_scale
    params["inertias"] = params["inertias"] * inertia_scale
    params["masses"][2] += torso_payload_kg
    return params


@pytest.mark.parametrize("stance", ["left", "right"])
@pytest.mark.parametrize(
    ("mass_scale", "inertia_scale", "payload"), [(1.0, 1.0, 0.0), (1.2, 1.2, 0.0), (1.2, 0.7, 5.0)]
)
def test_reduced_dynamics_equal_corrected_closed_form(
    robot, rng, stance, mass_scale, inertia_scale, payload
):
    plant = robot.perturbed(mass_scale=mass_scale, inertia_scale=inertia_scale)
    if payload:
        plant = plant.with_payload(link="torso", mass=payload)
    coords = bc.StanceCoordinates(plant, stance=stance)
    params = _closed_form_params(mass_scale, inertia_scale, payload)
    for _ in range(20):
        theta, dtheta = random_state(rng)
        D, h = coords.dynamics(theta, dtheta)
        D_ref, h_ref = paper_dynamics(theta, dtheta, **params)
        np.testing.assert_allclose(D, D_ref, rtol=0, atol=1e-9)
        np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("stance", ["left", "right"])
def test_state_maps_round_trip_and_pin_the_stance_foot(robot, rng, stance):
    coords = bc.StanceCoordinates(robot, stance=stance)
    plant = IdealPlant(robot)
    for _ in range(10):
        theta, dtheta = random_state(rng)
        anchor = rng.uniform(-1, 1, 2)
        q, v = coords.to_generalized(theta, dtheta, stance_foot_position=anchor)
        back, dback = coords.from_generalized(q, v)
        np.testing.assert_allclose(back, theta, atol=1e-14)
        np.testing.assert_allclose(dback, dtheta, atol=1e-14)
        foot, foot_velocity = plant.foot_state(q, v, stance)
        np.testing.assert_allclose(foot, anchor, atol=1e-14)
        np.testing.assert_allclose(foot_velocity, 0.0, atol=1e-13)


def test_swing_foot_position_and_jacobian_match_closed_form_and_finite_differences(robot, rng):
    coords = bc.StanceCoordinates(robot, stance="left")
    lengths = SEED["lengths"]
    eps = 1e-6
    for _ in range(10):
        theta, dtheta = random_state(rng)
        position, jac, drift = coords.swing_foot(theta, dtheta)
        np.testing.assert_allclose(position, paper_swing_foot(theta, lengths), atol=1e-14)
        np.testing.assert_allclose(jac, paper_swing_foot_jacobian(theta, lengths), atol=1e-14)
        fd_jac = np.column_stack(
            [
                (coords.swing_foot(theta + eps * e, dtheta)[0]
                 - coords.swing_foot(theta - eps * e, dtheta)[0]) / (2 * eps)
                for e in np.eye(5)
            ]
        )  # fmt: skip
        np.testing.assert_allclose(jac, fd_jac, atol=1e-9)
        # J̇θ̇ = d/dε J(θ + ε θ̇) θ̇ at ε = 0.
        jac_plus = coords.swing_foot(theta + eps * dtheta, dtheta)[1]
        jac_minus = coords.swing_foot(theta - eps * dtheta, dtheta)[1]
        np.testing.assert_allclose(drift, (jac_plus - jac_minus) @ dtheta / (2 * eps), atol=1e-7)


def _floating_base_projection(coords, theta, dtheta):
    """D = Φᵀ M Φ and h = Φᵀ (n + M q̈₀) on the robot's own floating-base model."""
    import pinocchio as pin

    model, data = coords.robot.model, coords.robot.model.createData()
    q, v = coords.to_generalized(theta, dtheta)
    phi = coords.phi(theta)
    mass = pin.crba(model, data, q)
    bias = pin.nonLinearEffects(model, data, q, v)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    frame = coords.robot.leg(coords.stance).foot_frame_id
    drift = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED).linear
    base_acceleration = np.zeros(model.nv)
    base_acceleration[[0, 1]] = -drift[[0, 2]]  # the base x, z columns of J_foot are I
    return phi.T @ mass @ phi, phi.T @ (bias + mass @ base_acceleration)


def _load(name: str) -> bc.Robot:
    """A shipped robot; "<name>+feet" with its [foot] bodies (robot.with_feet)."""
    base, _, feet = name.partition("+")
    robot = bc.load_robot(base)
    return robot.with_feet() if feet else robot


@pytest.mark.parametrize(
    "name",
    ["five_link", "five_link+feet", "rabbit", "bolt", "talos", "g1", "icub", "simple_humanoid"],
)
@pytest.mark.parametrize("stance", ["left", "right"])
def test_stance_rooted_dynamics_equal_the_floating_base_projection(name, stance, rng):
    robot = _load(name).perturbed(mass_scale=1.3, inertia_scale=0.8)
    robot = robot.with_payload(link="torso", mass=2.0, offset=(0.03, 0.0, 0.05))
    coords = bc.StanceCoordinates(robot, stance=stance)
    for _ in range(10):
        theta = coords.from_generalized(robot.neutral_configuration(), np.zeros(robot.model.nv))[0]
        theta = theta + rng.uniform(-0.4, 0.4, 5)
        dtheta = rng.uniform(-2.0, 2.0, 5)
        D_ref, h_ref = _floating_base_projection(coords, theta, dtheta)
        D, h = coords.dynamics(theta, dtheta)
        scale = max(1.0, float(np.abs(D_ref).max()))
        np.testing.assert_allclose(D, D_ref, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(
            h, h_ref, rtol=0, atol=1e-11 * max(1.0, float(np.abs(h_ref).max()))
        )


@pytest.mark.parametrize("name", ["five_link", "five_link+feet", "icub"])
def test_phi_is_the_derivative_of_the_generalized_configuration(name, rng):
    coords = bc.StanceCoordinates(_load(name), stance="right")
    eps = 1e-6
    theta, dtheta = random_state(rng)
    phi = coords.phi(theta)
    fd = np.column_stack(
        [
            (coords.to_generalized(theta + eps * e, dtheta)[0]
             - coords.to_generalized(theta - eps * e, dtheta)[0]) / (2 * eps)
            for e in np.eye(5)
        ]
    )  # fmt: skip
    np.testing.assert_allclose(phi, fd, atol=1e-9)


@pytest.mark.parametrize("name", ["five_link", "five_link+feet"])
@pytest.mark.parametrize("stance", ["left", "right"])
def test_virtual_power_of_joint_torques_equals_paper_torques(name, rng, stance):
    robot = _load(name)
    coords = bc.StanceCoordinates(robot, stance=stance)
    legs = {side: robot.leg(side) for side in ("left", "right")}
    for _ in range(10):
        theta, dtheta = random_state(rng)
        _, v = coords.to_generalized(theta, dtheta)
        T_theta = rng.normal(0.0, 20.0, 5)
        u = single_support_torques(coords, T_theta)
        # Actuator rates written out independently: joint rates, and each shank's
        # absolute pitch rate = base pitch + hip + knee rates (all axes +y here); with
        # feet the ankle rate relative to a level foot is that rate too.
        phi_dot = np.array(
            [
                v[legs["left"].hip_v],
                v[legs["left"].knee_v],
                v[legs["right"].hip_v],
                v[legs["right"].knee_v],
                v[2] + v[legs["left"].hip_v] + v[legs["left"].knee_v],
                v[2] + v[legs["right"].hip_v] + v[legs["right"].knee_v],
            ]
        )
        np.testing.assert_allclose(u @ phi_dot, T_theta @ dtheta, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(coords.generalized_torques(u), T_theta, atol=1e-12)
        swing_ankle = 4 if stance == "right" else 5
        stance_ankle = 9 - swing_ankle
        assert u[swing_ankle] == 0.0
        # Errata §2: the stance-ankle torque is u1 = Σ σ_i Tθ_i.
        assert u[stance_ankle] == pytest.approx(SIGMA @ T_theta, abs=1e-12)


def test_relabel_of_a_double_support_state_is_t_switch(robot, rng):
    left = bc.StanceCoordinates(robot, stance="left")
    right = bc.StanceCoordinates(robot, stance="right")
    for _ in range(5):
        theta, dtheta = random_state(rng)
        q, v = left.to_generalized(theta, dtheta)
        relabelled, drelabelled = right.from_generalized(q, v)
        np.testing.assert_allclose(relabelled, T_SWITCH @ theta, atol=1e-14)
        np.testing.assert_allclose(drelabelled, T_SWITCH @ dtheta, atol=1e-14)


def test_bad_state_shape_names_the_problem(robot):
    coords = bc.StanceCoordinates(robot)
    with pytest.raises(bc.ConfigurationError, match="shape"):
        coords.dynamics(np.zeros(4), np.zeros(5))
    with pytest.raises(bc.ConfigurationError, match="'middle'"):
        bc.StanceCoordinates(robot, stance="middle")


@pytest.mark.parametrize("stance", ["left", "right"])
def test_feet_add_the_swing_foot_mass_at_the_ankle_and_stay_level(robot, rng, stance):
    """Closed form: a level-held foot of mass m adds m Jᵀ J to D and m (Jᵀ J̇θ̇ + g J_z) to h."""
    import pinocchio as pin

    footed = robot.with_feet()
    mass = robot.spec.foot.mass_kg
    point, feet = bc.StanceCoordinates(robot, stance), bc.StanceCoordinates(footed, stance)
    model, data = footed.model, footed.model.createData()
    for _ in range(10):
        theta, dtheta = random_state(rng)
        _, jac, drift = point.swing_foot(theta, dtheta)
        D_point, h_point = point.dynamics(theta, dtheta)
        D_feet, h_feet = feet.dynamics(theta, dtheta)
        np.testing.assert_allclose(D_feet - D_point, mass * jac.T @ jac, atol=1e-12)
        np.testing.assert_allclose(h_feet - h_point, mass * (jac.T @ drift + 9.81 * jac[1]),
                                   atol=1e-11)  # fmt: skip
        q, v = feet.to_generalized(theta, dtheta)
        pin.forwardKinematics(model, data, q, v)
        for side in ("left", "right"):
            sole = footed.leg(side).sole_frame_id
            rotation = pin.updateFramePlacement(model, data, sole).rotation
            np.testing.assert_allclose(rotation, np.eye(3), atol=1e-14)
            spin = pin.getFrameVelocity(model, data, sole, pin.LOCAL_WORLD_ALIGNED).angular
            np.testing.assert_allclose(spin, 0.0, atol=1e-14)
