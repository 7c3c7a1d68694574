"""Hybrid plant dynamics: energy conservation, impact map, standing equilibrium."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import THETA_PAPER_0

import bipedctl as bc
from bipedctl.plant import DEFAULT_PLANT_DT_S, IdealPlant

_THETA = THETA_PAPER_0 + np.array([0.0, 0.0, 0.05, 0.0, 0.0])


def _energy_drift(plant, q, v, dt_s, duration_s=0.5):
    energy_0 = sum(plant.energy(q, v))
    tau = np.zeros(plant.model.nv)
    for _ in range(round(duration_s / dt_s)):
        q, v = plant.step(q, v, tau, dt_s)
    return (sum(plant.energy(q, v)) - energy_0) / abs(energy_0), q


def _consistent_double_support_state(robot, rng):
    coords = bc.StanceCoordinates(robot, "left")
    plant = IdealPlant(robot)
    q, _ = coords.to_generalized(_THETA, np.zeros(5))
    jac = plant.contact_jacobian(q, ("left", "right"))
    null = np.eye(robot.model.nv) - np.linalg.pinv(jac) @ jac
    return q, null @ rng.normal(0.0, 1.0, robot.model.nv)


def test_passive_single_support_conserves_energy_at_fourth_order(robot):
    plant = IdealPlant(robot)
    coords = bc.StanceCoordinates(robot, "left")
    q, v = coords.to_generalized(_THETA, np.array([0.5, -0.3, 0.2, 1.0, -0.5]))
    plant.hold(q, ["left"])
    drift, q_end = _energy_drift(plant, q, v, DEFAULT_PLANT_DT_S)
    drift_half, _ = _energy_drift(plant, q, v, DEFAULT_PLANT_DT_S / 2)
    assert abs(q_end[2] - q[2]) > 1.0, "the robot must actually fall for this to test anything"
    # Measured 1.2e-6 at the default dt = 1 ms; RK4's error shrinks 16x per halving of dt.
    assert abs(drift) < 2e-6
    assert 10.0 < abs(drift / drift_half) < 25.0


def test_passive_double_support_conserves_energy_at_fourth_order(robot, rng):
    plant = IdealPlant(robot)
    q, v = _consistent_double_support_state(robot, rng)
    plant.hold(q, ["left", "right"])
    drift, _ = _energy_drift(plant, q, v, DEFAULT_PLANT_DT_S)
    drift_half, _ = _energy_drift(plant, q, v, DEFAULT_PLANT_DT_S / 2)
    # Measured 3.8e-5 at the default dt = 1 ms (a fast closed-chain motion), 12x less at dt/2.
    assert abs(drift) < 5e-5
    assert 10.0 < abs(drift / drift_half) < 25.0


def test_constraint_forces_satisfy_the_kkt_system(robot, rng):
    plant = IdealPlant(robot)
    q, v = _consistent_double_support_state(robot, rng)
    tau = np.concatenate([np.zeros(3), rng.normal(0.0, 10.0, 4)])
    plant.hold(q, ["left", "right"])
    ddq = plant.forward(q, v, tau)
    forces = plant.foot_forces_N().reshape(-1)
    data = robot.model.createData()
    mass = pin.crba(robot.model, data, q)
    nle = pin.nonLinearEffects(robot.model, data, q, v)
    jac = plant.contact_jacobian(q, ("left", "right"))
    np.testing.assert_allclose(mass @ ddq + nle, tau + jac.T @ forces, atol=1e-9)
    # Anchored where they are and consistent in velocity: J q̈ + J̇ q̇ = 0.
    eps = 1e-6
    feet_velocity = [
        np.concatenate([plant.foot_state(q + s * eps * v, v + s * eps * ddq, side)[1]
                        for side in ("left", "right")])
        for s in (1.0, -1.0)
    ]  # fmt: skip
    np.testing.assert_allclose((feet_velocity[0] - feet_velocity[1]) / (2 * eps), 0.0, atol=1e-6)


def test_double_impact_stops_both_feet_and_is_the_mass_weighted_projection(robot, rng):
    plant = IdealPlant(robot)
    coords = bc.StanceCoordinates(robot, "left")
    data = robot.model.createData()
    for _ in range(10):
        q, v_minus = coords.to_generalized(_THETA, rng.normal(0.0, 1.0, 5))
        v_plus, impulses = plant.impact(q, v_minus)
        jac = plant.contact_jacobian(q, ("left", "right"))
        np.testing.assert_allclose(jac @ v_plus, 0.0, atol=1e-10)
        kinetic_minus = plant.energy(q, v_minus)[0]
        kinetic_plus = plant.energy(q, v_plus)[0]
        assert kinetic_plus <= kinetic_minus + 1e-12
        # Independent: v+ = v- − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ J v-, Λ = −(J M⁻¹ Jᵀ)⁻¹ J v-.
        mass_inv = np.linalg.inv(pin.crba(robot.model, data, q))
        delassus = jac @ mass_inv @ jac.T
        impulse_ref = -np.linalg.solve(delassus, jac @ v_minus)
        np.testing.assert_allclose(v_plus, v_minus + mass_inv @ jac.T @ impulse_ref, atol=1e-10)
        np.testing.assert_allclose(impulses.reshape(-1), impulse_ref, atol=1e-10)


def test_impulse_signs_are_reported_not_assumed(robot):
    """A stance foot moving up is pulled down by the impact: its normal impulse is negative."""
    plant = IdealPlant(robot)
    coords = bc.StanceCoordinates(robot, "left")
    q, _ = coords.to_generalized(_THETA, np.zeros(5))
    v_minus = np.zeros(robot.model.nv)
    v_minus[1] = 0.5  # whole body moving up: both feet would leave the ground
    _, impulses = plant.impact(q, v_minus)
    assert impulses[0, 1] < 0 and impulses[1, 1] < 0
    v_minus[1] = -0.5
    _, impulses = plant.impact(q, v_minus)
    assert impulses[0, 1] > 0 and impulses[1, 1] > 0


def test_standing_with_gravity_compensation_is_an_equilibrium(robot):
    plant = IdealPlant(robot)
    coords = bc.StanceCoordinates(robot, "left")
    q, v = coords.to_generalized(_THETA, np.zeros(5))
    plant.hold(q, ["left", "right"])
    selection = coords.actuator_selection
    jac = plant.contact_jacobian(q, ("left", "right"))
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    # Any u with S u + Jᵀ λ = g holds the robot still; take the least-squares one.
    solution = np.linalg.lstsq(np.hstack([selection, jac.T]), gravity, rcond=None)[0]
    tau = selection @ solution[:6]
    ddq = plant.forward(q, v, tau)
    np.testing.assert_allclose(ddq, 0.0, atol=1e-9)
    weight = robot.total_mass_kg * 9.81
    assert plant.foot_forces_N()[:, 1].sum() == pytest.approx(weight, rel=1e-12)
    assert plant.foot_forces_N()[:, 0].sum() == pytest.approx(0.0, abs=1e-9)


def test_torso_torque_enters_inside_the_constraint_solve(robot):
    plant = IdealPlant(robot)
    coords = bc.StanceCoordinates(robot, "left")
    q, v = coords.to_generalized(_THETA, np.zeros(5))
    plant.hold(q, ["left", "right"])
    tau_ext = plant.link_torque("torso", 5.0)
    assert tau_ext[2] == 5.0 and np.count_nonzero(tau_ext) == 1
    ddq = plant.forward(q, v, tau_ext)
    jac = plant.contact_jacobian(q, ("left", "right"))
    # The feet stay on the ground: the torque is balanced by the contact forces.
    np.testing.assert_allclose(jac @ ddq, 0.0, atol=1e-9)
    assert abs(ddq[2]) > 0.1
