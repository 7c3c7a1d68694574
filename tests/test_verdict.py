"""The verdict on hand-built runs whose answers are known: each check fails only when it should.

A hand-built run (tests/hand_built.py) has two point feet, six actuators and μ = 0.7
unless a test says otherwise; samples are 10 ms apart and the sensing time is 30 ms
(three samples).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hand_built import trajectory, with_record

from bipedctl.hybrid import events
from bipedctl.outputs import metrics, verdict
from bipedctl.robot.spec import SoleSpec

SOLE = SoleSpec((-0.05, 0.0), (0.15, 0.0))


def standing(n: int = 10, *, held: bool = True, soles: bool = False, **record) -> object:
    """Both feet down and loaded (100 N each, no tangential force), six 10 N·m motors."""
    traj = trajectory(n=n)
    traj.in_contact[:] = True
    traj.contact_forces_N[..., 1] = 100.0
    traj.feet_position_m[:, 1, 0] = 0.3
    points = ("left_heel", "left_toe", "right_heel", "right_toe") if soles else (
        "left_foot", "right_foot")  # fmt: skip
    forces = np.zeros((n, len(points), 2))
    forces[..., 1] = 50.0 if soles else 100.0
    status = np.ones((n, len(points)), dtype=np.int8)  # stick
    traj = dataclasses.replace(traj, contact_point_forces_N=forces, contact_point_status=status)
    return with_record(traj, **{
        "friction_coefficient": 0.5, "torque_limits_Nm": (10.0,) * 6, "sole": SOLE,
        "contact_points": points, "soles": soles, "holds_feet": held,
        "contact_model": "ideal" if held else "frictional", **record,
    })  # fmt: skip


def check(traj, name):
    (found,) = [c for c in verdict.physics_checks(traj) + verdict.plan_checks(traj)
                if c.name == name]  # fmt: skip
    return found


def test_a_run_within_every_bound_passes_with_its_margins_in_closed_form():
    traj = standing()
    traj.contact_forces_N[4, 0, 0] = 20.0  # the left foot's friction use: 20/(0.5·100) = 0.4
    traj.u[:, 0] = 7.5  # 2.5 N·m from its limit
    summary = metrics.summarize(traj)
    assert summary.physics_respected and summary.plan_held and summary.physically_valid
    assert summary.validity_reasons == ()
    assert summary.margins.friction_use == pytest.approx(0.4)
    assert summary.margins.torque_margin_Nm == pytest.approx(2.5)
    assert summary.margins.min_normal_force_N == 100.0
    assert summary.verdict == "walked, 1 step; physics respected; plan held"


def test_on_a_held_plant_tension_friction_and_torque_are_findings_with_their_numbers():
    traj = standing()
    traj.contact_forces_N[3, 0, 1] = -20.0  # the ground pulls the left foot
    traj.contact_forces_N[5, 1, 0] = 60.0  # 60/(0.5 · 100) = 1.2 of μ
    traj.u[7, 2] = 12.0  # over its 10 N·m limit (no motor clips it: limits not applied)
    tension, friction, torque = (check(traj, n) for n in ("tension", "friction", "torque"))
    assert not tension.passed and tension.value == -20.0 and tension.first_t_s == 0.03
    assert not friction.passed and friction.value == pytest.approx(1.2)
    assert not friction.by_construction and friction.first_t_s == 0.05
    assert not torque.passed and torque.value == pytest.approx(2.0)
    assert "right_hip 12 > 10" in torque.detail
    summary = metrics.summarize(traj)
    assert not summary.physics_respected and not summary.physically_valid
    assert summary.verdict.startswith("walked, 1 step; physics NOT respected (tension, friction")


def test_a_pulling_impact_is_tension_and_its_impulse_ratio_is_friction():
    traj = standing()
    touchdown = events.Touchdown(
        0.05, step=0, side="right", timing="on_time", guard="swing_foot_height_m",
        time_in_ssp_s=0.05, foot_height_m=0.0, foot_velocity_mps=[0.0, -0.1],
        kinetic_energy_before_J=1.0, kinetic_energy_after_J=0.5,
        impulses_Ns={"left": [0.0, -1.0], "right": [3.0, 4.0]},
    )  # fmt: skip
    traj = dataclasses.replace(traj, events=[touchdown])
    tension = check(traj, "tension")
    assert not tension.passed  # the left foot's impulse pulls, though every force presses
    assert tension.value == 100.0 and tension.first_t_s == 0.05
    assert "left foot at t = 0.050 s (normal impulse -1 N·s)" in tension.detail
    assert check(traj, "friction").value == pytest.approx(3.0 / (0.5 * 4.0))


def test_on_a_floor_the_physics_holds_by_construction_and_says_so():
    traj = standing(held=False, torque_limits_applied=True)
    traj.u[:, 1] = 10.0  # at its limit: the motor clipped it
    for name in ("tension", "friction", "CoP", "torque"):
        found = check(traj, name)
        assert found.passed and found.by_construction, name
    assert metrics.summarize(traj).verdict.endswith("physics respected by construction; plan NOT"
                                                    " held (saturation)")  # fmt: skip


def test_a_touchdown_slide_counts_although_the_phase_has_the_foot_in_the_air():
    traj = standing(held=False, n=12)
    traj.in_contact[:, 1] = False  # the right foot: swinging, for the phase
    traj.feet_position_m[:, 1, 0] = 0.3 + 0.001 * np.arange(12)  # moves 1 mm per sample
    traj.contact_point_status[2:8, 1] = 2  # landed, sliding over six samples: 6 mm
    slip = check(traj, "slip")
    assert not slip.passed and slip.value == pytest.approx(0.006) and slip.first_t_s == 0.02
    assert verdict.slip_events(traj) == [("right", 0.02, pytest.approx(0.006))]
    traj.contact_point_status[6:8, 1] = 1  # 4 mm, within the 5 mm tolerance
    assert check(traj, "slip").passed and check(traj, "slip").value == pytest.approx(0.004)


def test_a_relied_on_foot_unloaded_past_the_sensing_time_is_an_unplanned_lift_off():
    traj = standing(held=False)
    traj.contact_forces_N[2:5, 0, 1] = 0.0  # three samples (30 ms): the sensing time
    traj.contact_point_status[2:5, 0] = 0
    assert check(traj, "unplanned lift-off").passed
    traj.contact_forces_N[5, 0, 1] = 1.0  # a light touch is on the ground, not a lift-off
    assert check(traj, "unplanned lift-off").passed
    traj.contact_forces_N[2:6, 0, 1] = 0.0  # four samples: longer than a robot needs to sense
    traj.contact_point_status[2:6, 0] = 0
    lift = check(traj, "unplanned lift-off")
    assert not lift.passed and lift.value == pytest.approx(0.04) and lift.first_t_s == 0.02


def test_the_stance_foot_unloading_during_an_unsensed_landing_is_a_transition():
    traj = standing(held=False, n=12)
    traj.in_contact[:, 1] = False  # the right foot swings, for the phase ...
    traj.contact_forces_N[:, 1, 1] = 0.0
    traj.contact_forces_N[3:, 1, 1] = 200.0  # ... and lands at 0.03 s, unsensed
    traj.contact_forces_N[3:9, 0, 1] = 0.0  # the left foot unloads meanwhile, six samples
    traj.contact_point_status[3:9, 0] = 0
    assert verdict.unsensed_landing(traj)[3:].all() and not verdict.unsensed_landing(traj)[:3].any()
    assert check(traj, "unplanned lift-off").passed
    assert metrics.summarize(traj).handover_samples == 9


def test_a_sole_on_its_edge_past_the_sensing_time_fails_the_cop_margin_except_in_a_landing():
    traj = standing(held=False, soles=True)
    traj.contact_point_forces_N[4:7, 0:2] = [[0.0, 0.0], [0.0, 100.0]]  # heel lifts: toe only
    traj.contact_point_status[4:7, 0] = 0
    cop = verdict.foot_cop_margins_m(traj)
    assert cop[4, 0] == pytest.approx(0.0) and cop[0, 0] == pytest.approx(0.1)  # mid-sole
    margin = check(traj, "CoP margin")  # three samples: the sensing time, a transient
    assert margin.passed and margin.value == pytest.approx(0.03)
    assert "least CoP margin of a relied-on foot 0.0 mm" in margin.detail
    traj.contact_point_forces_N[7, 0:2] = [[0.0, 0.0], [0.0, 100.0]]  # a fourth: it rolls
    margin = check(traj, "CoP margin")
    assert not margin.passed and margin.value == pytest.approx(0.04) and margin.first_t_s == 0.04
    assert metrics.summarize(traj).margins.cop_margin_m == pytest.approx(0.0)
    traj.in_contact[:, 1] = False  # the right foot has landed unsensed all along: excused
    assert check(traj, "CoP margin").passed


def test_the_rear_foot_rolling_off_its_toe_into_a_sensed_lift_off_is_the_handover():
    traj = standing(held=False, soles=True, n=18)
    touchdown = events.Touchdown(
        0.05, step=0, side="right", timing="on_time", guard="swing_foot_height_m",
        time_in_ssp_s=0.05, foot_height_m=0.0, foot_velocity_mps=[0.0, -0.1],
        kinetic_energy_before_J=1.0, kinetic_energy_after_J=0.9, impulses_Ns=None,
    )  # fmt: skip
    lift_off = events.Swap(0.15, step=0, new_stance="right", theta_before=[], dtheta_before=[],
                           theta_after=[], dtheta_after=[], cause="lift-off")  # fmt: skip
    traj = dataclasses.replace(traj, events=[touchdown, lift_off])
    traj.in_contact[15:, 0] = False  # the phase lets the left foot go at the swap
    toe_only = [[0.0, 0.0], [0.0, 100.0]]
    traj.contact_point_forces_N[6:12, 0:2] = toe_only  # on its toe from 0.06 s
    traj.contact_point_forces_N[12:15, 0:2] = 0.0  # unloaded: the sensing time before the swap
    traj.contact_point_status[6:15, 0:2] = 0
    assert verdict.handover_windows(traj)[:, 0].nonzero()[0].tolist() == list(range(6, 16))
    assert check(traj, "CoP margin").passed  # the roll-off leads into the lift-off
    traj.contact_point_forces_N[11, 0:2] = [[0.0, 50.0], [0.0, 50.0]]  # flat again at 0.11 s
    margin = check(traj, "CoP margin")  # 0.06-0.10 s: a foot that rolled, not the handover
    assert not margin.passed and margin.value == pytest.approx(0.05) and margin.first_t_s == 0.06
    traj.contact_point_forces_N[11, 0:2] = toe_only
    traj.contact_point_forces_N[0:5, 0:2] = toe_only  # on its toe before the touchdown
    margin = check(traj, "CoP margin")
    assert not margin.passed and margin.first_t_s == 0.0


def test_a_held_point_foot_is_judged_by_its_ankle_torque_against_the_spec_sole():
    traj = standing(torque_limits_Nm=(10.0, 10.0, 10.0, 10.0, 50.0, 50.0))
    traj.contact_moments_Nm[:, 0] = 4.0  # CoP 4/100 = 4 cm behind the ankle: 1 cm inside the heel
    assert verdict.foot_cop_margins_m(traj)[0, 0] == pytest.approx(0.01)
    traj.contact_moments_Nm[5, 0] = 6.0  # 6 cm: 1 cm beyond it
    cop = check(traj, "CoP")
    assert not cop.passed and cop.value == pytest.approx(-0.01) and cop.first_t_s == 0.05
    motorless = standing(torque_limits_Nm=(10.0, 10.0, 10.0, 10.0, 0.0, 0.0))
    assert verdict.foot_cop_margins_m(motorless) is None  # no ankle torque: the point is the CoP


def test_saturation_beyond_its_share_is_the_plan_not_held():
    traj = standing(n=40, torque_limits_applied=True)
    traj.u[:2, 3] = 10.0  # 2 of 40 samples at the limit: 5 %
    assert check(traj, "saturation").passed
    traj.u[2, 3] = -10.0  # 3 of 40: 7.5 %
    saturation = check(traj, "saturation")
    assert not saturation.passed and saturation.value == pytest.approx(0.075)
    assert "right_knee on 7.5 %" in saturation.detail


def test_a_run_that_fell_says_so_first():
    traj = standing()
    traj = dataclasses.replace(traj, result=dataclasses.replace(
        traj.result, outcome="fell", fall_reason="hip low", steps_completed=0))  # fmt: skip
    summary = metrics.summarize(traj)
    assert summary.verdict.startswith("fell, 0 steps;") and summary.physically_valid


def test_a_torque_at_its_limit_counts_whether_the_motor_or_the_layer_held_it_there():
    """The layer never asks beyond a limit, so "asked > limit" alone would read 0 %."""
    traj = standing(torque_limits_applied=True)
    traj.u_command[2:4, 0] = traj.u[2:4, 0] = -10.0  # the layer's answer at the limit
    traj.u_command[6, 1], traj.u[6, 1] = 15.0, 10.0  # asked beyond it, clipped by the motor
    traj.u[8, 3] = traj.u_command[8, 3] = 9.9  # inside
    np.testing.assert_allclose(metrics.saturation_fraction(traj), [0.2, 0.1, 0, 0, 0, 0])
    timeline = dict(
        (what.split(" saturates")[0], what) for _, what in metrics.contact_timeline(traj)
    )
    assert "held at its 10 N·m limit by the feasibility layer" in timeline["left_hip"]
    assert "15 N·m asked, 10 N·m given" in timeline["left_knee"]
    assert set(timeline) == {"left_hip", "left_knee"}
    assert check(traj, "torque").passed  # at a limit is within it


def _on_floor_with_mu(name: str, mu: float, steps: int):
    import bipedctl as bc

    scenario = bc.load_scenario(name).on_plant("frictional")
    plant = dataclasses.replace(scenario.plant, friction_coefficient=mu)
    simulation = dataclasses.replace(scenario.simulation, steps=steps)
    return bc.simulate(scenario.with_changes(plant=plant, simulation=simulation))


@pytest.mark.slow
def test_rabbit_on_a_slippery_floor_slides_at_touchdowns_the_phase_has_not_sensed():
    """μ = 0.55 is below the 0.63 the HZD gait's impacts ask for: the landing foot slides.

    The phase senses a landing one sensing time after the plant's impulse, so a slide
    counted from the phase's feet would be zero; from the plant's points it is not.
    """
    traj = _on_floor_with_mu("rabbit-hzd", 0.55, steps=6)
    summary = metrics.summarize(traj)
    landings = [e.t_s for e in traj.events if isinstance(e, events.Touchdown)]
    slides = verdict.slip_events(traj)
    assert slides, "the landing foot slid and the verdict must say so"
    sensing = traj.record.plant.sensing_time_s
    for side, start, slide in slides:
        assert any(0.0 <= t - start <= sensing + 1e-9 for t in landings), (side, start)
        assert 0.0 < slide < verdict.SLIP_TOLERANCE_M
    assert summary.margins.friction_use == pytest.approx(1.0, abs=1e-9)
    assert check(traj, "slip").value == pytest.approx(max(s for *_, s in slides))
    assert summary.plan_held  # sub-millimetre slides are within the stated tolerance


@pytest.mark.slow
def test_the_paper_walk_on_a_floor_of_mu_0_4_slides_beyond_the_tolerance_and_says_so():
    traj = _on_floor_with_mu("paper-walk-physical", 0.4, steps=8)
    summary = metrics.summarize(traj)
    slides = verdict.slip_events(traj)
    longest = max(s for *_, s in slides)
    assert longest > verdict.SLIP_TOLERANCE_M
    assert not summary.plan_held and summary.physics_respected
    (reason,) = [r for r in summary.validity_reasons if r.startswith("slip")]
    assert f"longest {longest * 1e3:.1f} mm" in reason
