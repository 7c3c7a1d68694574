r"""The nominal model: the controller's robot's reduced dynamics at one measured state.

A controller never sees the plant's true parameters; what it may know is this:
the NOMINAL robot's D(θ), h(θ, θ̇), G(θ), the swing-foot kinematics and, for double
support, the closed-chain terms. Everything is evaluated on first use.

In double support the rear foot roots the chain (pre-swap labels) and the front
foot is held by the ground. With the front-foot Jacobian J (2×5) and
L₁ = Jᵀ(J D⁻¹ Jᵀ)⁻¹, L₂ = J D⁻¹, the closed-chain dynamics read (paper (43)–(46))

.. math:: D θ̈ + \bar h = P\,T_θ, \qquad P = I - L_1 L_2, \qquad
          \bar h = P h + L_1 \dot J θ̇ .
"""

from __future__ import annotations

import numpy as np

from bipedctl.model.coordinates import ReducedState, StanceCoordinates
from bipedctl.model.linalg import solve

_IDENTITY_5 = np.eye(5)


class NominalModel:
    """The nominal robot's reduced dynamics at one state, evaluated on first use.

    Args:
        coords: Stance coordinates of the NOMINAL robot for the current stance.
        theta: Measured paper coordinates [rad].
        dtheta: Their rates [rad/s].
    """

    def __init__(self, coords: StanceCoordinates, theta: np.ndarray, dtheta: np.ndarray) -> None:
        """Store the state; nothing is computed until an attribute is read."""
        self._coords = coords
        self._theta = theta
        self._dtheta = dtheta
        # Evaluated on first use (a plain attribute: Python 3.11's cached_property
        # takes a lock on every first read, a measurable cost once per sample).
        self._reduced: ReducedState | None = None
        self._closed: tuple[np.ndarray, np.ndarray] | None = None
        self._gravity: np.ndarray | None = None

    @property
    def _state(self) -> ReducedState:
        if self._reduced is None:
            self._reduced = self._coords.evaluate(self._theta, self._dtheta)
        return self._reduced

    @property
    def reduced(self) -> ReducedState:
        """D, h and the swing foot's kinematics at this state, in one record."""
        return self._state

    @property
    def theta(self) -> np.ndarray:
        """The paper coordinates this model is evaluated at [rad]."""
        return self._theta

    @property
    def dtheta(self) -> np.ndarray:
        """Their rates [rad/s]."""
        return self._dtheta

    @property
    def D(self) -> np.ndarray:
        """Nominal inertia matrix D₀(θ), 5×5 [kg·m²]."""
        return self._state.D

    @property
    def h(self) -> np.ndarray:
        """Nominal bias h₀(θ, θ̇) = H₀θ̇ + G₀ of the open chain, 5 [N·m]."""
        return self._state.h

    @property
    def gravity(self) -> np.ndarray:
        """Nominal gravity term G₀(θ) = h₀(θ, 0), 5 [N·m] (the torque that holds θ still)."""
        if self._gravity is None:
            self._gravity = self._coords.evaluate(self._theta, np.zeros(5)).h
        return self._gravity

    @property
    def swing_foot_position_m(self) -> np.ndarray:
        """Swing (DSP: front) foot relative to the stance (rear) foot, (x, z) [m]."""
        return self._state.swing_foot_position_m

    @property
    def swing_foot_jacobian(self) -> np.ndarray:
        """J = ∂(swing foot)/∂θ, 2×5 [m/rad]."""
        return self._state.swing_foot_jacobian

    @property
    def swing_foot_drift(self) -> np.ndarray:
        """J̇ θ̇, 2 [m/s²]."""
        return self._state.swing_foot_drift

    @property
    def _closed_chain(self) -> tuple[np.ndarray, np.ndarray]:
        if self._closed is None:
            state = self._state
            jac = state.swing_foot_jacobian
            d_inv_jt = solve(state.D, jac.T)
            l1 = solve(jac.dot(d_inv_jt), jac).T  # L₁ = Jᵀ (J D⁻¹ Jᵀ)⁻¹ (the 2×2 is symmetric)
            projector = _IDENTITY_5 - l1.dot(d_inv_jt.T)  # I − L₁ L₂ with L₂ = J D⁻¹
            self._closed = projector, projector.dot(state.h) + l1.dot(state.swing_foot_drift)
        return self._closed

    @property
    def projector(self) -> np.ndarray:
        """P = I − L₁L₂ of (43): a rank-3 projector, singular (never invert it)."""
        return self._closed_chain[0]

    @property
    def constrained_h(self) -> np.ndarray:
        """h̄ = P h + L₁ J̇θ̇ of (46), the closed-chain bias [N·m]."""
        return self._closed_chain[1]

    @property
    def coordinates(self) -> StanceCoordinates:
        """The nominal stance coordinates (for torque maps, kinematics)."""
        return self._coords
