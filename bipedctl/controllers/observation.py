"""What a controller sees at one control sample.

An :class:`Observation` carries time, phase, stance side, the measured state in
paper coordinates, the reference, and lazy access to the NOMINAL robot's reduced
dynamics (:class:`~bipedctl.model.NominalModel`; the plant's true parameters are
never exposed to a controller).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bipedctl.model.nominal import NominalModel
from bipedctl.model.phase import Phase

__all__ = ["NominalModel", "Observation", "Phase"]


@dataclass(frozen=True)
class Observation:
    """One control sample.

    Attributes:
        t_s: Time [s].
        phase: "ssp" or "dsp".
        stance: Stance side ("left"/"right"); in DSP the rear foot (pre-swap label).
        theta, dtheta: Measured paper coordinates [rad] and rates [rad/s].
        theta_d, dtheta_d, ddtheta_d: Reference and its derivatives.
        model: The nominal robot's reduced dynamics at (theta, dtheta).
        dt_s: Time since the previous sample [s]; 0 at the first sample of a run
            (what a stateful law integrates over: x += dt_s · ẋ).
    """

    t_s: float
    phase: Phase
    stance: str
    theta: np.ndarray
    dtheta: np.ndarray
    theta_d: np.ndarray
    dtheta_d: np.ndarray
    ddtheta_d: np.ndarray
    model: NominalModel
    dt_s: float = 0.0

    @property
    def error(self) -> np.ndarray:
        """Tracking error e = θ − θ_d [rad]."""
        return self.theta - self.theta_d

    @property
    def error_rate(self) -> np.ndarray:
        """ė = θ̇ − θ̇_d [rad/s]."""
        return self.dtheta - self.dtheta_d
