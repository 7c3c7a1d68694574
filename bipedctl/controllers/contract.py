"""The contract every controller meets, and :func:`check_controller` that checks it.

A controller passes when, on a seeded sequence of single- and double-support
observations of a robot (the seed robot by default) built from the nominal
:class:`~bipedctl.model.coordinates.StanceCoordinates`:

* ``compute`` returns a fresh float array of shape (5,), finite, and leaves the
  observation (and the nominal model's arrays) untouched;
* ``internals()`` has the same keys and shapes before the first sample, at every
  sample and after ``reset()``, with finite values, and ``internal_units`` names
  only those keys, with one unit per row of each;
* ``reset()`` restores it: the outputs after a reset equal those of a fresh run;
* it is deterministic: two fresh instances give identical outputs;
* ``parameters()`` rebuilds it: ``type(c)(**c.parameters())`` behaves like ``c``.

The module also holds the parameter convention shared by the shipped
controllers (:func:`joint_gains`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, NoReturn

import numpy as np

from bipedctl.controllers.base import Controller
from bipedctl.controllers.observation import NominalModel, Observation, Phase
from bipedctl.controllers.registry import controller_class, make_controller
from bipedctl.errors import ControllerContractError, ControllerError
from bipedctl.model import SIDES, Robot, load_robot
from bipedctl.model.coordinates import T_SWITCH, StanceCoordinates

#: The paper's initial posture θ(0) with θ4 corrected (errata §3) [rad].
THETA_0_RAD = np.array([0.055, -0.4755, 0.0, -0.1291, -0.4390])

_Run = tuple[list[np.ndarray], list[dict[str, np.ndarray]]]


def joint_gains(value: float | Sequence[float], name: str, *, positive: bool = False) -> np.ndarray:
    """A per-joint gain as a (5,) array: a scalar applies to every joint.

    Raises:
        ControllerError: Wrong length, non-finite, negative (or zero if ``positive``).
    """
    array = np.asarray(value, dtype=float)
    if array.shape not in ((), (5,)) or not np.all(np.isfinite(array)):
        raise ControllerError(
            f"gain {name} = {value!r} is not a finite scalar or 5 values",
            "give one number for every joint or a list of 5 (paper-coordinate order)",
        )
    gains = np.broadcast_to(array, (5,)).copy()
    if np.any(gains <= 0.0) if positive else np.any(gains < 0.0):
        raise ControllerError(
            f"gain {name} = {value!r} must be {'> 0' if positive else '≥ 0'}",
            "use non-negative gains; the sign of each feedback term is in the law",
        )
    return gains


def contract_observations(
    robot: Robot | None = None, *, samples_per_phase: int = 6, seed: int = 0
) -> list[Observation]:
    """A seeded sequence of observations: SSP then DSP, for each stance side.

    SSP states are θ(0) + U(−0.1, 0.1) rad, DSP states T_switch θ(0) (both feet
    on the ground, rear foot rooting) + U(−0.02, 0.02) rad; rates U(−1, 1) rad/s;
    references within 0.05 rad and 0.5 rad/s of the state, θ̈_d U(−2, 2) rad/s².
    The first sample of each phase has zero error and the second a zero velocity
    error on joints 1 and 4 (sign(0), negative powers at 0). Times increase by
    irregular steps of 1–20 ms. Every array, the nominal model's included, is
    read-only.
    """
    robot = robot if robot is not None else load_robot("five_link")
    rng = np.random.default_rng(seed)
    observations: list[Observation] = []
    t_s = 0.0
    for side in SIDES:
        coords = StanceCoordinates(robot, side)
        phases: tuple[tuple[Phase, np.ndarray, float], ...] = (
            (Phase.SSP, THETA_0_RAD, 0.1),
            (Phase.DSP, T_SWITCH @ THETA_0_RAD, 0.02),
        )
        for phase, posture, spread in phases:
            for k in range(samples_per_phase):
                theta = posture + rng.uniform(-spread, spread, 5)
                dtheta = rng.uniform(-1.0, 1.0, 5)
                theta_d = theta + rng.uniform(-0.05, 0.05, 5)
                dtheta_d = dtheta + rng.uniform(-0.5, 0.5, 5)
                if k == 0:
                    theta_d, dtheta_d = theta.copy(), dtheta.copy()
                elif k == 1:
                    dtheta_d[[0, 3]] = dtheta[[0, 3]]
                ddtheta_d = rng.uniform(-2.0, 2.0, 5)
                observations.append(
                    _frozen_observation(
                        t_s, phase, side, coords, theta, dtheta, theta_d, dtheta_d, ddtheta_d,
                        t_s - observations[-1].t_s if observations else 0.0,
                    )
                )  # fmt: skip
                t_s += float(rng.uniform(1e-3, 2e-2))
    return observations


def check_controller(
    controller: Controller | type[Controller] | str,
    *,
    robot: Robot | None = None,
    samples_per_phase: int = 6,
    seed: int = 0,
    **params: Any,
) -> None:
    """Check the controller contract (module docstring); raise on the first violation.

    Args:
        controller: A registered name or ``"package.module:Class"`` (built with
            ``params``), a Controller class (built with ``params``), or an instance
            (fresh copies are built as ``type(c)(**c.parameters())``; the instance
            itself is then reset and run too).
        robot: Robot whose nominal model the observations use (default: seed robot).
        samples_per_phase: Samples per phase and stance side.
        seed: Seed of the observation sequence.
        **params: Constructor parameters (not with an instance).

    Raises:
        ControllerContractError: The contract is broken; the message says where.
        ControllerError: The controller cannot be built.
    """
    label, factory, instance = _factory(controller, params)
    observations = contract_observations(robot, samples_per_phase=samples_per_phase, seed=seed)
    first = factory()
    spec = _internals_spec(label, first.internals(), "before the first sample")
    _check_units(label, type(first).internal_units, spec)
    if not isinstance(first.parameters(), dict):
        _fail(label, f"parameters() returned {type(first.parameters()).__name__}, not a dict")
    reference = _run(label, first, observations, spec)
    first.reset()
    _same_internals(label, spec, first.internals(), "right after reset()")
    _same_run(label, reference, _run(label, first, observations, spec), "after reset()",
              "reset() must clear every state (estimates, previous sample, time)")  # fmt: skip
    _same_run(label, reference, _run(label, factory(), observations, spec),
              "of a second fresh instance",
              "compute must depend only on parameters and past observations")  # fmt: skip
    if instance is not None:
        instance.reset()
        _same_run(label, reference, _run(label, instance, observations, spec),
                  "of the given instance after reset()",
                  "parameters() must return every constructor argument")  # fmt: skip


# -- internals -------------------------------------------------------------------------


def _factory(
    controller: Controller | type[Controller] | str, params: dict[str, Any]
) -> tuple[str, Callable[[], Controller], Controller | None]:
    if isinstance(controller, Controller):
        if params:
            raise ControllerError(
                "check_controller got an instance and parameters",
                "pass either an instance, or a name/class with its parameters",
            )
        cls, kwargs = type(controller), controller.parameters()
        return cls.__name__, lambda: cls(**kwargs), controller
    if isinstance(controller, str):
        name = controller
        controller_class(name)  # fail early with the registry's message
        return name, lambda: make_controller(name, **params), None
    cls = controller
    return cls.__name__, lambda: cls(**params), None


def _frozen_observation(
    t_s: float,
    phase: Phase,
    side: str,
    coords: StanceCoordinates,
    theta: np.ndarray,
    dtheta: np.ndarray,
    theta_d: np.ndarray,
    dtheta_d: np.ndarray,
    ddtheta_d: np.ndarray,
    dt_s: float,
) -> Observation:
    for array in (theta, dtheta, theta_d, dtheta_d, ddtheta_d):
        array.setflags(write=False)
    model = NominalModel(coords, theta, dtheta)
    for name in ("D", "h", "swing_foot_position_m", "swing_foot_jacobian", "swing_foot_drift"):
        getattr(model, name).setflags(write=False)
    if phase == "dsp":
        model.projector.setflags(write=False)
        model.constrained_h.setflags(write=False)
    return Observation(t_s, phase, side, theta, dtheta, theta_d, dtheta_d, ddtheta_d, model, dt_s)


def _run(
    label: str,
    controller: Controller,
    observations: list[Observation],
    spec: dict[str, tuple[int, ...]],
) -> _Run:
    outputs: list[np.ndarray] = []
    internals = []
    previous: tuple[np.ndarray, np.ndarray] | None = None
    for k, obs in enumerate(observations):
        where = f"sample {k} ({obs.phase.upper()}, stance {obs.stance}, t = {obs.t_s:.4f} s)"
        snapshot = [a.copy() for a in (obs.theta, obs.dtheta, obs.theta_d, obs.dtheta_d)]
        try:
            torque = controller.compute(obs)
        except ValueError as exc:
            if "read-only" in str(exc):
                _fail(label, f"compute wrote into the observation at {where}: {exc}",
                      "treat observation arrays as inputs; copy before modifying")  # fmt: skip
            raise
        if not isinstance(torque, np.ndarray):
            _fail(label, f"compute returned {type(torque).__name__} at {where}, not an ndarray")
        if torque.shape != (5,) or not np.issubdtype(torque.dtype, np.floating):
            _fail(label, f"compute returned shape {torque.shape}, dtype {torque.dtype} at "
                  f"{where}; expected (5,) floats (Tθ in paper coordinates)")  # fmt: skip
        if not np.all(np.isfinite(torque)):
            _fail(label, f"compute returned a non-finite torque {torque} at {where}")
        current = [obs.theta, obs.dtheta, obs.theta_d, obs.dtheta_d]
        if any(not np.array_equal(a, b) for a, b in zip(snapshot, current, strict=True)):
            _fail(label, f"compute modified the observation at {where}")
        if previous is not None and not np.array_equal(*previous):
            _fail(label, f"the torque returned before {where} changed during that call",
                  "return a new array each sample, not a buffer the controller reuses")  # fmt: skip
        previous = (torque, torque.copy())
        outputs.append(torque.copy())
        internals.append(_same_internals(label, spec, controller.internals(), f"after {where}"))
    return outputs, internals


def _internals_spec(label: str, internals: object, where: str) -> dict[str, tuple[int, ...]]:
    if not isinstance(internals, dict):
        _fail(label, f"internals() returned {type(internals).__name__} {where}, not a dict")
    spec = {}
    for key, value in internals.items():
        if not isinstance(key, str) or not isinstance(value, np.ndarray):
            _fail(label, f"internals() entry {key!r} {where} is not str → ndarray")
        if not np.all(np.isfinite(value)):
            _fail(label, f"internals()['{key}'] is not finite {where}: {value}")
        spec[key] = value.shape
    return spec


def _check_units(
    label: str, units: Mapping[str, tuple[str, ...]], spec: dict[str, tuple[int, ...]]
) -> None:
    """``internal_units`` names logged internals, one unit per row (a vector: one)."""
    for key, unit in units.items():
        if key not in spec:
            _fail(label, f"internal_units names '{key}', which internals() does not log",
                  f"name only logged keys: {sorted(spec)}")  # fmt: skip
        rows = spec[key][0] if len(spec[key]) > 1 else 1
        if not isinstance(unit, tuple) or len(unit) != rows:
            _fail(label, f"internal_units['{key}'] = {unit!r} for an internal of shape"
                  f" {spec[key]}", f"give a tuple of {rows} unit(s), one per row")  # fmt: skip


def _same_internals(
    label: str, spec: dict[str, tuple[int, ...]], internals: object, where: str
) -> dict[str, np.ndarray]:
    got = _internals_spec(label, internals, where)
    if got != spec:
        _fail(label, f"internals() keys/shapes {got} {where} differ from {spec} before "
              "the first sample", "log a fixed set of keys with fixed shapes")  # fmt: skip
    assert isinstance(internals, dict)
    return {key: np.array(value) for key, value in internals.items()}


def _same_run(label: str, reference: _Run, run: _Run, what: str, fix: str) -> None:
    for k, (a, b) in enumerate(zip(reference[0], run[0], strict=True)):
        if not np.array_equal(a, b):
            _fail(label, f"torque at sample {k} {what} is {b}, a fresh run gave {a}", fix)
    for k, (logged, relogged) in enumerate(zip(reference[1], run[1], strict=True)):
        for key in logged:
            if not np.array_equal(logged[key], relogged[key]):
                _fail(label, f"internals()['{key}'] at sample {k} {what} differs from a fresh "
                      "run", fix)  # fmt: skip


def _fail(label: str, problem: str, fix: str | None = None) -> NoReturn:
    raise ControllerContractError(f"controller '{label}' breaks the contract: {problem}", fix)
