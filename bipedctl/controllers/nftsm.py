r"""NFTSM: the paper's surface and equivalent law with a fixed switching gain.

The non-adaptive baseline of :mod:`~bipedctl.controllers.anftsm`: surface (27),
T_eq of (30) (of (49) in DSP, with h̄₀), and

.. math:: T_{au} = -D_0 \big(w S + k \operatorname{sign}(S)\big)

with a constant per-joint gain k in place of δ̂₁ + δ̂₂|θ| + δ̂₃|θ̇|² + ξ. There is no
adaptation and no state besides the logged internals.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np

from bipedctl.compiled import core
from bipedctl.controllers.base import Controller, computes_as
from bipedctl.controllers.contract import joint_gains
from bipedctl.controllers.observation import Observation, Phase
from bipedctl.controllers.registry import register_controller
from bipedctl.controllers.sliding import (
    SlidingTorqueFunction,
    check_boundary_layer,
    check_phase,
    phase_surfaces,
    sliding_torque_function,
    terminal_sliding_torque,
)


@register_controller("nftsm")
class NFTSM(Controller):
    r"""Nonsingular fast terminal sliding mode with a fixed switching gain.

    Surface parameters and defaults are those of :class:`~bipedctl.controllers.anftsm.ANFTSM`
    (Table 2, β_SSP = 5/3).

    Args:
        alpha_ssp, alpha_dsp: α of (27) [-].
        beta_ssp, beta_dsp: β of (27) [-]; 1 < β < 2 < α expected (a warning otherwise).
        w1_ssp, w1_dsp: w₁ of (27) [rad^(1−α)].
        w2_ssp, w2_dsp: w₂ of (27) [s^β·rad^(1−β)], > 0.
        w_ssp, w_dsp: Reaching gain w, per joint [1/s²].
        k_ssp, k_dsp: Switching gain k, per joint [rad/s²].
        boundary_layer: None for sign(S); a width φ [rad] for sat(S/φ).
        rate_floor_rad_per_s: Floor on |ė| in powers with a negative exponent [rad/s].
        error_floor_rad: Floor on |e| in powers with a negative exponent [rad].

    Attributes:
        surfaces: Surface (27) of each phase.
        w: Reaching gain per phase, (5,) each [1/s²].
        k: Switching gain per phase, (5,) each [rad/s²].
        boundary_layer: φ [rad] or None.

    Internals (logged each sample):
        ``S`` (5) [rad]; ``T_eq``, ``T_au`` (5) [N·m].
    """

    internal_units: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "S": ("rad",),
        "T_eq": ("N·m",),
        "T_au": ("N·m",),
    }

    def __init__(
        self,
        *,
        alpha_ssp: float = 2.0,
        beta_ssp: float = 5.0 / 3.0,
        w1_ssp: float = 1.0,
        w2_ssp: float = 1.0,
        w_ssp: float | Sequence[float] = 95.0,
        k_ssp: float | Sequence[float] = 2.0,
        alpha_dsp: float = 2.0,
        beta_dsp: float = 1.9,
        w1_dsp: float = 1.0,
        w2_dsp: float = 1.0,
        w_dsp: float | Sequence[float] = 115.0,
        k_dsp: float | Sequence[float] = 2.0,
        boundary_layer: float | None = None,
        rate_floor_rad_per_s: float = 0.1,
        error_floor_rad: float = 0.01,
    ) -> None:
        """Validate and store the parameters."""
        self.surfaces = phase_surfaces(
            (alpha_ssp, beta_ssp, w1_ssp, w2_ssp),
            (alpha_dsp, beta_dsp, w1_dsp, w2_dsp),
            rate_floor_rad_per_s,
            error_floor_rad,
        )
        self.w = {"ssp": joint_gains(w_ssp, "w_ssp"), "dsp": joint_gains(w_dsp, "w_dsp")}
        self.k = {"ssp": joint_gains(k_ssp, "k_ssp"), "dsp": joint_gains(k_dsp, "k_dsp")}
        self.boundary_layer = check_boundary_layer(boundary_layer)
        self._sliding_torque: SlidingTorqueFunction = terminal_sliding_torque
        self._twin: NftsmTwin | None = None
        self.reset()

    def reset(self) -> None:
        """Clear the logged internals (the law itself has no state)."""
        self._internals = {"S": np.zeros(5), "T_eq": np.zeros(5), "T_au": np.zeros(5)}

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ = T_eq + T_au [N·m]."""
        phase = check_phase(observation.phase)
        result = self._sliding_torque(
            observation, self.surfaces[phase], self.w[phase], self.k[phase], self.boundary_layer
        )
        self._internals = {"S": result.surface, "T_eq": result.equivalent, "T_au": result.auxiliary}
        return result.torque

    def use_compiled_core(self, enabled: bool) -> None:
        """Compute (27)–(30) with their compiled twin when the loop runs on the compiled core."""
        self._sliding_torque = sliding_torque_function(enabled)
        self._twin = NftsmTwin(self) if enabled else None

    def compiled_twin(self) -> NftsmTwin | None:
        """This law in the compiled core, for quiet stretches (None for a subclass's compute)."""
        return self._twin if computes_as(self, NFTSM) else None

    def internals(self) -> dict[str, np.ndarray]:
        """S, T_eq and T_au of the last sample."""
        return dict(self._internals)  # compute() builds new arrays every sample


class NftsmTwin:
    """:meth:`NFTSM.compute` in the compiled core (``cpp/stretch.cpp``): the same arithmetic.

    NFTSM has no state; :meth:`store` hands back the internals of the last sample.

    Args:
        law: The Python law.
    """

    def __init__(self, law: NFTSM) -> None:
        """Hand the law's parameters to the compiled core."""
        compiled = core()
        assert compiled is not None, "use_compiled_core(True) is said only by a compiled loop"
        self.law = law
        surfaces = [law.surfaces[phase].parameters for phase in (Phase.SSP, Phase.DSP)]
        self.core = compiled.NftsmTwin(
            *surfaces,
            law.w["ssp"], law.w["dsp"], law.k["ssp"], law.k["dsp"], law.boundary_layer or 0.0,
        )  # fmt: skip

    def load(self) -> None:
        """Nothing: NFTSM has no state."""

    def store(self) -> None:
        """The last sample's S, T_eq and T_au into the law."""
        surface, equivalent, auxiliary = np.split(self.core.internals(), 3)
        self.law._internals = {"S": surface, "T_eq": equivalent, "T_au": auxiliary}
