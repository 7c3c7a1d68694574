r"""Classical sliding-mode control with a boundary layer.

Per joint, with a linear surface and the nominal model,

.. math::

    S = ė + λ e, \qquad
    T_θ = D_0 \big(\ddot θ_d - λ ė - k \operatorname{sat}(S/φ)\big) + h_0

(h̄₀ of (46) in DSP; see :mod:`~bipedctl.controllers.ctc`). Outside the layer
|S| > φ the switching term k sign(S) rejects any lumped disturbance
|D₀⁻¹φ_d| < k; inside, the law is linear, Ṡ = −(k/φ) S on the nominal model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

from bipedctl.compiled import core
from bipedctl.controllers.base import Controller, computes_as
from bipedctl.controllers.contract import joint_gains
from bipedctl.controllers.ctc import computed_torque
from bipedctl.controllers.observation import Observation
from bipedctl.controllers.registry import register_controller
from bipedctl.controllers.sliding import check_boundary_layer, switching


@register_controller("smc")
class SMC(Controller):
    r"""Sliding mode S = ė + λe with T_θ = D₀(θ̈_d − λė − k sat(S/φ)) + h₀.

    The defaults (λ = 20 s⁻¹, k = 20 rad/s², φ = 0.5 rad/s) give inside the layer
    the error poles −λ = −20 and −k/φ = −40 rad/s, and reject lumped disturbances
    up to 20 rad/s² (the +20 % mass case needs about 12).

    Args:
        lambda_per_s: Surface slope λ, per joint [1/s].
        k_rad_per_s2: Switching gain k, per joint [rad/s²].
        boundary_layer_rad_per_s: Layer width φ [rad/s], > 0.

    Attributes:
        lambda_per_s: λ, (5,) [1/s].
        k_rad_per_s2: k, (5,) [rad/s²].
        boundary_layer_rad_per_s: φ [rad/s].

    Internals (logged each sample):
        ``S`` (5) [rad/s].
    """

    internal_units: ClassVar[Mapping[str, tuple[str, ...]]] = {"S": ("rad/s",)}

    def __init__(
        self,
        *,
        lambda_per_s: float | Sequence[float] = 20.0,
        k_rad_per_s2: float | Sequence[float] = 20.0,
        boundary_layer_rad_per_s: float = 0.5,
    ) -> None:
        """Validate and store the gains."""
        self.lambda_per_s = joint_gains(lambda_per_s, "lambda_per_s")
        self.k_rad_per_s2 = joint_gains(k_rad_per_s2, "k_rad_per_s2")
        layer = check_boundary_layer(boundary_layer_rad_per_s)
        assert layer is not None
        self.boundary_layer_rad_per_s = layer
        self._twin: SmcTwin | None = None
        self.reset()

    def reset(self) -> None:
        """Clear the logged surface."""
        self._surface = np.zeros(5)

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ of the boundary-layer sliding-mode law [N·m]."""
        error_rate = observation.error_rate
        self._surface = error_rate + self.lambda_per_s * observation.error
        acceleration = (
            observation.ddtheta_d
            - self.lambda_per_s * error_rate
            - self.k_rad_per_s2 * switching(self._surface, self.boundary_layer_rad_per_s)
        )
        return computed_torque(observation, acceleration)

    def internals(self) -> dict[str, np.ndarray]:
        """S of the last sample."""
        return {"S": self._surface.copy()}

    def use_compiled_core(self, enabled: bool) -> None:
        """On a compiled loop, keep a twin of this law in the core for quiet stretches."""
        self._twin = SmcTwin(self) if enabled else None

    def compiled_twin(self) -> SmcTwin | None:
        """This law in the compiled core, for quiet stretches (None for a subclass's compute)."""
        return self._twin if computes_as(self, SMC) else None


class SmcTwin:
    """:meth:`SMC.compute` in the compiled core (``cpp/stretch.cpp``): the same arithmetic.

    SMC has no state; :meth:`store` hands back the last sample's surface.

    Args:
        law: The Python law.
    """

    def __init__(self, law: SMC) -> None:
        """Hand the gains and the boundary layer to the compiled core."""
        compiled = core()
        assert compiled is not None, "use_compiled_core(True) is said only by a compiled loop"
        self.law = law
        self.core = compiled.SmcTwin(law.lambda_per_s, law.k_rad_per_s2,
                                     law.boundary_layer_rad_per_s)  # fmt: skip

    def load(self) -> None:
        """Nothing: SMC has no state."""

    def store(self) -> None:
        """The last sample's S into the law."""
        self.law._surface = self.core.internals()
