"""The paper's walk on a real floor, the start-up blend, sensed touchdowns."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import bipedctl as bc
from bipedctl.hybrid import simulator as simulator_module
from bipedctl.plant import FrictionalPlant


@pytest.fixture(scope="module")
def physical_walk() -> bc.Trajectory:
    return bc.simulate(bc.load_scenario("paper-walk-physical"))


def test_anftsm_walks_the_papers_ten_steps_on_a_physical_floor(physical_walk):
    traj = physical_walk
    summary = bc.summarize(traj)
    assert traj.outcome == "walked" and summary["steps_completed"] == 10
    assert summary["physically_valid"], summary["validity_reasons"]
    assert traj.meta["contact_model"] == "frictional" and traj.meta["soles"]
    # Every foot the phase has down carries load; no point pulls; friction within μ.
    down = traj.contact_forces_N[..., 1][traj.in_contact]
    assert down.min() > 0.0
    points = traj.contact_point_forces_N.reshape(-1, 2)
    mu = traj.meta["friction_coefficient"]
    assert points[:, 1].min() >= 0.0  # heel and toe both ≥ 0: the CoP is inside the sole
    assert np.all(np.abs(points[:, 0]) <= mu * points[:, 1] + 1e-6)
    limits = np.array(traj.meta["torque_limits_Nm"])
    assert np.all(np.abs(traj.u) <= limits + 1e-9)
    assert summary["max_hip_height_error_m"] < 0.05
    # The contact solver's record spans the whole run (the 0.5 s payload rebuilds the
    # plant): at least one contact step per sample, and every unconverged step counted.
    solver = summary["contact_solver"]
    assert solver["steps"] >= len(traj)
    assert solver["unconverged_steps"] <= 0.001 * solver["steps"]
    assert solver["worst_residual"] < 1e-6


def test_a_blended_start_begins_at_the_state_and_joins_the_plan():
    paper = bc.load_scenario("paper")
    plain = bc.simulate(paper)
    blended_scenario = replace(paper, simulation=replace(paper.simulation, reference_blend_s=0.1))
    blended = bc.simulate(blended_scenario)
    np.testing.assert_allclose(blended.theta_d[0], blended.theta[0], atol=1e-12)
    np.testing.assert_allclose(blended.dtheta_d[0], blended.dtheta[0], atol=1e-12)
    after = blended.t_s >= 0.1 - 1e-12
    planned = plain.t_s >= 0.1 - 1e-12
    n = min(after.sum(), planned.sum(), 400)  # before either run's touchdown moves things
    np.testing.assert_allclose(blended.theta_d[after][:n], plain.theta_d[planned][:n], atol=1e-12)
    # The paper's start asks 796 N·m of the stance ankle; a 0.1 s blend half that.
    ankle = blended.meta["actuator_names"].index("left_ankle")
    assert np.abs(plain.u[:, ankle]).max() > 700.0
    assert np.abs(blended.u[:, ankle]).max() < 0.55 * np.abs(plain.u[:, ankle]).max()


class _ScriptedForces(FrictionalPlant):
    """The real frictional plant, but the swing foot's force sensor reads a script.

    Right foot normal force [N] by time: a 2 ms brush at 0.30 s, a landing from
    0.45 s, a 3 ms bounce at 0.47 s, loaded again after.
    """

    t_s = 0.0

    def step(self, q, v, tau, dt_s):
        self.t_s += dt_s
        return super().step(q, v, tau, dt_s)

    def foot_forces_N(self):
        forces = super().foot_forces_N().copy()
        t = self.t_s
        brush = 0.300 <= t < 0.302
        down = t >= 0.450 and not 0.470 <= t < 0.473
        forces[1] = (0.0, 60.0 if (brush or down) else 0.0)
        return forces


def test_a_brush_and_a_bounce_do_not_land_twice(monkeypatch):
    monkeypatch.setattr(simulator_module, "FrictionalPlant", _ScriptedForces)
    scenario = bc.load_scenario("paper-physical")
    scenario = replace(scenario, simulation=replace(scenario.simulation, max_time_s=0.6))
    traj = bc.simulate(scenario)
    touchdowns = traj.events_of("touchdown")
    assert len(touchdowns) == 1  # not the brush (2 ms < the 3 ms debounce), not the bounce
    # Sensed at the sample after three loaded samples from 0.450 s.
    assert touchdowns[0]["t_s"] == pytest.approx(0.453, abs=1.5e-3)
    assert touchdowns[0]["guard"] == "swing_foot_force_margin_N"
    dsp = traj.t_s[traj.phase == 1]
    assert dsp.min() == pytest.approx(touchdowns[0]["t_s"], abs=1e-9)
    assert np.all(traj.phase[traj.t_s > touchdowns[0]["t_s"]] != 0)  # DSP until the end
