"""Cartesian-space DMP: position + unit quaternion (autoencoder paper eqs. 1-8, Ude et al. ICRA 2014).

Position ``p`` (metres), three DoFs of the joint-space DMP:

    tau dz/dt = alpha_z (beta_z (g_p - p) - z) + f_p(x),   tau dp/dt = z        (autoencoder paper eqs. 1-2)

Orientation, unit quaternion ``q`` in (w, x, y, z), ``eta = tau omega``:

    tau deta/dt = alpha_z (beta_z 2 log(g_o * conj(q)) - eta) + f_o(x)        (autoencoder paper eq. 3)
    tau dq/dt   = 1/2 eta * q                                                (autoencoder paper eq. 4)
    tau dx/dt   = -alpha_x x                                                 (autoencoder paper eq. 5)

with ``f_p``, ``f_o`` as in the autoencoder paper eqs. 6-8 and ``D_p = D_o = I``.

Integration. The phase is exact (closed form). The position part uses the
exact first-order-hold discretization of :mod:`._transformation` (as the
joint-space DMP). The orientation part is nonlinear and is integrated on the
sphere with the Lie-group explicit midpoint rule (Munthe-Kaas RK2): with
``h`` the internal step,

    a1 = F(q_k, eta_k, x(t_k));          eta_m = eta_k + h/2 a1;   q_m = exp(h/(4 tau) eta_k) * q_k
    a2 = F(q_m, eta_m, x(t_k + h/2));    eta_{k+1} = eta_k + h a2; q_{k+1} = exp(h/(2 tau) eta_m) * q_k

where ``F = (alpha_z (beta_z 2 log(g_o conj(q)) - eta) + f_o(x)) / tau``.
Quaternions are only ever multiplied by unit quaternions, never added, so
their norm stays 1 to rounding. Second order accurate; each output step
``dt`` is split into ``ceil(dt / (0.01 tau))`` internal steps so that
``h alpha_z / tau <= 0.48`` keeps the scheme well inside its stability region.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinpractice.primitives._basis import basis_centers, basis_widths, forcing_features, forcing_values
from kinpractice.primitives._dmp import DMP, _rollout_core
from kinpractice.primitives._trajectory import CartesianBatchTrajectory, CartesianTrajectory
from kinpractice.primitives._transformation import step_matrices
from kinpractice.primitives._validate import (
    check_gains,
    check_n_basis,
    check_positive,
    check_samples,
    check_times,
    differentiate,
)
from kinpractice.primitives.quaternion import (
    _qlog,
    _qmul,
    angular_velocities as _angular_velocities,
    check_unit_quaternions,
    quaternion_continuous,
)

__all__ = ["CartesianDMP", "CartesianDMPState", "cartesian_rollout_batch", "cartesian_vector_layout"]

# Largest internal orientation step in units of tau (see module docstring).
_MAX_STEP_OVER_TAU = 0.01
# Up to this many members, one Python-float loop per member beats one loop of numpy
# calls on stacked arrays (measured crossover ~10 members on the 2-core dev machine).
_SCALAR_MEMBERS_MAX = 6
# Vector quaternions whose norm is off by more than this are normalized by from_vector;
# closer ones are kept bit for bit so that to_vector/from_vector round-trips exactly.
_RENORMALIZE_ABOVE = 1e-12


@dataclass
class CartesianDMPState:
    """State of a Cartesian DMP between ``step`` calls.

    Attributes
    ----------
    x : float
        Phase, 1 at the start.
    p : ndarray, shape (3,)
        Position, metres.
    z : ndarray, shape (3,)
        Scaled linear velocity ``tau dp/dt``, metres.
    q : ndarray, shape (4,)
        Orientation, unit quaternion (w, x, y, z).
    eta : ndarray, shape (3,)
        Scaled angular velocity ``tau omega``, radians.
    """

    x: float
    p: np.ndarray
    z: np.ndarray
    q: np.ndarray
    eta: np.ndarray


def cartesian_vector_layout(n_basis: int = 25) -> dict[str, slice]:
    """Slices of the throw vector of the autoencoder paper eq. 11 (length ``6 n_basis + 14``, 164 for N = 25).

    ``[w_x, w_y, w_z, w_u1, w_u2, w_u3, p0, q0, g_p, g_o]``: six blocks of
    ``n_basis`` weights, dimension-major (x, y, z position forcing weights,
    then u1, u2, u3 orientation forcing weights), then the start position
    ``p0`` (3, metres), start quaternion ``q0`` (4, w x y z), goal position
    ``g_p`` (3, metres) and goal quaternion ``g_o`` (4, w x y z). tau is not
    in the vector. Keys: ``weights`` (all 6N), ``weights_position``,
    ``weights_orientation``, ``p0``, ``q0``, ``goal_p``, ``goal_o``.
    """
    n = check_n_basis(n_basis)
    o = 6 * n
    return {
        "weights": slice(0, o),
        "weights_position": slice(0, 3 * n),
        "weights_orientation": slice(3 * n, o),
        "p0": slice(o, o + 3),
        "q0": slice(o + 3, o + 7),
        "goal_p": slice(o + 7, o + 10),
        "goal_o": slice(o + 10, o + 14),
    }


def _substeps(dt: float, tau: float) -> int:
    """Internal orientation steps per output step ``dt`` so that ``h / tau <= 0.01``."""
    return max(1, int(math.ceil(dt / (_MAX_STEP_OVER_TAU * tau) - 1e-9)))


def _normalize_decoded(q: np.ndarray, name: str) -> np.ndarray:
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < 1e-9):
        raise ValueError(f"{name} quaternion in the vector has (near) zero norm; cannot normalize it")
    return np.where(np.abs(n - 1.0) > _RENORMALIZE_ABOVE, q / n, q)


def _split_cartesian_vectors(vectors, n_basis: int):
    v = np.asarray(vectors, dtype=float)
    if v.ndim == 1:
        v = v[None]
    layout = cartesian_vector_layout(n_basis)
    size = layout["goal_o"].stop
    if v.ndim != 2 or v.shape[1] != size:
        raise ValueError(
            f"a Cartesian DMP vector with n_basis={n_basis} has {size} values (6*{n_basis} weights + 14 pose "
            f"values), got shape {v.shape}"
        )
    if not np.all(np.isfinite(v)):
        raise ValueError("Cartesian DMP vectors contain NaN or inf values; parameters must be finite")
    b = v.shape[0]
    w = v[:, layout["weights"]].reshape(b, 6, n_basis).transpose(0, 2, 1)
    return (w[:, :, :3], w[:, :, 3:], v[:, layout["p0"]], _normalize_decoded(v[:, layout["q0"]], "start"),
            v[:, layout["goal_p"]], _normalize_decoded(v[:, layout["goal_o"]], "goal"))


def _orientation_accel(q, eta, f, goal_o, alpha_z, beta_z):
    """``tau deta/dt`` of the autoencoder paper eq. 3 for arrays (B, 4), (B, 3), (B, 3), (B, 4)."""
    err = 2.0 * _qlog(_qmul(goal_o, q * np.array([1.0, -1.0, -1.0, -1.0])))
    return alpha_z * (beta_z * err - eta) + f


class _ScalarOps:
    """Python-float math for one member: per-step work is ~200 flops, where numpy's
    per-call overhead would dominate (batches use :func:`_orientation_steps_stacked`)."""

    sqrt = staticmethod(math.sqrt)
    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)

    @staticmethod
    def two_atan2_over(n, w):
        # 2 atan2(n, w) / n with its limit 2 / w at n -> 0 (qlog of Ude et al. eq. 15, doubled).
        if n > 1e-12:
            return 2.0 * math.atan2(n, w) / n
        return 2.0 / w if w > 0 else 0.0

    @staticmethod
    def sin_over(n):
        # sin(n)/n; the two-term series is exact to rounding below 1e-4.
        return math.sin(n) / n if n > 1e-4 else 1.0 - n * n / 6.0


def _orientation_kernel(ops, q, eta, f_full, f_half, g, c_half, c_full, alpha_z, beta_z, n_steps):
    """Lie-group midpoint rule written out per component (see module docstring).

    ``q``, ``g``: 4 floats, ``eta``: 3 floats; ``f_full[k]``, ``f_half[k]``:
    3 components of f_o at step k's start and midpoint. Yields (q, eta) after
    every step.
    """
    gw, gx, gy, gz = g
    qw, qx, qy, qz = q
    ex, ey, ez = eta
    k2 = alpha_z * beta_z

    def accel(qw, qx, qy, qz, ex, ey, ez, f):
        # d = g * conj(q); tau deta/dt = alpha_z (beta_z 2 log(d) - eta) + f_o.
        dw = gw * qw + gx * qx + gy * qy + gz * qz
        dx = -gw * qx + gx * qw - gy * qz + gz * qy
        dy = -gw * qy + gx * qz + gy * qw - gz * qx
        dz = -gw * qz - gx * qy + gy * qx + gz * qw
        s = ops.two_atan2_over(ops.sqrt(dx * dx + dy * dy + dz * dz), dw)
        return (k2 * s * dx - alpha_z * ex + f[0], k2 * s * dy - alpha_z * ey + f[1],
                k2 * s * dz - alpha_z * ez + f[2])

    def rotate(c, vx, vy, vz, qw, qx, qy, qz):
        # exp(c v) * q, the exponential of Ude et al. eq. 16.
        vx, vy, vz = c * vx, c * vy, c * vz
        n = ops.sqrt(vx * vx + vy * vy + vz * vz)
        s = ops.sin_over(n)
        aw, ax, ay, az = ops.cos(n), s * vx, s * vy, s * vz
        return (aw * qw - ax * qx - ay * qy - az * qz, aw * qx + ax * qw + ay * qz - az * qy,
                aw * qy - ax * qz + ay * qw + az * qx, aw * qz + ax * qy - ay * qx + az * qw)

    for k in range(n_steps):
        a1x, a1y, a1z = accel(qw, qx, qy, qz, ex, ey, ez, f_full[k])
        mx, my, mz = ex + c_half * a1x, ey + c_half * a1y, ez + c_half * a1z
        mw_, mx_, my_, mz_ = rotate(0.5 * c_half, ex, ey, ez, qw, qx, qy, qz)
        a2x, a2y, a2z = accel(mw_, mx_, my_, mz_, mx, my, mz, f_half[k])
        qw, qx, qy, qz = rotate(0.5 * c_full, mx, my, mz, qw, qx, qy, qz)
        ex, ey, ez = ex + c_full * a2x, ey + c_full * a2y, ez + c_full * a2z
        yield qw, qx, qy, qz, ex, ey, ez


def _orientation_integrate(q0, eta0, f_full, f_half, goal_o, tau, h, alpha_z, beta_z):
    """Lie-group midpoint rule over ``n`` internal steps for B members.

    q0 (B, 4), eta0 (B, 3), f_full (B, n+1, 3): f_o at the internal grid
    points; f_half (B, n, 3): at the midpoints; goal_o (B, 4); tau (B, 1).
    Returns q (B, n+1, 4), eta (B, n+1, 3). A single member runs on Python
    floats, a batch on stacked arrays; both evaluate the same scheme (results
    agree to rounding).
    """
    b, n1, _ = f_full.shape
    qs = np.empty((b, n1, 4))
    etas = np.empty((b, n1, 3))
    qs[:, 0] = q0
    etas[:, 0] = eta0
    c_half = h / (2.0 * tau[:, 0])
    c_full = h / tau[:, 0]
    if b <= _SCALAR_MEMBERS_MAX:
        for i in range(b):
            out = list(_orientation_kernel(_ScalarOps, q0[i].tolist(), eta0[i].tolist(), f_full[i].tolist(),
                                           f_half[i].tolist(), goal_o[i].tolist(), float(c_half[i]),
                                           float(c_full[i]), alpha_z, beta_z, n1 - 1))
            if out:
                arr = np.array(out)
                qs[i, 1:] = arr[:, :4]
                etas[i, 1:] = arr[:, 4:]
        return qs, etas
    _orientation_steps_stacked(qs, etas, f_full, f_half, goal_o, c_half[:, None], c_full[:, None], alpha_z, beta_z)
    return qs, etas


# Hamilton product as a bilinear map: (p outer q).reshape(16) @ _QMUL_TABLE = p * q.
_QMUL_TABLE = np.zeros((4, 4, 4))
for _j in range(4):
    for _k in range(4):
        _QMUL_TABLE[_j, _k] = _qmul(np.eye(4)[_j], np.eye(4)[_k])
_QMUL_TABLE = _QMUL_TABLE.reshape(16, 4)


def _left_conj_matrices(g: np.ndarray) -> np.ndarray:
    """(B, 4, 4) matrices M with ``M @ q = g * conj(q)``."""
    gw, gx, gy, gz = g[:, 0], g[:, 1], g[:, 2], g[:, 3]
    left = np.stack([
        np.stack([gw, -gx, -gy, -gz], -1),
        np.stack([gx, gw, -gz, gy], -1),
        np.stack([gy, gz, gw, -gx], -1),
        np.stack([gz, -gy, gx, gw], -1),
    ], axis=1)
    return left * np.array([1.0, -1.0, -1.0, -1.0])


def _orientation_steps_stacked(qs, etas, f_full, f_half, goal_o, c_half, c_full, alpha_z, beta_z):
    """The midpoint rule of :func:`_orientation_kernel` on stacked (B, 4) / (B, 3) arrays.

    Fills ``qs[:, 1:]`` and ``etas[:, 1:]`` from ``qs[:, 0]``, ``etas[:, 0]``;
    about 50 numpy calls per step whatever B is.
    """
    m_goal = _left_conj_matrices(goal_o)
    k2 = alpha_z * beta_z
    b = qs.shape[0]

    def accel(q, eta, f):
        d = np.matmul(m_goal, q[:, :, None])[:, :, 0]
        v = d[:, 1:]
        n = np.sqrt(np.einsum("bi,bi->b", v, v))
        s = np.divide(2.0 * np.arctan2(n, d[:, 0]), n, out=np.zeros(b), where=n > 0)
        return (k2 * s)[:, None] * v - alpha_z * eta + f

    def rotate(c, v, q):
        v = c * v
        n = np.sqrt(np.einsum("bi,bi->b", v, v))
        s = np.divide(np.sin(n), n, out=np.ones(b), where=n > 0)
        e = np.concatenate([np.cos(n)[:, None], s[:, None] * v], axis=1)
        return (e[:, :, None] * q[:, None, :]).reshape(b, 16) @ _QMUL_TABLE

    q = qs[:, 0]
    eta = etas[:, 0]
    half = 0.5 * c_half
    half_full = 0.5 * c_full
    for k in range(qs.shape[1] - 1):
        a1 = accel(q, eta, f_full[:, k])
        eta_m = eta + c_half * a1
        q_m = rotate(half, eta, q)
        a2 = accel(q_m, eta_m, f_half[:, k])
        q = rotate(half_full, eta_m, q)
        eta = eta + c_full * a2
        qs[:, k + 1] = q
        etas[:, k + 1] = eta


def _cartesian_core(w_p, w_o, p0, q0, goal_p, goal_o, tau, dt, duration, alpha_z, beta_z, alpha_x):
    """Batch rollout from rest; all arrays with a leading batch axis B, tau (B,)."""
    b, n_basis, _ = w_p.shape
    t, p, pd, pdd = _rollout_core(w_p, p0, goal_p, tau, dt, duration, alpha_z, beta_z, alpha_x)
    n_out = t.shape[0] - 1
    centers = basis_centers(n_basis, alpha_x)
    widths = basis_widths(n_basis, alpha_x)
    qs = np.empty((b, n_out + 1, 4))
    etas = np.empty((b, n_out + 1, 3))
    f_out = np.empty((b, n_out + 1, 3))
    # Each member's internal step count follows its own tau (as in a single rollout, so
    # single and batch agree); members with equal counts are integrated together.
    n_sub_b = np.array([_substeps(dt, float(tb)) for tb in tau])
    for n_sub in np.unique(n_sub_b):
        idx = np.flatnonzero(n_sub_b == n_sub)
        h = dt / n_sub
        s = np.arange(n_out * n_sub + 1) * h
        tau_g = tau[idx, None]
        x_full = np.exp(-alpha_x * s[None, :] / tau_g)
        x_half = np.exp(-alpha_x * (s[:-1] + 0.5 * h)[None, :] / tau_g)
        f_full = forcing_values(x_full, w_o[idx], centers, widths).transpose(0, 2, 1)
        f_half = forcing_values(x_half, w_o[idx], centers, widths).transpose(0, 2, 1)
        q_g, eta_g = _orientation_integrate(q0[idx], np.zeros((idx.size, 3)), f_full, f_half, goal_o[idx], tau_g, h,
                                            alpha_z, beta_z)
        qs[idx] = q_g[:, ::n_sub]
        etas[idx] = eta_g[:, ::n_sub]
        f_out[idx] = f_full[:, ::n_sub]
    acc = _orientation_accel(qs.reshape(-1, 4), etas.reshape(-1, 3), f_out.reshape(-1, 3),
                             np.repeat(goal_o, n_out + 1, axis=0), alpha_z, beta_z).reshape(b, n_out + 1, 3)
    tau3 = tau[:, None, None]
    return t, p, qs, pd, etas / tau3, pdd, acc / tau3**2


def cartesian_rollout_batch(vectors, *, tau, n_basis: int = 25, dt: float = 0.01, duration: float | None = None,
                            alpha_z: float = 48.0, beta_z: float | None = None,
                            alpha_x: float = 2.0) -> CartesianBatchTrajectory:
    """Roll out B Cartesian DMPs given as throw vectors (:func:`cartesian_vector_layout`).

    Parameters
    ----------
    vectors : array_like, shape (B, 6 n_basis + 14)
        Throw vectors; non-unit quaternion parts are normalized as in
        :meth:`CartesianDMP.from_vector`.
    tau : float or array_like, shape (B,)
        Temporal scaling per member, seconds.
    n_basis, dt, duration, alpha_z, beta_z, alpha_x
        As in :meth:`CartesianDMP.rollout`; duration defaults to the largest tau.
    """
    az, bz, ax = check_gains(alpha_z, beta_z, alpha_x)
    n_basis = check_n_basis(n_basis)
    w_p, w_o, p0, q0, gp, go = _split_cartesian_vectors(vectors, n_basis)
    b = w_p.shape[0]
    tau = np.asarray(tau, dtype=float)
    tau = np.broadcast_to(tau, (b,)).copy() if tau.ndim == 0 or tau.shape == (b,) else tau
    if tau.shape != (b,) or not np.all(np.isfinite(tau)) or np.any(tau <= 0):
        raise ValueError(f"tau must be a positive number of seconds, scalar or shape ({b},), got {np.shape(tau)}")
    dt = check_positive(dt, "dt")
    duration = float(tau.max()) if duration is None else check_positive(duration, "duration")
    return CartesianBatchTrajectory(*_cartesian_core(w_p, w_o, p0, q0, gp, go, tau, dt, duration, az, bz, ax))


class CartesianDMP:
    """Cartesian DMP (autoencoder paper eqs. 1-8): position DMP plus unit-quaternion orientation DMP.

    Build with :meth:`fit` or :meth:`from_vector`; run with :meth:`rollout`,
    :meth:`rollout_batch` or :meth:`step`.

    Parameters
    ----------
    weights_p, weights_o : array_like, shape (n_basis, 3)
        Position and orientation forcing weights.
    p0, goal_p : array_like, shape (3,)
        Start and goal position, metres.
    q0, goal_o : array_like, shape (4,)
        Start and goal orientation, unit quaternions (w, x, y, z).
    tau : float
        Temporal scaling, seconds.
    alpha_z, beta_z, alpha_x : float
        Gains (48, alpha_z / 4, 2 by default), shared by position and orientation.

    Attributes
    ----------
    As the parameters, plus ``n_basis``, ``centers``, ``widths``.
    """

    def __init__(self, weights_p, weights_o, p0, q0, goal_p, goal_o, tau: float, alpha_z: float = 48.0,
                 beta_z: float | None = None, alpha_x: float = 2.0):
        self.alpha_z, self.beta_z, self.alpha_x = check_gains(alpha_z, beta_z, alpha_x)
        wp = np.array(weights_p, dtype=float)
        wo = np.array(weights_o, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != 3 or wo.shape != wp.shape:
            raise ValueError(f"weights_p and weights_o must both have shape (n_basis, 3), got {wp.shape}, {wo.shape}")
        if not (np.all(np.isfinite(wp)) and np.all(np.isfinite(wo))):
            raise ValueError("weights contain NaN or inf values")
        self.n_basis = check_n_basis(wp.shape[0])
        self.weights_p = wp
        self.weights_o = wo
        self.p0 = self._position(p0, "p0")
        self.goal_p = self._position(goal_p, "goal_p")
        self.q0 = self._quaternion(q0, "q0")
        self.goal_o = self._quaternion(goal_o, "goal_o")
        self.tau = check_positive(tau, "tau")
        self.centers = basis_centers(self.n_basis, self.alpha_x)
        self.widths = basis_widths(self.n_basis, self.alpha_x)

    @staticmethod
    def _position(v, name: str) -> np.ndarray:
        a = np.array(v, dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be a finite position (3,) in metres, got shape {a.shape}")
        return a

    @staticmethod
    def _quaternion(v, name: str) -> np.ndarray:
        a = np.array(v, dtype=float)
        if a.shape != (4,):
            raise ValueError(f"{name} must be a quaternion (w, x, y, z) of shape (4,), got shape {a.shape}")
        a = check_unit_quaternions(a, name)
        # Within the 1e-6 acceptance, scale to unit so rollouts keep norm 1 to rounding;
        # (near-)unit input is kept bit for bit, which keeps vector round trips exact.
        n = float(np.linalg.norm(a))
        return a / n if abs(n - 1.0) > _RENORMALIZE_ABOVE else a.copy()

    def __repr__(self) -> str:
        return f"CartesianDMP(n_basis={self.n_basis}, tau={self.tau:g} s)"

    @property
    def position_dmp(self) -> DMP:
        """The position part as a 3-DoF joint-space :class:`DMP` (a copy)."""
        return DMP(self.weights_p, self.p0, self.goal_p, self.tau, self.alpha_z, self.beta_z, self.alpha_x)

    # ------------------------------------------------------------------ imitation
    @classmethod
    def fit(cls, t, positions, quaternions, n_basis: int = 25, velocities=None, accelerations=None,
            angular_velocities=None, angular_accelerations=None, alpha_z: float = 48.0,
            beta_z: float | None = None, alpha_x: float = 2.0) -> "CartesianDMP":
        """Imitate a Cartesian demonstration (autoencoder paper section 2.1; Ude et al. 2014).

        ``tau = t[-1] - t[0]``, ``g_p = p[-1]``, ``g_o = q[-1]``. Position
        weights as in :meth:`DMP.fit`; orientation weights by least squares on

            f_o_target_j = tau^2 domega_j - alpha_z (beta_z 2 log(g_o * conj(q_j)) - tau omega_j).

        The quaternion sequence is first made continuous (``q_j -> -q_j`` when
        ``q_j . q_{j-1} < 0``) and oriented so that ``q_0`` has ``w >= 0``, so a
        sequence with arbitrary sign flips gives the same DMP. Samples whose
        norm is off 1 by more than 1e-6 are rejected; the rest are normalized.
        ``omega`` defaults to :func:`~kinpractice.primitives.quaternion.angular_velocities`
        (second order on the sphere), ``domega`` to ``numpy.gradient(edge_order=2)``.

        Parameters
        ----------
        t : array_like, shape (T,)
            Strictly increasing times, seconds.
        positions : array_like, shape (T, 3)
            Metres.
        quaternions : array_like, shape (T, 4)
            Unit quaternions (w, x, y, z).
        n_basis : int
            Basis functions per dimension (25 for throwing in the autoencoder paper).
        velocities, accelerations : array_like, shape (T, 3), optional
            Linear, m/s and m/s^2.
        angular_velocities, angular_accelerations : array_like, shape (T, 3), optional
            World frame, rad/s and rad/s^2.
        """
        t = check_times(t)
        n = t.shape[0]
        positions = check_samples(positions, n, "positions", 3)
        q = np.asarray(quaternions, dtype=float)
        if q.shape != (n, 4):
            raise ValueError(f"quaternions must have shape ({n}, 4) (w, x, y, z per sample of t), got {q.shape}")
        q = check_unit_quaternions(q, "quaternions")
        q = quaternion_continuous(q / np.linalg.norm(q, axis=-1, keepdims=True))
        if q[0, 0] < 0:
            q = -q
        n_basis = check_n_basis(n_basis)
        az, bz, ax = check_gains(alpha_z, beta_z, alpha_x)
        pos = DMP.fit(t, positions, n_basis, velocities, accelerations, az, bz, ax)
        omega = _angular_velocities(t, q) if angular_velocities is None else check_samples(
            angular_velocities, n, "angular_velocities", 3)
        domega = differentiate(omega, t) if angular_accelerations is None else check_samples(
            angular_accelerations, n, "angular_accelerations", 3)
        tau = pos.tau
        goal_o = q[-1].copy()
        err = 2.0 * _qlog(_qmul(np.broadcast_to(goal_o, q.shape), q * np.array([1.0, -1.0, -1.0, -1.0])))
        f_target = tau**2 * domega - az * (bz * err - tau * omega)
        x = np.exp(-ax * (t - t[0]) / tau)
        feats = forcing_features(x, pos.centers, pos.widths)
        w_o, *_ = np.linalg.lstsq(feats, f_target, rcond=None)
        return cls(pos.weights, w_o, pos.y0, q[0], pos.goal, goal_o, tau, az, bz, ax)

    # ------------------------------------------------------------------ vector form
    @staticmethod
    def vector_layout(n_basis: int = 25) -> dict[str, slice]:
        """Slices of the throw vector; see :func:`cartesian_vector_layout`."""
        return cartesian_vector_layout(n_basis)

    def to_vector(self) -> np.ndarray:
        """The autoencoder paper eq. 11 throw vector ``[w_x, w_y, w_z, w_u1, w_u2, w_u3, p0, q0, g_p, g_o]``.

        Length ``6 n_basis + 14`` (164 for N = 25); see :func:`cartesian_vector_layout`.
        tau stays an attribute and is passed to :meth:`from_vector`.
        """
        w = np.concatenate([self.weights_p, self.weights_o], axis=1)
        return np.concatenate([w.T.reshape(-1), self.p0, self.q0, self.goal_p, self.goal_o])

    @classmethod
    def from_vector(cls, vector, tau: float, n_basis: int = 25, **constants) -> "CartesianDMP":
        """Inverse of :meth:`to_vector` (exact round trip).

        Quaternion parts whose norm differs from 1 by more than 1e-12 (e.g.
        decoded by a neural network) are normalized; a (near) zero quaternion
        raises ValueError. ``constants``: ``alpha_z``, ``beta_z``, ``alpha_x``.
        """
        v = np.asarray(vector, dtype=float)
        if v.ndim != 1:
            raise ValueError(f"vector must be 1-D, got shape {v.shape}")
        w_p, w_o, p0, q0, gp, go = _split_cartesian_vectors(v, check_n_basis(n_basis))
        return cls(w_p[0], w_o[0], p0[0], q0[0], gp[0], go[0], tau, **constants)

    # ------------------------------------------------------------------ execution
    def _goal_o(self, goal_o) -> np.ndarray:
        if goal_o is None:
            return self.goal_o
        g = self._quaternion(goal_o, "goal_o")
        # q and -q are the same orientation, but 2 log(g conj(q)) takes the path the
        # sign implies; keeping a new goal in the demonstrated goal's hemisphere keeps
        # the demonstrated direction of rotation.
        return -g if float(g @ self.goal_o) < 0 else g

    def _q0(self, q0) -> np.ndarray:
        if q0 is None:
            return self.q0
        q = self._quaternion(q0, "q0")
        # Same reasoning as for the goal: keep the start in the fitted start's hemisphere.
        return -q if float(q @ self.q0) < 0 else q

    def rollout(self, dt: float = 0.01, duration: float | None = None, p0=None, q0=None, goal_p=None, goal_o=None,
                tau: float | None = None) -> CartesianTrajectory:
        """Open-loop rollout from rest (integrators: module docstring).

        Parameters
        ----------
        dt : float
            Output sample step, seconds.
        duration : float, optional
            Seconds (default tau).
        p0, q0, goal_p, goal_o : array_like, optional
            Override start and goal pose (metres; unit quaternions w x y z). A
            new ``q0`` / ``goal_o`` is sign-flipped into the hemisphere of the
            fitted one (same orientation; keeps the demonstrated direction of rotation).
        tau : float, optional
            Override the temporal scaling, seconds.
        """
        dt = check_positive(dt, "dt")
        tau = self.tau if tau is None else check_positive(tau, "tau")
        duration = tau if duration is None else check_positive(duration, "duration")
        p0 = self.p0 if p0 is None else self._position(p0, "p0")
        q0 = self._q0(q0)
        goal_p = self.goal_p if goal_p is None else self._position(goal_p, "goal_p")
        goal_o = self._goal_o(goal_o)
        out = _cartesian_core(self.weights_p[None], self.weights_o[None], p0[None], q0[None], goal_p[None],
                              goal_o[None], np.array([tau]), dt, duration, self.alpha_z, self.beta_z, self.alpha_x)
        t, rest = out[0], out[1:]
        return CartesianTrajectory(t, *(a[0] for a in rest))

    def rollout_batch(self, vectors, dt: float = 0.01, duration: float | None = None,
                      tau=None) -> CartesianBatchTrajectory:
        """:func:`cartesian_rollout_batch` with this DMP's n_basis, gains and (default) tau."""
        return cartesian_rollout_batch(vectors, tau=self.tau if tau is None else tau, n_basis=self.n_basis, dt=dt,
                                       duration=duration, alpha_z=self.alpha_z, beta_z=self.beta_z,
                                       alpha_x=self.alpha_x)

    def initial_state(self, p0=None, q0=None) -> CartesianDMPState:
        """At rest at the start pose with phase 1."""
        p0 = self.p0 if p0 is None else self._position(p0, "p0")
        q0 = self._q0(q0)
        return CartesianDMPState(1.0, p0.copy(), np.zeros(3), q0.copy(), np.zeros(3))

    def step(self, state: CartesianDMPState, dt: float, goal_p=None, goal_o=None,
             tau: float | None = None) -> CartesianDMPState:
        """Advance ``state`` by ``dt`` seconds with the rollout's integrators; goal and tau may change per call."""
        dt = check_positive(dt, "dt")
        tau = self.tau if tau is None else check_positive(tau, "tau")
        goal_p = self.goal_p if goal_p is None else self._position(goal_p, "goal_p")
        goal_o = self._goal_o(goal_o)
        p = self._position(state.p, "state.p")
        z = self._position(state.z, "state.z")
        q = self._quaternion(state.q, "state.q")
        eta = self._position(state.eta, "state.eta")
        x0 = float(state.x)
        if not np.isfinite(x0) or x0 < 0:
            raise ValueError(f"state.x (phase) must be finite and >= 0, got {state.x!r}")
        x1 = x0 * math.exp(-self.alpha_x * dt / tau)
        fp = forcing_features(np.array([x0, x1]), self.centers, self.widths) @ self.weights_p
        k = self.alpha_z * self.beta_z
        phi, g0, g1 = step_matrices(self.alpha_z, self.beta_z, dt / tau)
        u0 = fp[0] + k * goal_p
        u1 = fp[1] + k * goal_p
        p_new = phi[0, 0] * p + phi[0, 1] * z + g0[0] * u0 + g1[0] * u1
        z_new = phi[1, 0] * p + phi[1, 1] * z + g0[1] * u0 + g1[1] * u1
        n_sub = _substeps(dt, tau)
        h = dt / n_sub
        decay = -self.alpha_x * h / tau
        x_full = x0 * np.exp(decay * np.arange(n_sub + 1))
        x_half = x0 * np.exp(decay * (np.arange(n_sub) + 0.5))
        f_full = forcing_features(x_full, self.centers, self.widths) @ self.weights_o
        f_half = forcing_features(x_half, self.centers, self.widths) @ self.weights_o
        qs, etas = _orientation_integrate(q[None], eta[None], f_full[None], f_half[None], goal_o[None],
                                          np.array([[tau]]), h, self.alpha_z, self.beta_z)
        return CartesianDMPState(float(x1), p_new, z_new, qs[0, -1], etas[0, -1])
