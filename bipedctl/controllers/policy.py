r"""Learned policies as controllers: what a policy sees, its file, and the ``policy`` law.

A policy trained in a :mod:`bipedctl.envs` environment with a residual action runs
as a controller: the environment's law plus the policy's residual,

    Tθ = law(observation) + s ⊙ clip(W (f − μ) ⊘ σ, −1, 1),

where f are the features of the observation (:func:`policy_features`: θ, θ̇, the
phase one-hot, the time in the phase, θ_d, θ̇_d), μ and σ the observation
normalisation, W the weights and s the residual's scale per joint [N·m]. The
environment and the controller compute f with the same function from the same
:class:`~bipedctl.controllers.Observation`, so a policy does in a run what it did
in training.

A policy file (JSON, :class:`Policy`) holds the weights, the normalisation, the
law (name and parameters), the residual's scale, the environment options it was
trained with and a record of its training. ``bipedctl run SCENARIO --controller
policy:FILE`` runs it (``policy:NAME`` a shipped one, :func:`shipped_policies`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from bipedctl.controllers.base import Controller
from bipedctl.controllers.observation import Observation, Phase
from bipedctl.controllers.registry import make_controller, register_controller
from bipedctl.errors import ControllerError

#: The ``format`` field of a policy file.
POLICY_FORMAT = "bipedctl-policy"
#: The version of the file layout this module writes and reads.
POLICY_VERSION = 1

#: The phases of the one-hot feature, in order.
PHASES = (Phase.SSP, Phase.DSP)


def feature_names() -> tuple[str, ...]:
    """Names of the entries of :func:`policy_features`, in order (θ_i is θ_1 … θ_5)."""
    joints = range(1, 6)
    return (
        *(f"theta_{i}" for i in joints),
        *(f"dtheta_{i}" for i in joints),
        *(f"phase_{phase.value}" for phase in PHASES),
        "time_in_phase",
        *(f"theta_d_{i}" for i in joints),
        *(f"dtheta_d_{i}" for i in joints),
    )


#: Number of features.
FEATURE_SIZE = len(feature_names())


class PhaseClock:
    """The time since the first sample of the current phase (an observation does not carry it).

    A new phase starts where the phase or the stance side differs from the previous
    sample's, and at the first sample after :meth:`reset`.
    """

    def __init__(self) -> None:
        """A clock that has seen no sample."""
        self.reset()

    def reset(self) -> None:
        """A new run."""
        self._phase: tuple[Phase, str] | None = None
        self._start_s = 0.0

    def time_in_phase_s(self, observation: Observation) -> float:
        """Time since the first sample of ``observation``'s phase [s] (0 at that sample)."""
        phase = (Phase(observation.phase), observation.stance)
        if phase != self._phase:
            self._phase, self._start_s = phase, observation.t_s
        return observation.t_s - self._start_s


def policy_features(observation: Observation, time_in_phase_s: float) -> np.ndarray:
    """The features f of an observation (:func:`feature_names`), float64.

    θ [rad], θ̇ [rad/s], the phase one-hot (SSP, DSP), the time in the phase [s],
    θ_d [rad], θ̇_d [rad/s].
    """
    features = np.empty(FEATURE_SIZE)
    features[0:5] = observation.theta
    features[5:10] = observation.dtheta
    features[10] = observation.phase == Phase.SSP
    features[11] = observation.phase == Phase.DSP
    features[12] = time_in_phase_s
    features[13:18] = observation.theta_d
    features[18:23] = observation.dtheta_d
    return features


@dataclass(frozen=True, eq=False)
class Policy:
    """A linear policy with its normalisation, the law it corrects and how it was trained.

    Attributes:
        weights: W, (5, features): the action before clipping is W (f − μ) ⊘ σ.
        observation_mean: μ, per feature.
        observation_std: σ, per feature (> 0).
        residual_scale_Nm: s, the residual at action 1, per θ_i [N·m].
        law: The law the residual is added to (a controller name or ``module:Class``).
        law_params: That law's parameters.
        features: The feature names the policy reads (:func:`feature_names`, and
            the environment's extra features if it was trained with any).
        env: The environment options it was trained with (:mod:`bipedctl.envs`).
        training: A record of its training (method, rollouts, wall time ...).
    """

    weights: np.ndarray
    observation_mean: np.ndarray
    observation_std: np.ndarray
    residual_scale_Nm: np.ndarray
    law: str
    law_params: dict[str, Any] = field(default_factory=dict)
    features: tuple[str, ...] = feature_names()
    env: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Check the shapes and values; store read-only float64 arrays.

        Raises:
            ControllerError: A shape that does not fit the features, a value not finite,
                a σ not positive.
        """
        n = len(self.features)
        shapes = {"weights": (5, n), "observation_mean": (n,), "observation_std": (n,),
                  "residual_scale_Nm": (5,)}  # fmt: skip
        for name, shape in shapes.items():
            array = np.array(getattr(self, name), dtype=float)
            if array.shape != shape or not np.isfinite(array).all():
                raise ControllerError(
                    f"policy {name} has shape {array.shape} (or values not finite), not {shape}",
                    f"give {shape} finite numbers ({n} features: {', '.join(self.features)})",
                )
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if np.any(self.observation_std <= 0.0):
            raise ControllerError(
                "policy observation_std has entries ≤ 0", "give every feature a scale > 0"
            )

    @classmethod
    def zero(cls, law: str, residual_scale_Nm: Any, **fields: Any) -> Policy:
        """The policy whose residual is zero everywhere (the start of training)."""
        n = len(fields.get("features", feature_names()))
        return cls(np.zeros((5, n)), np.zeros(n), np.ones(n),
                   np.broadcast_to(np.asarray(residual_scale_Nm, dtype=float), (5,)),
                   law, **fields)  # fmt: skip

    def action(self, features: np.ndarray) -> np.ndarray:
        """clip(W (f − μ) ⊘ σ, −1, 1): the environment's action (5,)."""
        normalised = (features - self.observation_mean) / self.observation_std
        return np.clip(self.weights.dot(normalised), -1.0, 1.0)

    def residual_Nm(self, features: np.ndarray) -> np.ndarray:
        """The residual s ⊙ action added to the law's Tθ [N·m]."""
        return self.residual_scale_Nm * self.action(features)

    def to_mapping(self) -> dict[str, Any]:
        """The file's content: plain JSON values (floats written to round-trip exactly)."""
        return {
            "format": POLICY_FORMAT,
            "version": POLICY_VERSION,
            "kind": "linear residual",
            "law": {"name": self.law, "params": self.law_params},
            "residual_scale_Nm": self.residual_scale_Nm.tolist(),
            "features": list(self.features),
            "observation_mean": self.observation_mean.tolist(),
            "observation_std": self.observation_std.tolist(),
            "weights": self.weights.tolist(),
            "env": self.env,
            "training": self.training,
        }

    def save(self, path: str | Path) -> Path:
        """Write the policy file (JSON) and return its path."""
        path = Path(path)
        path.write_text(json.dumps(self.to_mapping(), indent=1) + "\n", encoding="utf-8")
        return path

    @classmethod
    def from_mapping(cls, data: Any, source: str = "policy") -> Policy:
        """The policy of a file's content.

        Raises:
            ControllerError: Not a bipedctl policy, another version, a key missing.
        """
        if not isinstance(data, dict) or data.get("format") != POLICY_FORMAT:
            raise ControllerError(
                f"{source} is not a bipedctl policy file (no format = '{POLICY_FORMAT}')",
                "give a file written by Policy.save (examples/train_residual.py writes one)",
            )
        if data.get("version") != POLICY_VERSION:
            raise ControllerError(
                f"{source} has version {data.get('version')!r}; this bipedctl reads"
                f" {POLICY_VERSION}",
                "train it again with this version of bipedctl",
            )
        try:
            return cls(
                weights=np.asarray(data["weights"], dtype=float),
                observation_mean=np.asarray(data["observation_mean"], dtype=float),
                observation_std=np.asarray(data["observation_std"], dtype=float),
                residual_scale_Nm=np.asarray(data["residual_scale_Nm"], dtype=float),
                law=str(data["law"]["name"]),
                law_params=dict(data["law"].get("params", {})),
                features=tuple(data["features"]),
                env=dict(data.get("env", {})),
                training=dict(data.get("training", {})),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ControllerError(
                f"{source} lacks or mangles an entry ({exc!r})",
                "give a file written by Policy.save, unedited",
            ) from exc


def shipped_policies() -> dict[str, Path]:
    """``{name: path}`` of the policies shipped with bipedctl."""
    folder = resources.files("bipedctl.controllers") / "policies"
    return {
        Path(entry.name).name.removesuffix(".json"): Path(str(entry))
        for entry in sorted(folder.iterdir(), key=lambda e: e.name)
        if entry.name.endswith(".json")
    }


def policy_file(name_or_path: str | Path) -> Path:
    """The file of a shipped policy by name, or a path to a policy file.

    Raises:
        ControllerError: Neither (the message lists the shipped names).
    """
    shipped = shipped_policies()
    if str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    path = Path(name_or_path).expanduser()
    if not path.is_file():
        raise ControllerError(
            f"policy '{name_or_path}' is neither a shipped policy nor a file",
            f"give the path of a policy file, or one of: {', '.join(shipped) or 'none'}",
        )
    return path


def load_policy(name_or_path: str | Path) -> Policy:
    """Read a policy file (or a shipped policy by name).

    Raises:
        ControllerError: No such policy, not JSON, or not a bipedctl policy.
    """
    path = policy_file(name_or_path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ControllerError(
            f"policy file '{name_or_path}' cannot be read as JSON ({exc})",
            "give a file written by Policy.save",
        ) from exc
    return Policy.from_mapping(data, f"policy file '{name_or_path}'")


class ResidualLaw(Controller):
    """A law plus a residual Tθ: Tθ = law(observation) + :attr:`residual_Nm`.

    The residual is set from outside between samples (an environment's agent), or
    by a subclass (:class:`PolicyController`). Its internals are the law's and the
    residual.

    Args:
        law: The law's name or ``module:Class``.
        law_params: Its parameters.

    Attributes:
        residual_Nm: The residual added at the next sample (5) [N·m].
    """

    def __init__(self, *, law: str = "anftsm", law_params: dict[str, Any] | None = None) -> None:
        """Build the law; the residual starts at zero."""
        self.law = make_controller(law, **(law_params or {}))
        self.residual_Nm = np.zeros(5)

    def reset(self) -> None:
        """Reset the law; the residual to zero."""
        self.law.reset()
        self.residual_Nm = np.zeros(5)

    def compute(self, observation: Observation) -> np.ndarray:
        """The law's Tθ plus the residual [N·m]."""
        return self.law.compute(observation) + self.residual_Nm

    def use_compiled_core(self, enabled: bool) -> None:
        """Tell the law (the residual is Python either way)."""
        self.law.use_compiled_core(enabled)

    def internals(self) -> dict[str, np.ndarray]:
        """The law's internals and ``residual_Nm``."""
        return {**self.law.internals(), "residual_Nm": np.array(self.residual_Nm, dtype=float)}


#: The policy the ``policy`` controller runs without a path.
DEFAULT_POLICY = "anftsm-residual"


@register_controller("policy")
class PolicyController(ResidualLaw):
    """A trained residual policy on its law (``policy:FILE``; docs/learning.md).

    Args:
        path: The policy file, or the name of a shipped policy.

    Raises:
        ControllerError: The file does not load, or the policy needs what a
            controller does not see (features other than :func:`feature_names`).
    """

    reference_parameter = "path"  # policy:FILE (or policy:NAME) sets it

    @classmethod
    def check_reference(cls, value: str) -> None:
        """Refuse ``policy:VALUE`` whose VALUE is neither a shipped policy nor a file."""
        policy_file(value)

    def __init__(self, *, path: str = DEFAULT_POLICY) -> None:
        """Read the policy and build its law."""
        policy = load_policy(path)
        if policy.features != feature_names():
            extra = [name for name in policy.features if name not in feature_names()]
            raise ControllerError(
                f"policy '{path}' reads features a controller does not see"
                f" ({', '.join(extra) or 'in another order'})",
                "train it in an environment without contact_forces (the controller's"
                " observation has no foot forces), or run it in the environment",
            )
        super().__init__(law=policy.law, law_params=policy.law_params)
        self.policy = policy
        self.clock = PhaseClock()

    def reset(self) -> None:
        """Reset the law and the phase clock."""
        super().reset()
        self.clock.reset()

    def compute(self, observation: Observation) -> np.ndarray:
        """The law's Tθ plus the policy's residual at ``observation`` [N·m]."""
        features = policy_features(observation, self.clock.time_in_phase_s(observation))
        self.residual_Nm = self.policy.residual_Nm(features)
        return super().compute(observation)
