"""Phase variable and radial basis layout shared by every DMP in the library.

Canonical system, the structured-exploration paper eq. 4: ``tau dx/dt = -alpha_x x`` with ``x(0) = 1``,
solved in closed form, ``x(t) = exp(-alpha_x t / tau)``, so the phase carries
no integration error.

Basis layout of the autoencoder paper (section 2.1, after Ude et al. 2010), k = 1..N:

    c_k = exp(-alpha_x (k - 1) / (N - 1)),   h_k = 1 / (c_{k+1} - c_k)^2,   h_N = h_{N-1}

Forcing term (structured-exploration paper eq. 5): ``f(x) = sum_k w_k Psi_k(x) / sum_k Psi_k(x) * x``
with ``Psi_k(x) = exp(-h_k (x - c_k)^2)``. :func:`forcing_features` returns the
row vector ``Psi(x) / sum Psi(x) * x`` so that ``f = features @ weights``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["basis_centers", "basis_widths", "phase", "forcing_features", "forcing_values", "phase_features_on_grid"]


def _check_layout(n_basis: int, alpha_x: float) -> None:
    if int(n_basis) != n_basis or n_basis < 2:
        raise ValueError(f"n_basis must be an integer >= 2 (the width rule needs two centres), got {n_basis!r}")
    if not np.isfinite(alpha_x) or alpha_x <= 0:
        raise ValueError(f"alpha_x must be a positive finite number, got {alpha_x!r}")


def basis_centers(n_basis: int, alpha_x: float = 2.0) -> np.ndarray:
    """Centres ``c_k = exp(-alpha_x (k-1)/(N-1))``, k = 1..N, shape (N,), from 1 down to exp(-alpha_x)."""
    _check_layout(n_basis, alpha_x)
    return np.exp(-alpha_x * np.arange(int(n_basis)) / (int(n_basis) - 1))


def basis_widths(n_basis: int, alpha_x: float = 2.0) -> np.ndarray:
    """Widths ``h_k = 1/(c_{k+1} - c_k)^2`` with ``h_N = h_{N-1}``, shape (N,)."""
    c = basis_centers(n_basis, alpha_x)
    h = 1.0 / np.diff(c) ** 2
    return np.append(h, h[-1])


def phase(t, tau, alpha_x: float = 2.0) -> np.ndarray:
    """Closed-form phase ``x(t) = exp(-alpha_x t / tau)`` (structured-exploration paper eq. 4 with x(0) = 1); t, tau in seconds."""
    return np.exp(-alpha_x * np.asarray(t, dtype=float) / tau)


def _activations(x: np.ndarray, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Unnormalized ``Psi_k(x)``, possibly all scaled by one common factor per x (see below)."""
    e = x[..., None] - centers
    e *= e
    e *= -widths
    if x.size:
        # The ratio Psi_k / sum Psi is unchanged by a common factor; shifting the
        # exponents by their maximum keeps it exact when every Psi_k would underflow
        # (x far below the last centre, e.g. long after the movement with many
        # narrow bases). The shift costs two passes, so it is skipped when the
        # worst exponent is far from underflow (exp(-600) ~ 1e-261 is a normal double).
        worst = max(widths[-1] * max(centers[-1] - float(x.min()), 0.0) ** 2,
                    widths[0] * max(float(x.max()) - centers[0], 0.0) ** 2)
        if worst > 600.0:
            e -= e.max(axis=-1, keepdims=True)
    return np.exp(e, out=e)


def forcing_features(x, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Normalized, phase-scaled activations ``Psi_k(x) / sum_j Psi_j(x) * x``, shape x.shape + (N,).

    ``f(x) = forcing_features(x) @ w`` is the structured-exploration paper eq. 5.
    """
    x = np.asarray(x, dtype=float)
    psi = _activations(x, centers, widths)
    psi *= (x / psi.sum(axis=-1))[..., None]
    return psi


def forcing_values(x, weights: np.ndarray, centers: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Forcing term of the structured-exploration paper eq. 5 for many DMPs: ``x (B, T)``, ``weights (B, N, D)`` -> ``(B, D, T)``.

    Time is the last axis (the layout the integrator wants). Normalizes after the
    weighted sum (D values per sample instead of N), which is what makes
    distinct-tau batch rollouts cheap.
    """
    x = np.asarray(x, dtype=float)
    psi = _activations(x, centers, widths)
    f = np.matmul(weights.transpose(0, 2, 1), psi.transpose(0, 2, 1))
    f *= (x / psi.sum(axis=-1))[:, None, :]
    return f


@lru_cache(maxsize=64)
def _grid_features(n_basis: int, alpha_x: float, step_over_tau: float, n_samples: int, half: bool):
    c = basis_centers(n_basis, alpha_x)
    h = basis_widths(n_basis, alpha_x)
    k = np.arange(n_samples, dtype=float) + (0.5 if half else 0.0)
    x = np.exp(-alpha_x * step_over_tau * k)
    feats = forcing_features(x, c, h)
    x.setflags(write=False)
    feats.setflags(write=False)
    return x, feats


def phase_features_on_grid(n_basis: int, alpha_x: float, dt: float, tau: float, n_samples: int, half: bool = False):
    """Phase and forcing features on the grid ``t_k = k dt`` (or ``(k + 1/2) dt`` if ``half``).

    Returns read-only arrays ``x (n_samples,)`` and ``features (n_samples, N)``;
    cached, because RL rolls out the same grid hundreds of times.
    """
    return _grid_features(int(n_basis), float(alpha_x), float(dt) / float(tau), int(n_samples), bool(half))
