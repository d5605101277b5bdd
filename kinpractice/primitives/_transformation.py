"""Exact discretization of the DMP transformation system (structured-exploration paper eqs. 2-3).

In normalized time ``s = t / tau`` the transformation system of one DoF is
linear and time-invariant,

    d/ds [y, z] = A [y, z] + [0, 1] u,   A = [[0, 1], [-alpha_z beta_z, -alpha_z]],
    u(s) = alpha_z beta_z g + f(x(s)),

so over a step ``dt`` (``r = dt / tau`` in normalized time) it is integrated
exactly with the matrix exponential, the input ``u`` being held
piecewise linear between grid points (first-order hold, Franklin, Powell &
Workman, *Digital Control of Dynamic Systems*, sec. 6.3.2):

    s_{k+1} = Phi s_k + G0 u_k + G1 u_{k+1},

    expm([[A r, B r, 0], [0, 0, 1], [0, 0, 0]]) = [[Phi, Gam1, Gam2], ...],
    G0 = Gam1 - Gam2,  G1 = Gam2.

The attractor dynamics carry no discretization error; the only error is the
linear interpolation of the forcing term between samples, O(dt^2). The phase
is exact (closed form). The same step map is used by the single rollout, the
batch rollout (as an equivalent second-order recursion evaluated by
``scipy.signal.lfilter`` in C) and the closed-loop ``step`` API.

By Cayley-Hamilton the output ``y`` of the step map obeys, for k >= 2,

    y_k + a1 y_{k-1} + a2 y_{k-2} = b0 u_k + b1 u_{k-1} + b2 u_{k-2},
    a1 = -trace(Phi), a2 = det(Phi),

and likewise ``z`` with its own numerator; that recursion is what ``lfilter``
evaluates, started from the exact ``s_0`` and ``s_1``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.linalg import expm

__all__ = ["step_matrices", "filter_coefficients", "integrate_transformation"]


@lru_cache(maxsize=512)
def step_matrices(alpha_z: float, beta_z: float, step_over_tau: float):
    """``(Phi (2,2), G0 (2,), G1 (2,))`` of the first-order-hold step map for ``r = dt / tau``."""
    r = float(step_over_tau)
    m = np.zeros((4, 4))
    m[0, 1] = r
    m[1, 0] = -alpha_z * beta_z * r
    m[1, 1] = -alpha_z * r
    m[1, 2] = r
    m[2, 3] = 1.0
    e = expm(m)
    phi = e[:2, :2].copy()
    gam1 = e[:2, 2].copy()
    gam2 = e[:2, 3].copy()
    g0 = gam1 - gam2
    for arr in (phi, g0, gam2):
        arr.setflags(write=False)
    return phi, g0, gam2


@lru_cache(maxsize=512)
def filter_coefficients(alpha_z: float, beta_z: float, step_over_tau: float):
    """``(b_y (3,), b_z (3,), a (3,))``: the recursion of y and z equivalent to the step map."""
    phi, g0, g1 = step_matrices(alpha_z, beta_z, step_over_tau)
    p11, p12, p21, p22 = phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1]
    a = np.array([1.0, -(p11 + p22), p11 * p22 - p12 * p21])
    # Rows of adj(zI - Phi) = [[z - p22, p12], [p21, z - p11]] applied to (G0 + G1 z).
    b_y = np.array([g1[0], g0[0] - p22 * g1[0] + p12 * g1[1], -p22 * g0[0] + p12 * g0[1]])
    b_z = np.array([g1[1], p21 * g1[0] + g0[1] - p11 * g1[1], p21 * g0[0] - p11 * g0[1]])
    return b_y, b_z, a


def integrate_transformation(u: np.ndarray, y0: np.ndarray, z0: np.ndarray, alpha_z: float, beta_z: float,
                             step_over_tau: float):
    """Integrate the transformation system over a grid for many independent signals at once.

    Parameters
    ----------
    u : ndarray, shape (..., T)
        Input ``alpha_z beta_z g + f(x)`` at the grid points (time on the last,
        contiguous axis, which is what ``lfilter`` runs fastest along).
    y0, z0 : ndarray, shape (...)
        Initial position and scaled velocity ``z = tau dy/dt``.
    alpha_z, beta_z : float
        Gains of the structured-exploration paper eq. 2.
    step_over_tau : float
        Grid step divided by tau (normalized time step), shared by all signals.

    Returns
    -------
    y, z : ndarray, shape (..., T)
    """
    phi, g0, g1 = step_matrices(alpha_z, beta_z, step_over_tau)
    n = u.shape[-1]
    if n < 3:
        y = np.empty_like(u)
        z = np.empty_like(u)
        y[..., 0] = y0
        z[..., 0] = z0
        if n == 2:
            y[..., 1] = phi[0, 0] * y0 + phi[0, 1] * z0 + g0[0] * u[..., 0] + g1[0] * u[..., 1]
            z[..., 1] = phi[1, 0] * y0 + phi[1, 1] * z0 + g0[1] * u[..., 0] + g1[1] * u[..., 1]
        return y, z
    u0, u1 = u[..., 0], u[..., 1]
    y1 = phi[0, 0] * y0 + phi[0, 1] * z0 + g0[0] * u0 + g1[0] * u1
    z1 = phi[1, 0] * y0 + phi[1, 1] * z0 + g0[1] * u0 + g1[1] * u1
    # Imported here: scipy.signal costs ~1 s to import, and `kinpractice --help`
    # reaches this module through the task modules the CLI registers.
    from scipy.signal import lfilter

    b_y, b_z, a = filter_coefficients(alpha_z, beta_z, step_over_tau)
    outputs = []
    for b, s0, s1 in ((b_y, y0, y1), (b_z, z0, z1)):
        # Direct form II transposed initial state chosen so that the filter's first two
        # outputs are the exact s_0 and s_1 (y_0 = b0 u_0 + zi_0,
        # y_1 = b0 u_1 + b1 u_0 - a1 y_0 + zi_1); from k = 2 on the recursion is the
        # step map. Filtering all of u avoids a slice copy of the result.
        zi = np.stack([s0 - b[0] * u0, s1 - b[0] * u1 - b[1] * u0 + a[1] * s0], axis=-1)
        out, _ = lfilter(b, a, u, axis=-1, zi=zi)
        out[..., 0] = s0  # exact start, not start + rounding of b0 u0 - b0 u0
        out[..., 1] = s1
        outputs.append(out)
    return outputs[0], outputs[1]
