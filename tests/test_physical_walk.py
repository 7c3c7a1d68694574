"""The paper's walk on a real floor, the start-up blend, sensed touchdowns."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.hybrid.events import Swap, Touchdown
from bipedctl.plant import FrictionalPlant
from bipedctl.plant import registry as plant_registry


@pytest.fixture(scope="module")
def physical_walk() -> bc.Trajectory:
    return bc.simulate(bc.load_scenario("paper-walk-physical"))


@pytest.mark.slow
def test_anftsm_walks_the_papers_ten_steps_on_a_physical_floor(physical_walk):
    traj = physical_walk
    summary = bc.summarize(traj)
    assert traj.outcome == "walked" and summary["steps_completed"] == 10
    assert summary["physically_valid"], summary["validity_reasons"]
    assert traj.record.plant.contact_model == "frictional" and traj.record.robot.soles
    # Every foot the phase has down carries load; no point pulls; friction within μ.
    down = traj.contact_forces_N[..., 1][traj.in_contact]
    assert down.min() > 0.0
    points = traj.contact_point_forces_N.reshape(-1, 2)
    mu = traj.record.plant.friction_coefficient
    assert points[:, 1].min() >= 0.0  # heel and toe both ≥ 0: the CoP is inside the sole
    assert np.all(np.abs(points[:, 0]) <= mu * points[:, 1] + 1e-6)
    limits = np.array(traj.record.robot.limits_Nm)
    assert np.all(np.abs(traj.u) <= limits + 1e-9)
    assert summary["max_hip_height_error_m"] < 0.05
    # The contact solver's record spans the whole run (the 0.5 s payload rebuilds the
    # plant): at least one contact step per sample, and every unconverged step counted.
    solver = summary["contact_solver"]
    assert solver["steps"] >= len(traj)
    assert solver["unconverged_steps"] <= 0.001 * solver["steps"]
    assert solver["worst_residual"] < 1e-6


@pytest.mark.slow
def test_a_blended_start_begins_at_the_state_and_joins_the_plan(simulated):
    paper = bc.load_scenario("paper")
    plain = simulated(paper)
    blended_scenario = replace(paper, simulation=replace(paper.simulation, reference_blend_s=0.1))
    blended = bc.simulate(blended_scenario)
    np.testing.assert_allclose(blended.theta_d[0], blended.theta[0], atol=1e-12)
    np.testing.assert_allclose(blended.dtheta_d[0], blended.dtheta[0], atol=1e-12)
    after = blended.t_s >= 0.1 - 1e-12
    planned = plain.t_s >= 0.1 - 1e-12
    n = min(after.sum(), planned.sum(), 400)  # before either run's touchdown moves things
    np.testing.assert_allclose(blended.theta_d[after][:n], plain.theta_d[planned][:n], atol=1e-12)
    # The paper's start asks 796 N·m of the stance ankle; a 0.1 s blend half that.
    ankle = blended.record.robot.actuator_names.index("left_ankle")
    assert np.abs(plain.u[:, ankle]).max() > 700.0
    assert np.abs(blended.u[:, ankle]).max() < 0.55 * np.abs(plain.u[:, ankle]).max()


class _ScriptedForces(FrictionalPlant):
    """The real frictional plant, but the swing foot's force sensor reads a script.

    Right foot normal force [N] by time, read at control samples (1 ms): a 2 ms brush
    at 0.300 s; a landing at 0.450 s that bounces off for the sample at 0.452 s, then
    stays loaded. (Windows centred between samples: the plant's clock sums dt.)
    """

    t_s = 0.0

    def step(self, q, v, tau, dt_s):
        self.t_s += dt_s
        return super().step(q, v, tau, dt_s)

    def foot_forces_N(self):
        forces = super().foot_forces_N().copy()
        t = self.t_s
        brush = 0.2995 <= t < 0.3015
        down = t >= 0.4495 and not 0.4515 <= t < 0.4525
        forces[1] = (0.0, 60.0 if (brush or down) else 0.0)
        return forces


@pytest.mark.slow
def test_a_brush_and_a_bounce_do_not_land_twice(monkeypatch):
    """The force must hold for the whole 3 ms debounce window: 0.453, 0.454, 0.455 s."""
    monkeypatch.setitem(plant_registry._PLANTS, "frictional", _ScriptedForces)
    traj = bc.simulate(bc.load_scenario("paper-physical"))
    touchdowns = traj.events_of(Touchdown)
    assert len(touchdowns) == 1  # not the brush (2 samples < 3)
    # Not 0.450 (no debounce) nor 0.452 (a debounce blind to the bounce at 0.452).
    assert touchdowns[0].t_s == pytest.approx(0.455, abs=1e-9)
    assert touchdowns[0].guard == "swing_foot_force_margin_N"
    dsp = traj.t_s[traj.phase == 1]
    assert dsp.min() == pytest.approx(touchdowns[0].t_s, abs=1e-9)
    assert np.all(traj.phase[traj.t_s > touchdowns[0].t_s] != 0)  # DSP until the end


@pytest.mark.slow
def test_without_debounce_the_brush_lands_in_the_air_and_the_verdict_says_so(monkeypatch):
    """A touchdown sensed in the air: the run goes on, and its plan is not held.

    The brush is taken for a landing: double support asks the front foot, in the air,
    to take the load; the rear foot unloads, the phase machine hands over to single
    support on the front foot, which is not on the ground: an unplanned lift-off.
    """
    monkeypatch.setitem(plant_registry._PLANTS, "frictional", _ScriptedForces)
    scenario = bc.load_scenario("paper-physical")
    scenario = replace(scenario, simulation=replace(scenario.simulation, touchdown_debounce_s=0.0))
    traj = bc.simulate(scenario)
    assert [round(e.t_s, 9) for e in traj.events_of(Touchdown)] == [0.3]
    (swap,) = traj.events_of(Swap)
    assert swap.cause == "lift-off" and swap.new_stance == "right"
    summary = bc.summarize(traj)
    assert summary.physics_respected and not summary.plan_held
    (lift,) = [c for c in summary.checks if c.name == "unplanned lift-off"]
    right_off = traj.in_contact[:, 1] & (traj.contact_point_status[:, 2:] == 0).all(axis=1)
    assert not lift.passed and lift.value == pytest.approx(right_off.sum() * 1e-3)
