r"""ANFTSM: the paper's adaptive nonsingular fast terminal sliding-mode controller (sec. 4).

Per joint i (errata §4: the laws act channel by channel), with the surface S of
(27) (:mod:`~bipedctl.controllers.sliding`):

.. math::

    T_θ = T_{eq} + T_{au} \qquad (29)

    T_{eq} = D_0 \ddot θ_d + h_0
        - \frac{1}{β w_2} D_0 |ė|^{2-β} (1 + α w_1 |e|^{α-1}) \operatorname{sign}(ė)

    T_{au} = -D_0 \big(w S + (\hat δ_1 + \hat δ_2 |θ| + \hat δ_3 |θ̇|^2 + ξ)
        \operatorname{sign}(S)\big) \qquad (30)

    \dot{\hat δ}_1 = ε_1 |S| |ė|^{β-1}, \quad
    \dot{\hat δ}_2 = ε_2 |S| |ė|^{β-1} |θ|, \quad
    \dot{\hat δ}_3 = ε_3 |S| |ė|^{β-1} |θ̇|^2, \qquad \hat δ(0) = 0. \qquad (31)

In double support (49)–(50) are the same laws with their own parameters and
estimates (μ̂ in the paper), h₀ replaced by the closed-chain bias h̄₀ of (46), and
the commanded Tθ = T̄_eq + T̄_au returned as it is: (49)'s (I − L₁L₂)⁻¹ does not
exist (P is a rank-3 projector) and the plant applies P Tθ itself.

The estimates are integrated by explicit Euler at the controller's own samples:
at sample k, δ̂ += (t_k − t_{k−1}) · rate_{k−1} for the phase of sample k − 1
(no change at the first sample), then the torque uses the updated δ̂.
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
from bipedctl.errors import ControllerError

_ONES_3 = np.ones(3)


@register_controller("anftsm")
class ANFTSM(Controller):
    r"""Adaptive nonsingular fast terminal sliding mode, (27)–(31) and (49)–(50).

    Defaults are Table 2 with β_SSP = 5/3 (the printed 5.3 violates 1 < β < 2,
    errata §4). Parameters ending in ``_ssp`` act in single support, ``_dsp`` in
    double support. Gains documented "per joint" take a scalar or 5 values.

    Args:
        alpha_ssp, alpha_dsp: α of (27) [-].
        beta_ssp, beta_dsp: β of (27) [-]; 1 < β < 2 < α expected (a warning otherwise).
        w1_ssp, w1_dsp: w₁ of (27) [rad^(1−α)].
        w2_ssp, w2_dsp: w₂ of (27) [s^β·rad^(1−β)], > 0.
        w_ssp, w_dsp: Reaching gain w of (30), per joint (a diagonal matrix) [1/s²].
        xi_ssp, xi_dsp: ξ of (30), per joint [rad/s²].
        eps_ssp, eps_dsp: (ε₁, ε₂, ε₃) of (31) [1/s per unit of |S||ė|^(β−1)·regressor].
        shared_estimates: One δ̂ for both phases instead of one per phase.
        boundary_layer: None for the paper's sign(S); a width φ [rad] for sat(S/φ).
        rate_floor_rad_per_s: Floor on |ė| in powers with a negative exponent
            (only reached when β > 2 or β < 1) [rad/s].
        error_floor_rad: Floor on |e| in powers with a negative exponent (α < 1) [rad].

    Attributes:
        surfaces: Surface (27) of each phase, ``{"ssp": ..., "dsp": ...}``.
        w: Reaching gain per phase, (5,) each [1/s²].
        xi: ξ per phase, (5,) each [rad/s²].
        eps: (ε₁, ε₂, ε₃) per phase, (3,) each.
        shared_estimates: Whether both phases adapt one δ̂.
        boundary_layer: φ [rad] or None.

    Internals (logged each sample):
        ``S`` (5) [rad]; ``delta_hat_ssp``, ``delta_hat_dsp`` (3×5: rows δ̂₁ [rad/s²],
        δ̂₂ [1/s²], δ̂₃ [1/rad], after this sample's update); ``delta_hat_rate``
        (3×5, the rate (31) at this sample, applied over the next interval);
        ``switching_gain`` (5) [rad/s²]; ``T_eq``, ``T_au`` (5) [N·m].
    """

    internal_units: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "S": ("rad",),
        "delta_hat_rate": ("rad/s³", "1/s³", "1/(rad·s)"),
        "switching_gain": ("rad/s²",),
        "T_eq": ("N·m",),
        "T_au": ("N·m",),
        "delta_hat_ssp": ("rad/s²", "1/s²", "1/rad"),
        "delta_hat_dsp": ("rad/s²", "1/s²", "1/rad"),
    }

    def __init__(
        self,
        *,
        alpha_ssp: float = 2.0,
        beta_ssp: float = 5.0 / 3.0,
        w1_ssp: float = 1.0,
        w2_ssp: float = 1.0,
        w_ssp: float | Sequence[float] = 95.0,
        xi_ssp: float | Sequence[float] = 0.01,
        eps_ssp: Sequence[float] = (0.01, 0.01, 0.01),
        alpha_dsp: float = 2.0,
        beta_dsp: float = 1.9,
        w1_dsp: float = 1.0,
        w2_dsp: float = 1.0,
        w_dsp: float | Sequence[float] = 115.0,
        xi_dsp: float | Sequence[float] = 0.01,
        eps_dsp: Sequence[float] = (0.01, 0.01, 0.01),
        shared_estimates: bool = False,
        boundary_layer: float | None = None,
        rate_floor_rad_per_s: float = 0.1,
        error_floor_rad: float = 0.01,
    ) -> None:
        """Validate and store the parameters; the estimates start at zero."""
        self.surfaces = phase_surfaces(
            (alpha_ssp, beta_ssp, w1_ssp, w2_ssp),
            (alpha_dsp, beta_dsp, w1_dsp, w2_dsp),
            rate_floor_rad_per_s,
            error_floor_rad,
        )
        self.w = {"ssp": joint_gains(w_ssp, "w_ssp"), "dsp": joint_gains(w_dsp, "w_dsp")}
        self.xi = {"ssp": joint_gains(xi_ssp, "xi_ssp"), "dsp": joint_gains(xi_dsp, "xi_dsp")}
        self.eps = {"ssp": _adaptation_gains(eps_ssp, "eps_ssp"),
                    "dsp": _adaptation_gains(eps_dsp, "eps_dsp")}  # fmt: skip
        self._eps_columns = {phase: gains[:, None] for phase, gains in self.eps.items()}
        self.shared_estimates = bool(shared_estimates)
        self.boundary_layer = check_boundary_layer(boundary_layer)
        self._sliding_torque: SlidingTorqueFunction = terminal_sliding_torque
        self._twin: AnftsmTwin | None = None
        self.reset()

    def reset(self) -> None:
        """δ̂ = 0 in both phases; forget the previous sample."""
        ssp = np.zeros((3, 5))
        self._estimates = {"ssp": ssp, "dsp": ssp if self.shared_estimates else np.zeros((3, 5))}
        self._pending: tuple[Phase, np.ndarray] | None = None
        self._regressor = np.ones((3, 5))
        self._internals = {
            "S": np.zeros(5),
            "delta_hat_rate": np.zeros((3, 5)),
            "switching_gain": np.zeros(5),
            "T_eq": np.zeros(5),
            "T_au": np.zeros(5),
        }

    def delta_hat(self, phase: Phase) -> np.ndarray:
        """The current estimate of ``phase``, 3×5 (rows δ̂₁, δ̂₂, δ̂₃), a copy."""
        return self._estimates[check_phase(phase)].copy()

    def set_delta_hat(self, phase: Phase, value: np.ndarray) -> None:
        """Overwrite the estimate of ``phase`` (warm start, tests); 3×5, finite, ≥ 0."""
        array = np.asarray(value, dtype=float)
        if array.shape != (3, 5) or not np.all(np.isfinite(array)) or np.any(array < 0):
            raise ControllerError(
                f"δ̂ of shape {array.shape} with values {array} is not a valid estimate",
                "give a finite, non-negative 3×5 array (rows δ̂₁, δ̂₂, δ̂₃; columns joints)",
            )
        self._estimates[check_phase(phase)][:] = array

    def compute(self, observation: Observation) -> np.ndarray:
        """Tθ = T_eq + T_au of (30) (SSP) or (49) (DSP) [N·m]; advances δ̂ by (31)."""
        phase = check_phase(observation.phase)
        self._advance_estimates(observation.dt_s)
        surface, estimate = self.surfaces[phase], self._estimates[phase]
        regressor = self._regressor  # rows: 1, |θ|, |θ̇|² of (30)–(31)
        np.abs(observation.theta, out=regressor[1])
        np.square(observation.dtheta, out=regressor[2])
        # Column sums Σ_rows δ̂ ⊙ regressor as a product (.sum(axis=0) costs 60 % more).
        gain = _ONES_3.dot(estimate * regressor) + self.xi[phase]
        result = self._sliding_torque(
            observation, surface, self.w[phase], gain, self.boundary_layer
        )
        rate = (self._eps_columns[phase] * regressor) * result.adaptation_drive
        self._pending = (phase, rate)
        self._internals = {
            "S": result.surface,
            "delta_hat_rate": rate,
            "switching_gain": gain,
            "T_eq": result.equivalent,
            "T_au": result.auxiliary,
        }
        return result.torque

    def use_compiled_core(self, enabled: bool) -> None:
        """Compute (27)–(30) with their compiled twin when the loop runs on the compiled core."""
        self._sliding_torque = sliding_torque_function(enabled)
        self._twin = AnftsmTwin(self) if enabled else None

    def compiled_twin(self) -> AnftsmTwin | None:
        """This law in the compiled core (on a compiled loop), for quiet stretches.

        None for a subclass that changes compute() or internals(): the twin is this
        class's law, not the subclass's.
        """
        return self._twin if computes_as(self, ANFTSM) else None

    def internals(self) -> dict[str, np.ndarray]:
        """S, both estimates, the adaptation rate, the switching gain, T_eq and T_au."""
        values = dict(self._internals)  # compute() builds new arrays every sample
        values["delta_hat_rate"] = values["delta_hat_rate"].copy()  # the pending update's rate
        values["delta_hat_ssp"] = self._estimates["ssp"].copy()
        values["delta_hat_dsp"] = self._estimates["dsp"].copy()
        return values

    def _advance_estimates(self, dt_s: float) -> None:
        """Explicit Euler of (31) over the last sample period with the previous sample's rate."""
        if dt_s < 0.0:
            raise ControllerError(
                f"observation.dt_s = {dt_s} s: time went back", "call reset() before replaying"
            )
        if self._pending is not None:
            phase, rate = self._pending
            self._estimates[phase] += dt_s * rate


class AnftsmTwin:
    """:meth:`ANFTSM.compute` and its estimates in the compiled core (``cpp/stretch.cpp``).

    The same operations in the same order (the column sums of δ̂ ⊙ regressor, and
    D₀ products, in Eigen instead of BLAS); :meth:`load` and :meth:`store` move the
    law's state (δ̂ of both phases, the pending rate and the last internals) across.

    Args:
        law: The Python law.
    """

    def __init__(self, law: ANFTSM) -> None:
        """Hand the law's parameters to the compiled core."""
        compiled = core()
        assert compiled is not None, "use_compiled_core(True) is said only by a compiled loop"
        self.law = law
        surfaces = [law.surfaces[phase].parameters for phase in (Phase.SSP, Phase.DSP)]
        self.core = compiled.AnftsmTwin(
            *surfaces,
            law.w["ssp"], law.w["dsp"], law.xi["ssp"], law.xi["dsp"], law.eps["ssp"],
            law.eps["dsp"], law.boundary_layer or 0.0, law.shared_estimates,
        )  # fmt: skip

    def load(self) -> None:
        """The law's state into the twin."""
        law = self.law
        phase, rate = -1, _ZEROS_3x5
        if law._pending is not None:
            phase, rate = _PHASES.index(law._pending[0]), law._pending[1]
        values = law._internals
        self.core.load(law._estimates["ssp"], law._estimates["dsp"], phase, rate, values["S"],
                       values["switching_gain"], values["T_eq"], values["T_au"])  # fmt: skip

    def store(self) -> None:
        """The twin's state into the law: as if its last samples had run in Python."""
        law = self.law
        ssp, dsp, phase, rate, surface, gain, equivalent, auxiliary = self.core.state()
        law._estimates["ssp"][:] = ssp
        law._estimates["dsp"][:] = dsp  # the same array when the estimates are shared
        law._pending = None if phase < 0 else (_PHASES[phase], rate)
        law._internals = {"S": surface, "delta_hat_rate": rate, "switching_gain": gain,
                          "T_eq": equivalent, "T_au": auxiliary}  # fmt: skip


_PHASES = (Phase.SSP, Phase.DSP)
_ZEROS_3x5 = np.zeros((3, 5))


def _adaptation_gains(value: Sequence[float], name: str) -> np.ndarray:
    gains = np.asarray(value, dtype=float)
    if gains.shape != (3,) or not np.all(np.isfinite(gains)) or np.any(gains < 0):
        raise ControllerError(
            f"{name} = {value!r} is not three non-negative numbers",
            "give (ε₁, ε₂, ε₃) of (31), e.g. [0.01, 0.01, 0.01]",
        )
    return gains
