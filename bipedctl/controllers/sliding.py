r"""The nonsingular fast terminal sliding surface (27) and its equivalent control (30).

Shared by :mod:`~bipedctl.controllers.anftsm` and :mod:`~bipedctl.controllers.nftsm`.
Per joint, with e = θ − θ_d and ė = θ̇ − θ̇_d,

.. math::

    S = e + w_1 |e|^α \operatorname{sign}(e) + w_2 |ė|^β \operatorname{sign}(ė)
    \qquad (27)

    \dot S = ė + α w_1 |e|^{α-1} ė + β w_2 |ė|^{β-1} \ddot e . \qquad (28)

Setting Ṡ = 0 gives the equivalent acceleration error of (30),

.. math:: \ddot e_{eq} = -\frac{1}{β w_2} |ė|^{2-β} (1 + α w_1 |e|^{α-1}) \operatorname{sign}(ė),

so the equivalent torque is T_eq = D₀(θ̈_d + ë_eq) + h₀. The surface is
nonsingular only for 1 < β < 2 and α > β (the paper's conditions). Outside them
(e.g. Table 2's printed β_SSP = 5.3, errata §4) a power of |ė| or |e| with a
negative exponent diverges as its base goes to zero; there the base is floored
(|ė| ≥ ``rate_floor``, |e| ≥ ``error_floor``) so the torque stays finite. The
floors never act on a power with a non-negative exponent, so for valid
parameters the law is the paper's, unchanged.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from math import copysign
from typing import NamedTuple

import numpy as np

from bipedctl.compiled import core
from bipedctl.controllers.ctc import computed_torque, model_bias
from bipedctl.controllers.observation import Observation, Phase
from bipedctl.errors import ControllerError


class SurfaceParameterWarning(UserWarning):
    """The terminal surface's exponents violate 1 < β < 2 or α > β (errata §4)."""


def switching(surface: np.ndarray, boundary_layer: float | None) -> np.ndarray:
    """sign(S), or sat(S/φ) = clip(S/φ, −1, 1) with a boundary layer of width φ."""
    if boundary_layer is None:
        return np.sign(surface)
    return np.clip(surface / boundary_layer, -1.0, 1.0)


def check_phase(phase: str) -> Phase:
    """``phase`` if it is "ssp" or "dsp", else ControllerError."""
    if phase == "ssp":
        return Phase.SSP
    if phase == "dsp":
        return Phase.DSP
    raise ControllerError(f"observation phase {phase!r} is not a phase", "use 'ssp' or 'dsp'")


def check_boundary_layer(boundary_layer: float | None) -> float | None:
    """Validate a boundary-layer width (None: literal sign)."""
    if boundary_layer is None:
        return None
    value = float(boundary_layer)
    if not (np.isfinite(value) and value > 0.0):
        raise ControllerError(
            f"boundary_layer = {boundary_layer!r} is not a positive width",
            "give a width > 0 in the units of S, or None for the literal sign(S)",
        )
    return value


@dataclass(frozen=True)
class TerminalSurface:
    """Surface (27) for one phase, with the floors of its negative powers.

    Attributes:
        alpha: Exponent α of |e| [-].
        beta: Exponent β of |ė| [-].
        w1: Weight w₁ of |e|^α [rad^(1−α)].
        w2: Weight w₂ of |ė|^β [s^β·rad^(1−β)], > 0 (it divides (30)).
        rate_floor: Floor on |ė| in powers with a negative exponent [rad/s].
        error_floor: Floor on |e| in powers with a negative exponent [rad].
        label: Name used in messages (e.g. "SSP").
    """

    alpha: float
    beta: float
    w1: float
    w2: float
    rate_floor: float
    error_floor: float
    label: str = ""

    def __post_init__(self) -> None:
        """Reject unusable values; warn (once, here) about non-paper exponents."""
        checks = (
            ("alpha", self.alpha, 0.0, False),
            ("beta", self.beta, 0.0, False),
            ("w1", self.w1, 0.0, True),
            ("w2", self.w2, 0.0, False),
            ("rate_floor", self.rate_floor, 0.0, False),
            ("error_floor", self.error_floor, 0.0, False),
        )
        for name, value, bound, allow_bound in checks:
            ok = np.isfinite(value) and (value >= bound if allow_bound else value > bound)
            if not ok:
                relation = "≥" if allow_bound else ">"
                raise ControllerError(
                    f"{self.label} surface parameter {name} = {value!r} is invalid",
                    f"give a finite {name} {relation} {bound}",
                )
        if not (1.0 < self.beta < 2.0) or self.alpha <= self.beta:
            warnings.warn(
                f"{self.label} terminal surface has α = {self.alpha:g}, β = {self.beta:g}: "
                "the surface is nonsingular only for 1 < β < 2 and α > β "
                f"(paper (27); Table 2's β_SSP = 5.3 is a typo for 5/3, errata §4). "
                f"Negative powers are floored (|ė| ≥ {self.rate_floor:g} rad/s, "
                f"|e| ≥ {self.error_floor:g} rad), so the torque stays finite but may be "
                "very large.",
                SurfaceParameterWarning,
                stacklevel=4,
            )

    @property
    def parameters(self) -> list[float]:
        """(α, β, w₁, w₂, rate_floor, error_floor): the surface as the compiled twins take it."""
        return [self.alpha, self.beta, self.w1, self.w2, self.rate_floor, self.error_floor]

    def overflow(self, error_rad: float, rate_rad_per_s: float) -> ControllerError:
        """The error for a power of (27)–(30) that overflows at e, ė: the state has diverged."""
        return ControllerError(
            f"{self.label} terminal law overflows at e = {error_rad:.3g} rad,"
            f" ė = {rate_rad_per_s:.3g} rad/s",
            "the state has diverged: lower the gains or check the reference",
        )

    def law_terms(
        self,
        observation: Observation,
        reaching_gain: np.ndarray,
        switching_gain: np.ndarray,
        boundary_layer: float | None,
    ) -> SurfaceTerms:
        r"""S of (27) and the per-joint accelerations of the law (30), together.

        With e = θ − θ_d and ė = θ̇ − θ̇_d,

        .. math::

            S = e + w_1 |e|^α \operatorname{sign}(e) + w_2 |ė|^β \operatorname{sign}(ė),
            \qquad
            \ddot e_{eq} = -\frac{1}{β w_2} |ė|^{2-β} (1 + α w_1 |e|^{α-1})
            \operatorname{sign}(ė),

        the equivalent command θ̈_d + ë_eq, the auxiliary command −(w S + K sign(S))
        (sat(S/φ) with a boundary layer φ), and |S| |ė|^(β−1), the drive of the
        adaptation (31) (|ė|^(β−1) is the factor of Ṡ's control channel). Negative
        powers use the floors (|ė| ≥ rate_floor, |e| ≥ error_floor).
        """
        alpha, beta, w1, w2 = self.alpha, self.beta, self.w1, self.w2
        to_equivalent, alpha_w1 = -1.0 / (beta * w2), alpha * w1
        # Floors of the bases, zero (no effect) where the exponent is not negative.
        floor_eq = self.rate_floor if beta > 2.0 else 0.0  # |ė|^(2−β)
        floor_error = self.error_floor if alpha < 1.0 else 0.0  # |e|^(α−1)
        floor_weight = self.rate_floor if beta < 1.0 else 0.0  # |ė|^(β−1)
        p_eq, p_error, p_weight = 2.0 - beta, alpha - 1.0, beta - 1.0
        layer = boundary_layer
        value, equivalent, auxiliary, drive_31 = [], [], [], []
        # Joint by joint on floats: the law is per channel (errata §4), and one pass over
        # five joints costs a third of the thirty NumPy calls of the vector form.
        # |x|^p sign(x) = copysign(|x|^p, x) for p > 0; sign(ė) = 0 zeroes ë_eq.
        obs = observation
        for theta, theta_d, dtheta, dtheta_d, acceleration_d, w, k in zip(
            obs.theta.tolist(), obs.theta_d.tolist(), obs.dtheta.tolist(),
            obs.dtheta_d.tolist(), obs.ddtheta_d.tolist(),
            reaching_gain.tolist(), switching_gain.tolist(), strict=True,
        ):  # fmt: skip
            e, r = theta - theta_d, dtheta - dtheta_d
            abs_e, abs_r = abs(e), abs(r)
            # "not x < floor" keeps a NaN (a comparison with NaN is False): it must reach Tθ.
            try:
                s = e + w1 * copysign(abs_e**alpha, e) + w2 * copysign(abs_r**beta, r)
                rate_term = (abs_r if not abs_r < floor_eq else floor_eq) ** p_eq
                error_term = (abs_e if not abs_e < floor_error else floor_error) ** p_error
                weight = (abs_r if not abs_r < floor_weight else floor_weight) ** p_weight
            except OverflowError:  # float ** raises where NumPy would return inf
                raise self.overflow(e, r) from None
            drive = rate_term * (1.0 + alpha_w1 * error_term)
            equivalent.append(acceleration_d + (to_equivalent * copysign(drive, r) if r else 0.0))
            if layer is None:
                switch = copysign(1.0, s) if s else 0.0
            else:
                switch = min(1.0, max(-1.0, s / layer))
            auxiliary.append(-(w * s + k * switch))
            drive_31.append(abs(s) * weight)
            value.append(s)
        return SurfaceTerms(
            np.array(value), np.array(equivalent), np.array(auxiliary), np.array(drive_31)
        )


def phase_surfaces(
    ssp: tuple[float, float, float, float],
    dsp: tuple[float, float, float, float],
    rate_floor: float,
    error_floor: float,
) -> dict[Phase, TerminalSurface]:
    """The SSP and DSP surfaces (27) from their (α, β, w₁, w₂), with shared floors."""
    return {
        Phase.SSP: TerminalSurface(*ssp, rate_floor, error_floor, "SSP"),
        Phase.DSP: TerminalSurface(*dsp, rate_floor, error_floor, "DSP"),
    }


class SurfaceTerms(NamedTuple):
    """What (27), (30) and (31) need from the errors at one sample.

    Attributes:
        value: S [rad].
        equivalent_command: θ̈_d + ë_eq, the acceleration T_eq commands (30) [rad/s²].
        auxiliary_command: −(w S + K sign(S)), the acceleration T_au commands [rad/s²].
        adaptation_drive: |S| |ė|^(β−1), the common factor of the rates (31).
    """

    value: np.ndarray
    equivalent_command: np.ndarray
    auxiliary_command: np.ndarray
    adaptation_drive: np.ndarray


class SlidingTorque(NamedTuple):
    """The parts of a terminal sliding-mode torque at one sample.

    Attributes:
        torque: Tθ = T_eq + T_au [N·m].
        surface: S of (27) [rad].
        equivalent: T_eq of (30) (T̄_eq of (49) in DSP) [N·m].
        auxiliary: T_au of (30) (T̄_au of (49) in DSP) [N·m].
        adaptation_drive: |S| |ė|^(β−1) (floored), for the adaptation (31).
    """

    torque: np.ndarray
    surface: np.ndarray
    equivalent: np.ndarray
    auxiliary: np.ndarray
    adaptation_drive: np.ndarray


def terminal_sliding_torque(
    observation: Observation,
    surface: TerminalSurface,
    reaching_gain: np.ndarray,
    switching_gain: np.ndarray,
    boundary_layer: float | None,
) -> SlidingTorque:
    r"""Tθ = T_eq + T_au of (29)–(30) (SSP) or (49) (DSP, applied without (I − L₁L₂)⁻¹).

    .. math::

        T_{eq} = D_0 (\ddot θ_d + \ddot e_{eq}) + h_0, \qquad
        T_{au} = -D_0 (w S + K \operatorname{sign}(S)),

    with h₀ replaced by h̄₀ in DSP, K the switching gain (ANFTSM: δ̂₁ + δ̂₂|θ| +
    δ̂₃|θ̇|² + ξ; NFTSM: a constant) and sign(S) replaced by sat(S/φ) when a
    boundary layer φ is given.

    Args:
        observation: The sample.
        surface: Surface (27) of the observation's phase.
        reaching_gain: w, per joint [1/s²].
        switching_gain: K, per joint [rad/s²].
        boundary_layer: φ [rad], or None for the literal sign(S).
    """
    terms = surface.law_terms(observation, reaching_gain, switching_gain, boundary_layer)
    equivalent = computed_torque(observation, terms.equivalent_command)
    auxiliary = observation.model.D.dot(terms.auxiliary_command)
    return SlidingTorque(
        equivalent + auxiliary, terms.value, equivalent, auxiliary, terms.adaptation_drive
    )


#: :func:`terminal_sliding_torque` or its compiled twin (the same arguments and result).
SlidingTorqueFunction = Callable[
    [Observation, TerminalSurface, np.ndarray, np.ndarray, float | None], SlidingTorque
]


def compiled_sliding_torque(
    observation: Observation,
    surface: TerminalSurface,
    reaching_gain: np.ndarray,
    switching_gain: np.ndarray,
    boundary_layer: float | None,
) -> SlidingTorque:
    """:func:`terminal_sliding_torque` in the compiled core (``cpp/sliding.cpp``), the same terms.

    Raises:
        ControllerError: A power overflows (the state has diverged), as the reference does.
    """
    compiled = core()
    assert compiled is not None, "use_compiled_core(True) is said only by a compiled loop"
    obs = observation
    torque, value, equivalent, auxiliary, drive, overflow_joint = compiled.terminal_sliding_torque(
        obs.theta, obs.theta_d, obs.dtheta, obs.dtheta_d, obs.ddtheta_d, obs.model.D,
        model_bias(obs), surface.alpha, surface.beta, surface.w1, surface.w2,
        surface.rate_floor, surface.error_floor, reaching_gain, switching_gain,
        0.0 if boundary_layer is None else boundary_layer,
    )  # fmt: skip
    if overflow_joint >= 0:
        i = overflow_joint
        raise surface.overflow(obs.theta[i] - obs.theta_d[i], obs.dtheta[i] - obs.dtheta_d[i])
    return SlidingTorque(torque, value, equivalent, auxiliary, drive)


def sliding_torque_function(compiled: bool) -> SlidingTorqueFunction:
    """:func:`compiled_sliding_torque` when ``compiled``, else the reference."""
    return compiled_sliding_torque if compiled else terminal_sliding_torque
