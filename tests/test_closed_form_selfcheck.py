"""Self-check of ``tests/closed_form.py`` against a numerical Lagrangian.

The closed form ``(D, h)`` is compared with quantities computed only from the
link COM kinematics (``paper_kinetic_energy``, ``paper_potential_energy``):

* ``D`` is the Hessian of ``T`` w.r.t. ``dtheta`` (checked by polarisation, which
  is exact up to round-off because ``T`` is quadratic in ``dtheta``).
* ``h = d/dt(dT/d dtheta)|_{ddtheta=0} - dT/dtheta + dV/dtheta`` by central
  finite differences in ``theta`` with step ``EPS = 1e-5``. Truncation error is
  ``O(EPS^2) ~ 1e-10`` and round-off ``~ 1e-16 * |T, V| / EPS ~ 1e-9`` (|V| is
  ~1e2 J), so a relative tolerance of 1e-6 leaves a wide margin while still
  catching any wrong coefficient or sign.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import pytest
from closed_form import (
    SEED,
    paper_dynamics,
    paper_gravity,
    paper_kinetic_energy,
    paper_potential_energy,
    paper_swing_foot,
    paper_swing_foot_jacobian,
)

EPS = 1e-5
"""Central finite-difference step in theta (rad)."""

N_STATES = 25
"""Number of seeded random states per parameter set."""

G = 9.81


def _perturbed_random(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Seed parameters with every entry independently scaled by 0.7..1.3."""
    return {k: v * rng.uniform(0.7, 1.3, size=5) for k, v in SEED.items()}


PARAMS: dict[str, dict[str, np.ndarray]] = {
    "seed": SEED,
    "mass_inertia_x1.2": dict(SEED, masses=1.2 * SEED["masses"], inertias=1.2 * SEED["inertias"]),
    "mass_x0.8_inertia_x1.5": dict(
        SEED, masses=0.8 * SEED["masses"], inertias=1.5 * SEED["inertias"]
    ),
    "random_all": _perturbed_random(np.random.default_rng(12345)),
}


def _states(seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded random (theta, dtheta) pairs covering wide angle/velocity ranges."""
    rng = np.random.default_rng(seed)
    return [
        (rng.uniform(-np.pi, np.pi, size=5), rng.uniform(-4.0, 4.0, size=5))
        for _ in range(N_STATES)
    ]


def _kinetic(params: dict[str, np.ndarray]) -> Callable[[np.ndarray, np.ndarray], float]:
    """Kinetic energy ``T(theta, dtheta)`` bound to ``params``."""
    return lambda th, dth: paper_kinetic_energy(th, dth, **params)


def _potential(params: dict[str, np.ndarray]) -> Callable[[np.ndarray], float]:
    """Potential energy ``V(theta)`` bound to ``params``."""
    return lambda th: paper_potential_energy(th, g=G, **params)


def _swap_args(
    kin: Callable[[np.ndarray, np.ndarray], float], dtheta: np.ndarray, theta: np.ndarray
) -> float:
    """Evaluate ``kin(theta, dtheta)``; used to freeze ``dtheta`` with ``partial``."""
    return kin(theta, dtheta)


def _grad_theta(fun: Callable[[np.ndarray], float], theta: np.ndarray) -> np.ndarray:
    """Central finite-difference gradient of a scalar function of theta."""
    out = np.zeros(5)
    for i in range(5):
        step = np.zeros(5)
        step[i] = EPS
        out[i] = (fun(theta + step) - fun(theta - step)) / (2.0 * EPS)
    return out


def _momentum_from_energy(
    kin: Callable[[np.ndarray, np.ndarray], float], theta: np.ndarray, dtheta: np.ndarray
) -> np.ndarray:
    """``dT/d dtheta`` from energies only (exact central difference: T is quadratic)."""
    out = np.zeros(5)
    for i in range(5):
        step = np.zeros(5)
        step[i] = 1.0
        out[i] = (kin(theta, dtheta + step) - kin(theta, dtheta - step)) / 2.0
    return out


def _assert_close(actual: np.ndarray, expected: np.ndarray, rel: float) -> None:
    """Assert ``|actual - expected|_inf <= rel * max(1, |expected|_inf)``."""
    scale = max(1.0, float(np.max(np.abs(expected))))
    err = float(np.max(np.abs(actual - expected)))
    assert err <= rel * scale, f"max error {err:.3e} > {rel:.1e} * {scale:.3e}"


@pytest.mark.parametrize("name", list(PARAMS))
def test_kinetic_energy_matches_quadratic_form(name: str) -> None:
    """(a) ``dtheta^T D dtheta / 2`` equals the COM-based kinetic energy."""
    params = PARAMS[name]
    for theta, dtheta in _states(1):
        big_d, _ = paper_dynamics(theta, dtheta, g=G, **params)
        quad = 0.5 * dtheta @ big_d @ dtheta
        kin = paper_kinetic_energy(theta, dtheta, **params)
        assert abs(quad - kin) <= 1e-12 * abs(kin)


@pytest.mark.parametrize("name", list(PARAMS))
def test_inertia_matrix_is_hessian_of_kinetic_energy(name: str) -> None:
    """``D`` is symmetric and equals ``d^2 T / d dtheta^2`` (polarisation)."""
    params = PARAMS[name]
    kin = _kinetic(params)
    zero = np.zeros(5)
    basis = np.eye(5)
    for theta, dtheta in _states(2):
        big_d, _ = paper_dynamics(theta, dtheta, g=G, **params)
        np.testing.assert_array_equal(big_d, big_d.T)
        hess = np.array(
            [
                [
                    kin(theta, basis[i] + basis[j]) - kin(theta, basis[i]) - kin(theta, basis[j])
                    for j in range(5)
                ]
                for i in range(5)
            ]
        )
        hess[np.diag_indices(5)] = [2.0 * kin(theta, basis[i]) for i in range(5)]
        _assert_close(big_d, hess, 1e-12)
        assert kin(theta, zero) == 0.0
        assert np.all(np.linalg.eigvalsh(big_d) > 0.0)


@pytest.mark.parametrize("name", list(PARAMS))
def test_bias_matches_numerical_lagrangian(name: str) -> None:
    """(b) ``h`` equals ``d/dt(dT/d dtheta) - dT/dtheta + dV/dtheta`` at ``ddtheta = 0``."""
    params = PARAMS[name]
    kin = _kinetic(params)
    pot = _potential(params)
    for theta, dtheta in _states(3):
        _, h = paper_dynamics(theta, dtheta, g=G, **params)
        # d/dt (D dtheta) at ddtheta = 0 is (dD/dtheta . dtheta) dtheta: central FD of D
        # along the direction dtheta.
        d_plus, _ = paper_dynamics(theta + EPS * dtheta, dtheta, g=G, **params)
        d_minus, _ = paper_dynamics(theta - EPS * dtheta, dtheta, g=G, **params)
        ddt_momentum = (d_plus - d_minus) @ dtheta / (2.0 * EPS)
        dt_dtheta = _grad_theta(functools.partial(_swap_args, kin, dtheta), theta)
        dv_dtheta = _grad_theta(pot, theta)
        _assert_close(h, ddt_momentum - dt_dtheta + dv_dtheta, 1e-6)

        # Same check with the momentum taken from the energies only (no D at all).
        p_plus = _momentum_from_energy(kin, theta + EPS * dtheta, dtheta)
        p_minus = _momentum_from_energy(kin, theta - EPS * dtheta, dtheta)
        ddt_momentum_e = (p_plus - p_minus) / (2.0 * EPS)
        _assert_close(h, ddt_momentum_e - dt_dtheta + dv_dtheta, 1e-6)

        # Gravity alone: h(dtheta = 0) = G = dV/dtheta.
        _, h0 = paper_dynamics(theta, np.zeros(5), g=G, **params)
        _assert_close(h0, dv_dtheta, 1e-6)
        _assert_close(paper_gravity(theta, g=G, **params), dv_dtheta, 1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(PARAMS))
def test_energy_is_conserved_unactuated(name: str) -> None:
    """Integrating ``D ddtheta = -h`` with RK4 conserves ``T + V`` (passivity)."""
    params = PARAMS[name]
    rng = np.random.default_rng(4)

    def rhs(x: np.ndarray) -> np.ndarray:
        big_d, h = paper_dynamics(x[:5], x[5:], g=G, **params)
        return np.concatenate([x[5:], np.linalg.solve(big_d, -h)])

    def energy(x: np.ndarray) -> float:
        return paper_kinetic_energy(x[:5], x[5:], **params) + paper_potential_energy(
            x[:5], g=G, **params
        )

    x = np.concatenate([rng.uniform(-1.0, 1.0, 5), rng.uniform(-1.0, 1.0, 5)])
    e0 = energy(x)
    dt = 1e-4
    for _ in range(2000):
        k1 = rhs(x)
        k2 = rhs(x + 0.5 * dt * k1)
        k3 = rhs(x + 0.5 * dt * k2)
        k4 = rhs(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    assert abs(energy(x) - e0) <= 1e-8 * max(1.0, abs(e0))


@pytest.mark.parametrize("seed", [5, 6])
def test_swing_foot_jacobian_matches_finite_differences(seed: int) -> None:
    """(c) ``paper_swing_foot_jacobian`` equals central FD of ``paper_swing_foot``."""
    for theta, _ in _states(seed):
        for lengths in (SEED["lengths"], 1.2 * SEED["lengths"]):
            jac = paper_swing_foot_jacobian(theta, lengths)
            assert jac.shape == (2, 5)
            fd = np.zeros((2, 5))
            for i in range(5):
                step = np.zeros(5)
                step[i] = EPS
                plus = np.array(paper_swing_foot(theta + step, lengths))
                minus = np.array(paper_swing_foot(theta - step, lengths))
                fd[:, i] = (plus - minus) / (2.0 * EPS)
            _assert_close(jac, fd, 1e-9)
            np.testing.assert_array_equal(jac[:, 2], 0.0)


def test_swing_foot_geometry() -> None:
    """Swing-foot position at a few configurations with known geometry."""
    lengths = SEED["lengths"]
    x, z = paper_swing_foot(np.zeros(5), lengths)
    assert abs(x) < 1e-15
    assert abs(z - (lengths[0] + lengths[1] - lengths[3] - lengths[4])) < 1e-15
    # Stance leg leaning forward by q, swing leg the mirror image (sigma_4,5 = -1 makes
    # theta_4,5 = +q point down and forward): swing foot at (2 L sin q, 0).
    q = 0.3
    leg = lengths[0] + lengths[1]
    x, z = paper_swing_foot(np.array([q, q, 0.0, q, q]), lengths)
    assert abs(x - 2.0 * leg * np.sin(q)) < 1e-14
    assert abs(z) < 1e-14
    # Swing leg parallel to the stance leg: swing foot back at the stance foot.
    x, z = paper_swing_foot(np.array([q, q, 0.7, -q, -q]), lengths)
    assert abs(x) < 1e-14
    assert abs(z) < 1e-14
