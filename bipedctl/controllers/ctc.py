r"""Computed-torque control, and the model-based torque every such law shares.

Every model-based controller of bipedctl commands an acceleration v and maps it
through the nominal model:

.. math::

    T_θ = D_0(θ)\, v + h_0(θ, θ̇) \quad \text{(SSP, as (30))}, \qquad
    T_θ = D_0(θ)\, v + \bar h_0(θ, θ̇) \quad \text{(DSP, as (49))},

with h̄₀ = P h₀ + L₁ J̇θ̇ the closed-chain bias (46). In DSP the commanded Tθ is
returned as it is: the plant applies P Tθ, and P = I − L₁L₂ is singular, so (49)'s
(I − L₁L₂)⁻¹ is never formed (errata §4). On the nominal model P D₀ v + P h̄₀ makes
θ̈ the D₀-weighted projection of v onto the closed-chain constraint.

Computed torque (CTC) uses v = θ̈_d − K_d ė − K_p e; on the nominal plant in SSP
the error then obeys ë + K_d ė + K_p e = 0 exactly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from bipedctl.compiled import core
from bipedctl.controllers.base import Controller, computes_as
from bipedctl.controllers.contract import joint_gains
from bipedctl.controllers.observation import Observation
from bipedctl.controllers.registry import register_controller


def model_bias(observation: Observation) -> np.ndarray:
    """h₀ in SSP, h̄₀ = P h₀ + L₁ J̇θ̇ in DSP (46), of the nominal model [N·m]."""
    if observation.phase == "dsp":
        return observation.model.constrained_h
    return observation.model.h


def computed_torque(observation: Observation, acceleration: np.ndarray) -> np.ndarray:
    """Tθ = D₀ v + h₀ (SSP) or D₀ v + h̄₀ (DSP) for a commanded acceleration v [rad/s²]."""
    # ndarray.dot: on 5×5 operands `@` costs 70 % more (its generalized-ufunc dispatch).
    return np.asarray(observation.model.D.dot(acceleration) + model_bias(observation))


@register_controller("ctc")
class CTC(Controller):
    r"""Computed torque: T_θ = D₀(θ̈_d − K_d ė − K_p e) + h₀ (h̄₀ in DSP).

    The defaults K_p = 400 s⁻², K_d = 40 s⁻¹ place both error poles at −20 rad/s
    (ω_n = 20 rad/s ≈ 3.2 Hz, ζ = 1) on every joint.

    Args:
        kp_per_s2: K_p, scalar or one per joint [1/s²].
        kd_per_s: K_d, scalar or one per joint [1/s].

    Attributes:
        kp_per_s2: K_p, (5,) [1/s²].
        kd_per_s: K_d, (5,) [1/s].
    """

    def __init__(
        self,
        *,
        kp_per_s2: float | Sequence[float] = 400.0,
        kd_per_s: float | Sequence[float] = 40.0,
    ) -> None:
        """Store the gains (scalars are applied to every joint)."""
        self.kp_per_s2 = joint_gains(kp_per_s2, "kp_per_s2")
        self.kd_per_s = joint_gains(kd_per_s, "kd_per_s")
        self._twin: CtcTwin | None = None

    def reset(self) -> None:
        """Nothing to reset: CTC has no state."""

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ of the computed-torque law [N·m]."""
        acceleration = (
            observation.ddtheta_d
            - self.kd_per_s * observation.error_rate
            - self.kp_per_s2 * observation.error
        )
        return computed_torque(observation, acceleration)

    def use_compiled_core(self, enabled: bool) -> None:
        """On a compiled loop, keep a twin of this law in the core for quiet stretches."""
        self._twin = CtcTwin(self) if enabled else None

    def compiled_twin(self) -> CtcTwin | None:
        """This law in the compiled core, for quiet stretches (None for a subclass's compute)."""
        return self._twin if computes_as(self, CTC) else None


class CtcTwin:
    """:meth:`CTC.compute` in the compiled core (``cpp/stretch.cpp``): the same arithmetic.

    CTC has no state, so :meth:`load` and :meth:`store` have nothing to move.

    Args:
        law: The Python law.
    """

    def __init__(self, law: CTC) -> None:
        """Hand the gains to the compiled core."""
        compiled = core()
        assert compiled is not None, "use_compiled_core(True) is said only by a compiled loop"
        self.core = compiled.CtcTwin(law.kp_per_s2, law.kd_per_s)

    def load(self) -> None:
        """Nothing: CTC has no state."""

    def store(self) -> None:
        """Nothing: CTC has no state."""
