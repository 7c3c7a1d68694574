"""A plug-in controller that misbehaves on purpose at a given time (tests of failure handling).

Loaded as ``"failing_controller:Failing"``; until ``at_s`` it is gravity
compensation plus PD, which keeps the seed robot up for the first samples.
"""

from __future__ import annotations

import numpy as np

from bipedctl.controllers import Controller, Observation
from bipedctl.errors import ControllerError


class Failing(Controller):
    """Fails at ``at_s``: raises, returns NaN or a wrong shape, or raises KeyboardInterrupt.

    Args:
        at_s: When to fail [s].
        mode: "raise", "refuse" (a ControllerError with its own fix), "nan", "shape"
            or "interrupt".
    """

    def __init__(self, *, at_s: float = 0.2, mode: str = "raise") -> None:
        """Store when and how to fail."""
        if mode not in ("raise", "refuse", "nan", "shape", "interrupt"):
            raise ValueError(f"mode {mode!r} is not one of raise, refuse, nan, shape, interrupt")
        self.at_s = at_s
        self.mode = mode

    def reset(self) -> None:
        """Stateless."""

    def compute(self, observation: Observation) -> np.ndarray:
        """Hold the reference with PD + the model's h until ``at_s``, then fail."""
        if observation.t_s >= self.at_s:
            if self.mode == "raise":
                raise RuntimeError("deliberate failure")
            if self.mode == "refuse":
                raise ControllerError("no gait for this robot", "design one with the tool")
            if self.mode == "interrupt":
                raise KeyboardInterrupt
            return np.full(5, np.nan) if self.mode == "nan" else np.zeros(3)
        e = observation.theta - observation.theta_d
        de = observation.dtheta - observation.dtheta_d
        model = observation.model
        return model.h + model.D.dot(observation.ddtheta_d - 400.0 * e - 40.0 * de)


class Interrupting(Failing):
    """:class:`Failing` that raises KeyboardInterrupt (Ctrl-C) at 0.3 s."""

    def __init__(self, *, at_s: float = 0.3, mode: str = "interrupt") -> None:
        """Ctrl-C at ``at_s``."""
        super().__init__(at_s=at_s, mode=mode)


class Unbuildable(Failing):
    """:class:`Failing` whose constructor always refuses (a plug-in that cannot be built)."""

    def __init__(self, *, at_s: float = 0.2, mode: str = "explode") -> None:
        """Refuse ``mode``, whatever it is."""
        super().__init__(at_s=at_s, mode=mode)
