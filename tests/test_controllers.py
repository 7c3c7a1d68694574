"""Controllers: registry, contract, the paper's ANFTSM laws, baselines, DSP allocation."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import THETA_PAPER_0
from fixed_phase import constant_reference, run_fixed_phase, sinusoidal_reference

import bipedctl as bc
import bipedctl.controllers as bcc
from bipedctl.actuation import allocate_double_support, single_support_torques
from bipedctl.controllers import (
    ANFTSM,
    Controller,
    NominalModel,
    Observation,
    SurfaceParameterWarning,
    available_controllers,
    check_controller,
    make_controller,
    register_controller,
)
from bipedctl.controllers import registry as registry_module
from bipedctl.controllers.contract import contract_observations
from bipedctl.errors import ControllerContractError, ControllerError
from bipedctl.model.coordinates import T_SWITCH
from bipedctl.plant import IdealPlant

SHIPPED = ("anftsm", "ctc", "nftsm", "pd", "smc")
PLUGIN = "plugin_controller:MyController"
#: A double-support posture: both feet on the ground, the rear foot rooting.
THETA_DSP = T_SWITCH @ THETA_PAPER_0
#: The reference of the closed-loop tests: θ(0) plus 1 Hz sinusoids [rad].
AMPLITUDE = np.array([0.05, 0.05, 0.02, 0.05, 0.05])
#: Initial offset from the reference [rad].
OFFSET = np.array([0.05, -0.04, 0.03, 0.05, -0.05])


def observation(robot, phase, theta, dtheta, theta_d, dtheta_d, ddtheta_d, t_s=0.0, stance="left",
                dt_s=0.0):  # fmt: skip
    coords = bc.StanceCoordinates(robot, stance)
    return Observation(
        t_s, phase, stance, theta, dtheta, theta_d, dtheta_d, ddtheta_d,
        NominalModel(coords, theta, dtheta), dt_s,
    )  # fmt: skip


def random_observation(robot, rng, phase, t_s=0.0, dt_s=0.0):
    posture = THETA_PAPER_0 if phase == "ssp" else THETA_DSP
    theta = posture + rng.uniform(-0.05, 0.05, 5)
    dtheta = rng.uniform(-1.0, 1.0, 5)
    return observation(
        robot, phase, theta, dtheta, theta + rng.uniform(-0.05, 0.05, 5),
        dtheta + rng.uniform(-0.5, 0.5, 5), rng.uniform(-2.0, 2.0, 5), t_s, dt_s=dt_s,
    )  # fmt: skip


def closed_chain(coords, theta, dtheta):
    """D, h̄ = (I − L₁ J D⁻¹) h + L₁ J̇θ̇ and P = I − L₁ J D⁻¹, computed here from (43)–(46)."""
    state = coords.evaluate(theta, dtheta)
    jac = state.swing_foot_jacobian
    d_inv = np.linalg.inv(state.D)
    l1 = jac.T @ np.linalg.inv(jac @ d_inv @ jac.T)
    projector = np.eye(5) - l1 @ jac @ d_inv
    return state.D, projector @ state.h + l1 @ state.swing_foot_drift, projector


def ssp_reference():
    return sinusoidal_reference(THETA_PAPER_0, AMPLITUDE, 1.0)


def run_ssp(controller, robot, plant, duration_s, **kwargs):
    return run_fixed_phase(
        controller, nominal=robot, plant_robot=plant, phase="ssp",
        theta_0=THETA_PAPER_0 + OFFSET, dtheta_0=np.zeros(5), reference=ssp_reference(),
        duration_s=duration_s, **kwargs,
    )  # fmt: skip


# -- registry ------------------------------------------------------------------------


def test_shipped_controllers_are_registered_under_their_names():
    assert set(SHIPPED) <= set(available_controllers())
    for name in SHIPPED:
        controller = make_controller(name)
        assert isinstance(controller, Controller) and controller.name == name


@pytest.mark.parametrize("name", [*available_controllers(), PLUGIN])
def test_every_controller_passes_the_contract(name):
    check_controller(name)


def test_contract_passes_for_instances_with_non_default_parameters():
    check_controller(make_controller("anftsm", w_ssp=40.0, shared_estimates=True))
    check_controller(make_controller(PLUGIN, ki_per_s3=10.0))
    check_controller("smc", lambda_per_s=[5.0, 6.0, 7.0, 8.0, 9.0])


def test_unknown_name_lists_the_available_controllers():
    with pytest.raises(ControllerError, match="no controller named 'anftms'") as info:
        make_controller("anftms")
    for name in SHIPPED:
        assert name in str(info.value)


def test_unknown_parameter_is_named_with_the_valid_ones():
    with pytest.raises(ControllerError, match="beta_sp") as info:
        make_controller("anftsm", beta_sp=1.5)
    assert "beta_ssp" in str(info.value) and "boundary_layer" in str(info.value)


def test_duplicate_registration_is_an_error():
    with pytest.raises(ControllerError, match="'ctc' is already registered"):

        @register_controller("ctc")
        class Another(bcc.CTC):
            pass

    assert make_controller("ctc").__class__ is bcc.CTC


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ("plugin_controller:NotAController", "not a subclass"),
        ("plugin_controller:Missing", "MyController"),
        ("no_such_module_xyz:Thing", "cannot import module"),
    ],
)
def test_bad_class_paths_fail_clearly(path, message):
    with pytest.raises(ControllerError, match=message):
        make_controller(path)


def test_invalid_parameter_values_are_rejected():
    for name, params in [
        ("ctc", {"kp_per_s2": -1.0}),
        ("ctc", {"kd_per_s": [1.0, 2.0]}),
        ("anftsm", {"w2_ssp": 0.0}),
        ("anftsm", {"eps_dsp": [0.1, 0.1]}),
        ("smc", {"boundary_layer_rad_per_s": 0.0}),
        ("nftsm", {"k_dsp": float("nan")}),
    ]:
        with pytest.raises(ControllerError):
            make_controller(name, **params)


def test_entry_points_are_read_only_on_request(monkeypatch):
    import plugin_controller

    monkeypatch.setattr(registry_module, "_CONTROLLERS", dict(registry_module._CONTROLLERS))
    monkeypatch.setattr(plugin_controller.MyController, "name", "")  # registration sets it
    point = importlib.metadata.EntryPoint(
        name="my_plugin", value=PLUGIN, group=registry_module.ENTRY_POINT_GROUP
    )
    groups = []

    def fake_entry_points(*, group):
        groups.append(group)
        return [point]

    monkeypatch.setattr(registry_module, "entry_points", fake_entry_points)
    assert "my_plugin" not in available_controllers()
    assert bcc.load_entry_point_controllers() == ["my_plugin"]
    assert groups == ["bipedctl.controllers"]
    assert type(make_controller("my_plugin")).__name__ == "MyController"
    assert bcc.load_entry_point_controllers() == []  # idempotent
    bad = importlib.metadata.EntryPoint(name="ctc", value=PLUGIN, group="g")
    monkeypatch.setattr(registry_module, "entry_points", lambda *, group: [bad])
    with pytest.raises(ControllerError, match="already registered"):
        bcc.load_entry_point_controllers()


# -- the contract catches what it promises to catch ---------------------------------------


class _Base(Controller):
    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.count = 0

    def compute(self, observation):
        return np.asarray(observation.model.h, dtype=float).copy()


class _WrongShape(_Base):
    def compute(self, observation):
        return np.zeros(6)


class _NonFiniteInDSP(_Base):
    def compute(self, observation):
        return np.full(5, np.nan) if observation.phase == "dsp" else np.zeros(5)


class _ForgetsToReset(_Base):
    def reset(self) -> None:
        pass

    def compute(self, observation):
        self.count = getattr(self, "count", 0) + 1
        return np.full(5, float(self.count))


class _DependsOnInstance(_Base):
    instances = 0

    def __init__(self) -> None:
        _DependsOnInstance.instances += 1
        self.offset = float(_DependsOnInstance.instances)

    def compute(self, observation):
        return np.full(5, self.offset)


class _WritesObservation(_Base):
    def compute(self, observation):
        observation.model.D[0, 0] += 0.0
        return np.zeros(5)


class _PhaseDependentInternals(_Base):
    def compute(self, observation):
        self.phase = observation.phase
        return np.zeros(5)

    def internals(self):
        return {"x": np.zeros(5 if getattr(self, "phase", "ssp") == "ssp" else 3)}


class _ReusesBuffer(_Base):
    def compute(self, observation):
        self.buffer = getattr(self, "buffer", np.zeros(5))
        self.buffer[:] = observation.theta
        return self.buffer


class _UnitsOfAnUnloggedInternal(_Base):
    internal_units = {"S": ("rad",)}


class _OneUnitForThreeRows(_Base):
    internal_units = {"estimate": ("rad",)}

    def internals(self):
        return {"estimate": np.zeros((3, 5))}


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        (_UnitsOfAnUnloggedInternal, "does not log"),
        (_OneUnitForThreeRows, "tuple of 3 unit"),
        (_WrongShape, "shape"),
        (_NonFiniteInDSP, "non-finite"),
        (_ForgetsToReset, "after reset"),
        (_DependsOnInstance, "second fresh instance"),
        (_WritesObservation, "wrote into the observation"),
        (_PhaseDependentInternals, "keys/shapes"),
        (_ReusesBuffer, "changed during that call"),
    ],
)
def test_contract_violations_are_caught(cls, message):
    with pytest.raises(ControllerContractError, match=message):
        check_controller(cls)


def test_contract_requires_parameters_to_rebuild_an_instance():
    import plugin_controller

    class Forgetful(plugin_controller.MyController):
        def parameters(self):
            return {}

    with pytest.raises(ControllerContractError, match="parameters"):
        check_controller(Forgetful(kp_per_s2=100.0))


# -- model-based feedforward -------------------------------------------------------------

ZERO_GAINS = {
    "anftsm": {"w_ssp": 0, "w_dsp": 0, "xi_ssp": 0, "xi_dsp": 0,
               "eps_ssp": [0, 0, 0], "eps_dsp": [0, 0, 0]},
    "nftsm": {"w_ssp": 0, "w_dsp": 0, "k_ssp": 0, "k_dsp": 0},
    "smc": {"lambda_per_s": 0, "k_rad_per_s2": 0},
    "ctc": {"kp_per_s2": 0, "kd_per_s": 0},
    PLUGIN: {"kp_per_s2": 0, "kd_per_s": 0, "ki_per_s3": 0},
}  # fmt: skip


@pytest.mark.parametrize("name", list(ZERO_GAINS))
@pytest.mark.parametrize("gains", ["zero", "default"])
@pytest.mark.parametrize("phase", ["ssp", "dsp"])
def test_zero_error_gives_the_model_feedforward(robot, rng, name, gains, phase):
    controller = make_controller(name, **(ZERO_GAINS[name] if gains == "zero" else {}))
    for k in range(3):
        obs = random_observation(robot, rng, phase, t_s=0.01 * k)
        obs = dataclasses.replace(obs, theta_d=obs.theta, dtheta_d=obs.dtheta)
        if phase == "ssp":
            D, h = bc.StanceCoordinates(robot, "left").dynamics(obs.theta, obs.dtheta)
        else:
            D, h, _ = closed_chain(bc.StanceCoordinates(robot, "left"), obs.theta, obs.dtheta)
        np.testing.assert_allclose(controller.compute(obs), D @ obs.ddtheta_d + h, atol=1e-10)


def test_zero_gain_ctc_and_smc_give_the_feedforward_despite_errors(robot, rng):
    for name in ("ctc", "smc"):
        obs = random_observation(robot, rng, "ssp")
        D, h = bc.StanceCoordinates(robot, "left").dynamics(obs.theta, obs.dtheta)
        torque = make_controller(name, **ZERO_GAINS[name]).compute(obs)
        np.testing.assert_allclose(torque, D @ obs.ddtheta_d + h, atol=1e-10)


def test_pd_compensates_gravity_only(robot, rng):
    obs = random_observation(robot, rng, "ssp")
    coords = bc.StanceCoordinates(robot, "left")
    gravity = coords.dynamics(obs.theta, np.zeros(5))[1]
    pd = make_controller("pd", kp_Nm_per_rad=0.0, kd_Nms_per_rad=0.0)
    np.testing.assert_allclose(pd.compute(obs), gravity, atol=1e-12)
    kp, kd = np.arange(1.0, 6.0), np.arange(6.0, 11.0)
    pd = make_controller("pd", kp_Nm_per_rad=kp, kd_Nms_per_rad=kd)
    expected = gravity - kp * obs.error - kd * obs.error_rate
    np.testing.assert_allclose(pd.compute(obs), expected, atol=1e-12)


# -- ANFTSM: the laws by hand ---------------------------------------------------------------

PARAMS = {"alpha": 2.5, "beta": 1.5, "w1": 0.7, "w2": 1.3, "w": 50.0, "xi": 0.2}
EPS = np.array([0.3, 0.2, 0.1])


def _by_hand(obs, D, h, delta, p=PARAMS, eps=EPS):
    e, de = obs.error, obs.error_rate
    alpha, beta, w1, w2 = p["alpha"], p["beta"], p["w1"], p["w2"]
    S = e + w1 * np.abs(e) ** alpha * np.sign(e) + w2 * np.abs(de) ** beta * np.sign(de)  # (27)
    t_eq = (
        D @ obs.ddtheta_d
        + h
        - D @ (np.abs(de) ** (2 - beta) * (1 + alpha * w1 * np.abs(e) ** (alpha - 1))
               * np.sign(de)) / (beta * w2)
    )  # fmt: skip
    gain = delta[0] + delta[1] * np.abs(obs.theta) + delta[2] * obs.dtheta**2 + p["xi"]
    t_au = -D @ (p["w"] * S + gain * np.sign(S))  # (30)
    weight = np.abs(S) * np.abs(de) ** (beta - 1)
    rates = np.array(
        [eps[0] * weight, eps[1] * weight * np.abs(obs.theta), eps[2] * weight * obs.dtheta**2]
    )  # (31)
    return S, t_eq, t_au, rates


@pytest.mark.parametrize("phase", ["ssp", "dsp"])
def test_anftsm_matches_27_30_31_by_hand(robot, rng, phase):
    kwargs = {f"{key}_{phase}": value for key, value in PARAMS.items()}
    controller = ANFTSM(**kwargs, **{f"eps_{phase}": EPS})
    delta = rng.uniform(0.0, 2.0, (3, 5))
    controller.set_delta_hat(phase, delta)
    obs = random_observation(robot, rng, phase)
    if phase == "ssp":
        D, h = bc.StanceCoordinates(robot, "left").dynamics(obs.theta, obs.dtheta)
    else:
        D, h, _ = closed_chain(bc.StanceCoordinates(robot, "left"), obs.theta, obs.dtheta)
    S, t_eq, t_au, rates = _by_hand(obs, D, h, delta)
    torque = controller.compute(obs)
    logged = controller.internals()
    np.testing.assert_allclose(logged["S"], S, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(logged["delta_hat_rate"], rates, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(logged["T_eq"], t_eq, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(logged["T_au"], t_au, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(torque, t_eq + t_au, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(logged[f"delta_hat_{phase}"], delta)  # dt = 0 at sample 1
    assert np.all(np.abs(S) > 1e-3), "the sample must exercise sign(S) on every joint"


def test_anftsm_integrates_each_phase_estimate_by_explicit_euler(robot, rng):
    controller = ANFTSM()
    samples = [("ssp", 0.0), ("ssp", 0.004), ("dsp", 0.010), ("dsp", 0.011), ("ssp", 0.020)]
    expected = {"ssp": np.zeros((3, 5)), "dsp": np.zeros((3, 5))}
    previous = None
    for phase, t_s in samples:
        dt_s = 0.0 if previous is None else t_s - previous[1]
        controller.compute(random_observation(robot, rng, phase, t_s, dt_s))
        if previous is not None:
            expected[previous[0]] += (t_s - previous[1]) * previous[2]
        logged = controller.internals()
        for key in expected:
            np.testing.assert_allclose(logged[f"delta_hat_{key}"], expected[key], rtol=1e-14)
        previous = (phase, t_s, logged["delta_hat_rate"])
    assert np.all(expected["ssp"] > 0) and np.all(expected["dsp"] > 0)
    shared = ANFTSM(shared_estimates=True)
    for (phase, t_s), (_, t_prev_s) in zip(samples, [samples[0], *samples], strict=False):
        shared.compute(random_observation(robot, rng, phase, t_s, t_s - t_prev_s))
    np.testing.assert_array_equal(shared.delta_hat("ssp"), shared.delta_hat("dsp"))
    with pytest.raises(ControllerError, match="time went back"):
        shared.compute(random_observation(robot, rng, "ssp", 0.0, dt_s=-0.02))


def test_terminal_law_passes_a_nan_on_and_names_an_overflow(robot, rng):
    """A NaN rate reaches Tθ (the fall check looks for it); an overflow is a ControllerError.

    Python's float ** raises OverflowError where NumPy returned inf; the law names the state.
    """
    obs = random_observation(robot, rng, "ssp", 0.0)
    nan_rate = dataclasses.replace(obs, dtheta=np.where(np.arange(5) == 1, np.nan, obs.dtheta))
    controller = ANFTSM()
    with np.errstate(invalid="ignore"):
        assert np.isnan(controller.compute(nan_rate)[1])
    assert np.isnan(controller.internals()["T_eq"]).any()  # the equivalent part too
    huge_rate = dataclasses.replace(obs, dtheta=obs.dtheta_d + 1e200)
    with (
        pytest.raises(ControllerError, match="overflows"),
        np.errstate(over="ignore", invalid="ignore"),
    ):
        ANFTSM().compute(huge_rate)  # (the regressor |θ̇|² overflows to inf on the way)


def test_boundary_layer_replaces_sign_by_saturation(robot, rng):
    obs = random_observation(robot, rng, "ssp")
    literal = ANFTSM(xi_ssp=1.0, w_ssp=0.0)
    layered = ANFTSM(xi_ssp=1.0, w_ssp=0.0, boundary_layer=10.0)
    literal.compute(obs)
    layered.compute(obs)
    S = literal.internals()["S"]
    assert np.all(np.abs(S) < 10.0) and np.all(np.abs(S) > 1e-3)
    D = obs.model.D
    np.testing.assert_allclose(literal.internals()["T_au"], -D @ np.sign(S), atol=1e-12)
    np.testing.assert_allclose(layered.internals()["T_au"], -D @ (S / 10.0), atol=1e-12)


# -- ANFTSM in closed loop (fixed single support) ------------------------------------------


@pytest.mark.slow
def test_anftsm_reaches_and_stays_on_the_surface_on_the_nominal_plant(robot):
    run = run_ssp(ANFTSM(), robot, robot, duration_s=1.0)
    surface = np.abs(run.internals["S"]).max(axis=1)
    above = np.flatnonzero(surface >= 1e-3)
    # Measured: max|S| 0.198 at t = 0, < 1e-3 for good from t = 0.140 s, ≤ 1.1e-4 over
    # [0.3, 1) s; on the surface max|e| falls from 0.032 (0.2 s) to 6.4e-3 (0.5 s) and
    # 4.4e-5 rad (1 s).
    assert surface[0] > 0.1
    assert run.t_s[above[-1]] < 0.2
    assert surface[run.t_s >= 0.3].max() < 3e-4
    assert np.abs(run.error[run.t_s >= 0.9]).max() < 3e-4


@pytest.mark.slow
def test_anftsm_adapts_and_stays_bounded_on_the_heavier_plant(robot):
    run = run_ssp(ANFTSM(), robot, robot.perturbed(1.2, 1.2), duration_s=2.0)
    delta = run.internals["delta_hat_ssp"]
    error = np.abs(run.error).max(axis=1)
    first, second = error[run.t_s < 1.0].max(), error[run.t_s >= 1.0].max()
    # Measured: δ̂ sums (1.7e-4, 2.2e-4, 3.1e-5) at 1 s growing to (6.6e-4, ...) at 3 s;
    # max|e| 0.0976 rad in [0, 1) s and 0.0977 rad in [1, 2) s (periodic, no drift).
    assert np.all(np.diff(delta, axis=0) >= 0.0)
    assert np.all(delta[-1] > delta[len(delta) // 2])
    assert second < 0.12 and second < 1.02 * first
    assert np.all(run.internals["delta_hat_dsp"] == 0.0)


def test_anftsm_with_the_printed_beta_warns_once_and_stays_finite(robot):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        controller = make_controller("anftsm", beta_ssp=5.3)
        for obs in contract_observations(robot):
            assert np.all(np.isfinite(controller.compute(obs)))
        run = run_ssp(controller, robot, robot.perturbed(1.2, 1.2), duration_s=0.3)
        tiny = random_observation(robot, np.random.default_rng(1), "ssp")
        tiny = dataclasses.replace(tiny, dtheta_d=tiny.dtheta - 1e-12)
        controller.reset()
        controller.compute(tiny)
    ours = [w for w in caught if issubclass(w.category, SurfaceParameterWarning)]
    assert len(ours) == 1 and "5.3" in str(ours[0].message)
    assert np.all(np.isfinite(run.T_theta)) and np.all(np.isfinite(run.theta))
    # At ė = 1e-12 the floor |ė| ≥ 0.1 rad/s turns (30)'s |ė|^(2−β) into 0.1^(−3.3) ≈ 2.0e3.
    floored = -(0.1 ** (2 - 5.3)) * (1 + 2 * np.abs(tiny.error)) / 5.3
    equivalent = np.linalg.solve(tiny.model.D, controller.internals()["T_eq"] - tiny.model.h)
    np.testing.assert_allclose(equivalent - tiny.ddtheta_d, floored, rtol=1e-9)


@pytest.mark.slow
def test_boundary_layer_cuts_the_chattering_of_fixed_gain_nftsm(robot):
    heavy = robot.perturbed(1.2, 1.2)
    runs = {
        layer: run_ssp(make_controller("nftsm", boundary_layer=layer), robot, heavy, 0.5)
        for layer in (None, 0.05)
    }
    variation = {k: np.abs(np.diff(r.u, axis=0)).sum() / 0.5 for k, r in runs.items()}
    # Measured total variation of u: 6.2e3 N·m/s with sign(S), 8.7e2 with φ = 0.05 rad,
    # for the same max|e| (0.078 rad over [0.25, 0.5] s).
    assert variation[0.05] < 0.2 * variation[None]


# -- CTC against its closed form ------------------------------------------------------------


@pytest.mark.slow
def test_ctc_error_follows_the_closed_form_on_the_nominal_plant(robot):
    """ë + K_d ė + K_p e = 0 with K_p = 400, K_d = 40: e = (e₀ + (ė₀ + 20 e₀) t) e^(−20 t).

    The plant is the nominal model, so the only departures are the zero-order
    hold (the torque of t_k is held while the state moves; first order in the
    control period) and RK4 (fourth order, negligible). Controlling at the plant
    rate and halving both must halve the deviation.
    """
    deviations = []
    for dt_s in (5e-4, 2.5e-4):
        run = run_ssp(make_controller("ctc"), robot, robot, 0.5, control_dt_s=dt_s,
                      plant_dt_s=dt_s)  # fmt: skip
        t = run.t_s[:, None]
        de_0 = -AMPLITUDE * 2.0 * np.pi  # θ̇(0) = 0 against the sinusoid's θ̇_d(0)
        exact = (OFFSET + (de_0 + 20.0 * OFFSET) * t) * np.exp(-20.0 * t)
        deviations.append(np.abs(run.error - exact).max())
    # Measured 1.47e-4 and 7.36e-5 rad (|e₀| = 0.05 rad): 0.3 % of the initial error.
    assert deviations[0] < 2e-4
    assert 1.8 < deviations[0] / deviations[1] < 2.2


# -- double support --------------------------------------------------------------------------


@pytest.mark.parametrize("stance", ["left", "right"])
def test_dsp_allocation_is_the_minimum_norm_split_with_the_rear_ankle_free(robot, rng, stance):
    coords = bc.StanceCoordinates(robot, stance)
    B = coords.actuation_matrix
    rear = 4 if stance == "left" else 5
    free = [i for i in range(6) if i != rear]
    for _ in range(5):
        theta = THETA_DSP + rng.uniform(-0.05, 0.05, 5)
        T = rng.normal(0.0, 20.0, 5)
        u = allocate_double_support(coords, theta, T)
        jac = coords.swing_foot(theta, np.zeros(5))[1]
        P = closed_chain(coords, theta, np.zeros(5))[2]
        assert u[rear] == 0.0
        np.testing.assert_allclose(P @ B @ u, P @ T, atol=1e-9)
        # B u − Tθ is a front-foot force: it lies in range(Jᵀ).
        nu = np.linalg.lstsq(jac.T, B @ u - T, rcond=None)[0]
        np.testing.assert_allclose(jac.T @ nu, B @ u - T, atol=1e-9)
        # Direct solve of the full system [B_F, −k Jᵀ] (u_F, ν/k) = Tθ: minimum norm of
        # ‖u_F‖² + ‖ν‖²/k², which tends to minimum ‖u_F‖ as k grows.
        scale = 1e7
        full = np.hstack([B[:, free], -scale * jac.T])
        direct = np.linalg.lstsq(full, T, rcond=None)[0][: len(free)]
        np.testing.assert_allclose(u[free], direct, atol=1e-7)
        # The same via the projector onto (range Jᵀ)^⊥ (a rank-3, 5×5 system).
        annihilator = np.eye(5) - np.linalg.pinv(jac) @ jac
        projected = np.linalg.lstsq(annihilator @ B[:, free], annihilator @ T, rcond=None)[0]
        np.testing.assert_allclose(u[free], projected, atol=1e-9)


def test_dsp_allocation_leaves_the_plant_motion_unchanged(robot, rng):
    """Any u with B u = Tθ moves the closed chain alike; only the foot forces differ."""
    coords, plant = bc.StanceCoordinates(robot, "left"), IdealPlant(robot)
    selection = coords.actuator_selection
    theta = THETA_DSP + rng.uniform(-0.03, 0.03, 5)
    q, v = coords.to_generalized(theta, np.zeros(5))
    plant.hold(q, ["left", "right"])
    T = rng.normal(0.0, 20.0, 5)
    ddq_allocated = plant.forward(q, v, selection @ allocate_double_support(coords, theta, T))
    forces_allocated = plant.foot_forces_N()
    ddq_exact = plant.forward(q, v, selection @ single_support_torques(coords, T))
    np.testing.assert_allclose(ddq_allocated, ddq_exact, atol=1e-8)
    assert np.abs(forces_allocated - plant.foot_forces_N()).max() > 1.0


def test_dsp_allocation_with_a_rank_one_front_foot_jacobian_is_still_least_norm(robot, rng):
    """Straight legs make J rank 1 (the KKT system is singular, ν not unique): u is still found."""
    coords = bc.StanceCoordinates(robot, "left")
    B, free = coords.actuation_matrix, [0, 1, 2, 3, 5]
    row = coords.swing_foot(THETA_DSP, np.zeros(5))[1][0]
    jac = np.vstack([row, 2.0 * row])
    T = rng.normal(0.0, 20.0, 5)
    u = allocate_double_support(coords, THETA_DSP, T, jacobian=jac)
    nu = np.linalg.lstsq(jac.T, B @ u - T, rcond=None)[0]
    np.testing.assert_allclose(jac.T @ nu, B @ u - T, atol=1e-9)  # B u − Tθ ∈ range Jᵀ
    full = np.hstack([B[:, free], -1e7 * jac.T])  # min ‖u_F‖² + ‖ν‖²/k², k → ∞
    np.testing.assert_allclose(u[free], np.linalg.lstsq(full, T, rcond=None)[0][:5], atol=1e-7)


def test_dsp_allocation_refuses_a_torque_the_actuators_cannot_realize(robot):
    """Without ankle motors and with no front-foot force (J = 0), B_F u = Tθ has no solution."""
    no_ankles = bc.Robot(robot.model, dataclasses.replace(robot.spec, ankle_actuated=False))
    coords = bc.StanceCoordinates(no_ankles, "left")
    with pytest.raises(bc.ControllerError, match="cannot be realized"):
        allocate_double_support(coords, THETA_DSP, np.ones(5), jacobian=np.zeros((2, 5)))


def test_dsp_allocation_without_ankle_motors_uses_hips_and_knees_only(robot, rng):
    no_ankles = bc.Robot(robot.model, dataclasses.replace(robot.spec, ankle_actuated=False))
    coords = bc.StanceCoordinates(no_ankles, "left")
    theta = THETA_DSP + rng.uniform(-0.05, 0.05, 5)
    T = rng.normal(0.0, 20.0, 5)
    u = allocate_double_support(coords, theta, T)
    assert u[4] == 0.0 and u[5] == 0.0
    P = closed_chain(coords, theta, np.zeros(5))[2]
    np.testing.assert_allclose(P @ coords.actuation_matrix @ u, P @ T, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "tolerance"), [("ctc", 1e-4), ("anftsm", 1.5e-3)])
def test_dsp_closed_loop_tracks_a_consistent_posture(robot, name, tolerance):
    coords = bc.StanceCoordinates(robot, "left")
    jac = coords.swing_foot(THETA_DSP, np.zeros(5))[1]
    null = np.linalg.svd(jac)[2][2:].T
    run = run_fixed_phase(
        make_controller(name), nominal=robot, plant_robot=robot, phase="dsp",
        theta_0=THETA_DSP, dtheta_0=null @ np.array([0.3, -0.2, 0.4]),
        reference=constant_reference(THETA_DSP), duration_s=0.5,
    )  # fmt: skip
    # Measured max|e|: CTC 4.5e-3 → 7.6e-6 rad, ANFTSM 1.1e-2 → 8.4e-4 rad at 0.5 s;
    # normal forces > 100 N on both feet.
    assert np.abs(run.error).max() > 4e-3
    assert np.abs(run.error[-1]).max() < tolerance
    assert np.all(run.u[:, 4] == 0.0)
    assert run.forces_N[:, :, 1].min() > 0.0


# -- example and import-time behaviour ------------------------------------------------------

_ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_importing_bipedctl_reads_no_entry_points():
    code = (
        "import importlib.metadata as m\n"
        "def boom(*a, **k): raise SystemExit('entry points read at import')\n"
        "m.entry_points = boom\n"
        "import bipedctl, bipedctl.controllers\n"
        "print(bipedctl.controllers.available_controllers())\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "'anftsm'" in done.stdout


@pytest.mark.slow
def test_custom_controller_example_runs_headless():
    done = subprocess.run(
        [sys.executable, str(_ROOT / "examples" / "custom_controller.py")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "check_controller('ctc_integral'): passed" in done.stdout
    errors = [float(line.split("=")[1].split()[0]) for line in done.stdout.splitlines()[1:]]
    # Measured 2.77e-2 rad (ctc) and 9.96e-4 rad (ctc_integral): the integral removes the offset.
    assert errors[1] < 0.1 * errors[0]
