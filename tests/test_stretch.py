"""Quiet stretches run a frictional walk's uneventful samples in the compiled core: the same run.

With and without stretches a run must have the same outcome, samples, phases, steps,
stances, point statuses, feasibility statuses and bindings, and the same events; the
continuous arrays (states, torques, forces, the law's internals) may differ only by
rounding, which the twin of ANFTSM makes (column sums and D₀ products in Eigen instead
of BLAS, the closed-chain bias by Eigen's LU instead of LAPACK's) and the walk then
carries: 1e-9 of each array's largest entry (measured: 2e-11 at most).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import THETA_PAPER_0

import bipedctl as bc
from bipedctl.compiled import core
from bipedctl.controllers.anftsm import ANFTSM, AnftsmTwin
from bipedctl.controllers.ctc import CTC, CtcTwin
from bipedctl.controllers.nftsm import NFTSM, NftsmTwin
from bipedctl.controllers.observation import Observation
from bipedctl.controllers.smc import SMC, SmcTwin
from bipedctl.hybrid.simulator import Simulator
from bipedctl.model import Phase
from bipedctl.model.nominal import NominalModel
from bipedctl.scenarios.scenario import ControllerConfig, SensorNoise

pytestmark = pytest.mark.skipif(core() is None, reason="the compiled core is not built")

DISCRETE = ("phase", "stance", "step", "in_contact", "contact_point_status",
            "actuation_status", "actuation_binding")  # fmt: skip


def _with_law(name: str, **params: object) -> bc.Scenario:
    scenario = bc.load_scenario(name)
    return scenario.with_changes(controller=ControllerConfig(name="anftsm", params=params))


def _runs(scenario: bc.Scenario) -> tuple[bc.Trajectory, bc.Trajectory, float]:
    """(without stretches, with them, the share of samples the core ran)."""
    reference = Simulator(scenario, stretches=False).run()
    simulator = Simulator(scenario)
    assert simulator.loop.stretch is not None
    stretched = simulator.run()
    return reference, stretched, simulator.loop.stretch.samples_run / len(stretched)


def _assert_same_run(reference: bc.Trajectory, stretched: bc.Trajectory) -> None:
    assert stretched.outcome == reference.outcome and len(stretched) == len(reference)
    np.testing.assert_array_equal(stretched.t_s, reference.t_s)
    for field in dataclasses.fields(bc.Trajectory):
        expected = getattr(reference, field.name)
        if not isinstance(expected, np.ndarray) or field.name == "t_s":
            continue
        got = getattr(stretched, field.name)
        if field.name in DISCRETE:
            np.testing.assert_array_equal(got, expected, err_msg=field.name)
        else:
            scale = max(1.0, float(np.max(np.abs(expected))))
            assert np.max(np.abs(got - expected)) <= 1e-9 * scale, field.name
    assert stretched.internals.keys() == reference.internals.keys()
    for name, expected in reference.internals.items():
        scale = max(1.0, float(np.max(np.abs(expected))))
        assert np.max(np.abs(stretched.internals[name] - expected)) <= 1e-9 * scale, name
    kinds = [type(event).__name__ for event in reference.events]
    assert [type(event).__name__ for event in stretched.events] == kinds
    times = [event.t_s for event in reference.events]
    assert [event.t_s for event in stretched.events] == pytest.approx(times, abs=1e-9)


@pytest.mark.slow
def test_the_paper_walk_on_a_floor_is_the_same_with_quiet_stretches() -> None:
    """paper-walk-physical: its payload, its push, ten steps; the core runs 90 % of it or more."""
    reference, stretched, share = _runs(bc.load_scenario("paper-walk-physical"))
    assert reference.outcome == "walked"
    _assert_same_run(reference, stretched)
    assert share >= 0.9


@pytest.mark.slow
@pytest.mark.parametrize("law", ["nftsm", "smc"])
def test_the_other_sliding_laws_are_the_same_with_quiet_stretches(law: str) -> None:
    """paper-walk-physical under NFTSM and SMC, whatever each of them makes of it."""
    scenario = bc.load_scenario("paper-walk-physical")
    reference, stretched, share = _runs(
        scenario.with_changes(controller=ControllerConfig(name=law))
    )
    _assert_same_run(reference, stretched)
    assert share > 0.5


@pytest.mark.slow
def test_shared_estimates_and_a_boundary_layer_are_the_same_with_quiet_stretches() -> None:
    """ANFTSM's other branches: one δ̂ for both phases, sat(S/φ) instead of sign(S)."""
    scenario = _with_law("paper-walk-physical", shared_estimates=True, boundary_layer=0.02)
    reference, stretched, share = _runs(scenario)
    _assert_same_run(reference, stretched)
    assert share >= 0.9


@pytest.mark.parametrize(("torque_Nm", "reason"), [
    (200.0, "torso pitch"),  # a step guard: found after a core sample's plant step
    (100.0, "no touchdown"),  # a sampled guard: the core leaves that sample to Python
])  # fmt: skip
def test_a_fall_out_of_a_stretch_is_the_same_fall(torque_Nm: float, reason: str) -> None:
    """A push held 0.3 s topples the walk: the same fall, at the same sample, for one reason."""
    walk = bc.load_scenario("paper-walk-physical")
    push = dataclasses.replace(walk.events.torques[0], torque_Nm=torque_Nm, duration_s=0.3)
    scenario = dataclasses.replace(walk, events=dataclasses.replace(walk.events, torques=(push,)))
    reference, stretched, share = _runs(scenario)
    assert reference.outcome == "fell" and reason in str(reference.result.fall_reason)
    _assert_same_run(reference, stretched)
    assert reference.result.fall_reason == stretched.result.fall_reason
    assert share > 0.5


@pytest.mark.slow
@pytest.mark.parametrize("law", ["anftsm", "ctc"])
def test_a_humanoid_on_its_floor_is_the_same_with_quiet_stretches(law: str) -> None:
    """talos-walk (CTC, its own law) and under ANFTSM: a humanoid's soles and limits."""
    scenario = bc.load_scenario("talos-walk")
    scenario = scenario.with_changes(controller=ControllerConfig(name=law))
    reference, stretched, share = _runs(scenario)
    assert reference.outcome == "walked"
    _assert_same_run(reference, stretched)
    assert share >= 0.9


def test_only_a_compiled_frictional_loop_with_a_twin_and_quiet_sensors_has_stretches() -> None:
    """Without a twin or on another plant, every sample steps in Python.

    The Python path, the ideal plant, PD (no twin: its gains come from the first D₀), a
    subclass of a law with a twin, and noisy sensors.
    """
    walk = bc.load_scenario("paper-walk-physical")
    python = dataclasses.replace(walk.simulation, backend="python")
    noisy = dataclasses.replace(walk.events, sensor_noise=SensorNoise(theta_rad=1e-4))
    without = {
        "python path": dataclasses.replace(walk, simulation=python),
        "ideal plant": walk.on_plant("ideal"),
        "pd": walk.with_changes(controller=ControllerConfig(name="pd")),
        "noisy sensors": dataclasses.replace(walk, events=noisy),
    }
    assert Simulator(walk).loop.stretch is not None
    assert {name: Simulator(s).loop.stretch for name, s in without.items()} == dict.fromkeys(
        without
    )
    assert Simulator(walk, stretches=False).loop.stretch is None

    class Tuned(ANFTSM):
        def compute(self, observation: Observation) -> np.ndarray:
            return 0.9 * super().compute(observation)

    assert Simulator(walk, controller=Tuned()).loop.stretch is None


@pytest.mark.parametrize("params", [{}, {"shared_estimates": True, "boundary_layer": 0.02}])
def test_the_anftsm_twin_is_the_law_at_random_samples_of_both_phases(robot, params) -> None:
    """Tθ, the estimates, the pending rate and the internals to 1e-12, sample after sample.

    The twin is loaded with the law's state before each sample and its answer and state
    compared with the law's after it: the advance of δ̂ (31), the regressor, the switching
    gain, (27)–(30) with h₀ in SSP and the closed-chain h̄₀ of (46) in DSP.
    """
    law = ANFTSM(**params)
    twin = AnftsmTwin(law)
    rng = np.random.default_rng(20221304)
    coords = bc.StanceCoordinates(robot, "left")
    for k in range(60):
        phase = Phase.SSP if (k // 7) % 2 == 0 else Phase.DSP  # runs of samples in each
        theta = THETA_PAPER_0 + rng.uniform(-0.05, 0.05, 5)
        dtheta = rng.uniform(-1.0, 1.0, 5)
        theta_d = theta + rng.uniform(-0.05, 0.05, 5)
        dtheta_d = dtheta + rng.uniform(-0.5, 0.5, 5)
        model = NominalModel(coords, theta, dtheta)
        dt_s = 0.0 if k == 0 else 0.001
        ddtheta_d = rng.uniform(-2.0, 2.0, 5)
        observation = Observation(0.001 * k, phase, "left", theta, dtheta, theta_d, dtheta_d,
                                  ddtheta_d, model, dt_s)  # fmt: skip
        twin.load()
        expected = law.compute(observation)
        state = model.reduced
        got = twin.core.compute(phase is Phase.SSP, theta, dtheta, theta_d, dtheta_d, ddtheta_d,
                                state.D, state.h, state.swing_foot_jacobian,
                                state.swing_foot_drift, dt_s)  # fmt: skip
        ssp, dsp, pending, rate, *internals = twin.core.state()
        values = law.internals()
        named = [values[name] for name in ("S", "switching_gain", "T_eq", "T_au")]
        pairs = [(got, expected), (ssp, values["delta_hat_ssp"]), (dsp, values["delta_hat_dsp"]),
                 (rate, values["delta_hat_rate"]), *zip(internals, named, strict=True)]  # fmt: skip
        for value, reference in pairs:
            scale = max(1.0, float(np.max(np.abs(reference))))
            assert np.max(np.abs(value - reference)) <= 1e-12 * scale
        assert pending == (0 if phase is Phase.SSP else 1)


STATELESS = {
    "ctc": (lambda: CTC(kp_per_s2=[400.0, 300, 500, 350, 450], kd_per_s=[40.0, 35, 45, 30, 50]),
            CtcTwin),
    "nftsm": (lambda: NFTSM(boundary_layer=0.02), NftsmTwin),
    "smc": (lambda: SMC(lambda_per_s=[20.0, 15, 25, 20, 30]), SmcTwin),
}  # fmt: skip


@pytest.mark.parametrize("name", list(STATELESS))
def test_a_stateless_twin_is_its_law_at_random_samples_of_both_phases(robot, name) -> None:
    """Tθ and the internals to 1e-12: per-joint gains, h₀ in SSP, the closed-chain h̄₀ in DSP."""
    make_law, make_twin = STATELESS[name]
    law = make_law()
    twin = make_twin(law)
    rng = np.random.default_rng(20221304)
    coords = bc.StanceCoordinates(robot, "left")
    for k in range(40):
        phase = Phase.SSP if k % 2 == 0 else Phase.DSP
        theta = THETA_PAPER_0 + rng.uniform(-0.05, 0.05, 5)
        dtheta = rng.uniform(-1.0, 1.0, 5)
        theta_d = theta + rng.uniform(-0.05, 0.05, 5)
        dtheta_d = dtheta + rng.uniform(-0.5, 0.5, 5)
        ddtheta_d = rng.uniform(-2.0, 2.0, 5)
        model = NominalModel(coords, theta, dtheta)
        observation = Observation(0.001 * k, phase, "left", theta, dtheta, theta_d, dtheta_d,
                                  ddtheta_d, model, 0.001)  # fmt: skip
        expected = law.compute(observation)
        state = model.reduced
        got = twin.core.compute(phase is Phase.SSP, theta, dtheta, theta_d, dtheta_d, ddtheta_d,
                                state.D, state.h, state.swing_foot_jacobian,
                                state.swing_foot_drift)  # fmt: skip
        values = law.internals()
        twin.store()  # the twin's internals into the law: they must be what compute() left
        pairs = [(got, expected), *((law.internals()[n], values[n]) for n in values)]
        for value, reference in pairs:
            scale = max(1.0, float(np.max(np.abs(reference))))
            assert np.max(np.abs(value - reference)) <= 1e-12 * scale


def test_a_sensed_guard_added_to_the_table_turns_the_stretches_off(monkeypatch) -> None:
    """An edge the core does not evaluate keeps every sample in Python.

    Here a second SSP state guard; the check reads the phase machine's own table.
    """
    from bipedctl.hybrid import phase_table as phase

    touchdown = next(t for t in phase.TRANSITIONS if t.guard == "swing_foot_height_m")
    sensed = dataclasses.replace(touchdown, contacts=("sensed",))
    monkeypatch.setattr(phase, "TRANSITIONS", (*phase.TRANSITIONS, sensed))
    walk = bc.load_scenario("paper-walk-physical")
    simulator = Simulator(
        dataclasses.replace(walk, simulation=dataclasses.replace(walk.simulation, steps=1))
    )
    simulator.run()
    assert simulator.loop.stretch is not None and simulator.loop.stretch.samples_run == 0


@pytest.mark.parametrize("after_s", [0.05, 0.15])
def test_ctrl_c_during_a_stretch_keeps_every_sample_it_ran(after_s: float) -> None:
    """An interrupt raised as the core returns: the loop, its log and its plant agree.

    Without disturbances the plant steps once a sample, so its step count is the logged
    samples; the partial run is the full run's start, and the loop's state its next q.
    """
    import signal

    from bipedctl.errors import RunInterrupted

    walk = bc.load_scenario("paper-walk-physical")
    quiet = dataclasses.replace(walk, events=dataclasses.replace(walk.events, payloads=(),
                                                                 torques=()))  # fmt: skip
    full = Simulator(quiet).run()

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    simulator = Simulator(quiet)
    try:
        signal.setitimer(signal.ITIMER_REAL, after_s)
        with pytest.raises(RunInterrupted) as stopped:
            simulator.run()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)
    partial, loop = stopped.value.trajectory, simulator.loop
    n = len(partial)
    assert 0 < n < len(full)
    assert loop.samples == n and loop.plant.compiled_stepper.steps == n
    np.testing.assert_array_equal(partial.q, full.q[:n])
    np.testing.assert_array_equal(loop.state[0], full.q[n])
