"""Unit quaternion helpers in (w, x, y, z) order, vectorized over leading dimensions.

Every function takes arrays whose last axis holds the quaternion (4 values,
``w`` first) or the 3-vector, and broadcasts over any leading axes. The
library keeps (w, x, y, z) -- the order of Ude et al. (ICRA 2014) and of
the autoencoder paper -- everywhere; pybullet and scipy use (x, y, z, w), so convert only at
those boundaries with :func:`xyzw_from_wxyz` / :func:`wxyz_from_xyzw`.

Logarithm and exponential follow Ude, Nemec, Petric, Morimoto, "Orientation
in Cartesian space dynamic movement primitives", ICRA 2014, eqs. (15)-(16):

    log(q) = arccos(w) * u / ||u||   for u = (x, y, z) != 0, else 0
    exp(r) = (cos ||r||, sin ||r|| * r / ||r||)   for r != 0, else (1, 0, 0, 0)

so ``2 log(q)`` is the rotation vector (axis times angle, radians) of ``q``
and ``exp(r / 2)`` is the quaternion of the rotation vector ``r``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "xyzw_from_wxyz",
    "wxyz_from_xyzw",
    "qmul",
    "qconj",
    "qinv",
    "qnormalize",
    "qlog",
    "qexp",
    "qrotate",
    "qangle",
    "qslerp",
    "quaternion_continuous",
    "angular_velocities",
    "check_unit_quaternions",
    "quaternion_from_matrix",
    "matrix_from_quaternion",
    "quaternion_from_rotvec",
    "rotvec_from_quaternion",
    "matrices_from_wxyz",
    "wxyz_from_matrices",
    "UNIT_NORM_TOLERANCE",
]

#: A quaternion whose norm differs from 1 by more than this is "not unit" for the validators.
UNIT_NORM_TOLERANCE = 1e-6

# Below this vector-part norm the series limits of log/exp are used: sin(n)/n and
# atan2(n, w)/n are then equal to their limits to machine precision.
_SMALL = 1e-12


def _as_quat(q, name: str = "q") -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise ValueError(f"{name} must have 4 values (w, x, y, z) on its last axis, got shape {q.shape}")
    return q


def _as_vec3(v, name: str = "v") -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.ndim == 0 or v.shape[-1] != 3:
        raise ValueError(f"{name} must have 3 values on its last axis, got shape {v.shape}")
    return v


def xyzw_from_wxyz(q) -> np.ndarray:
    """Reorder (w, x, y, z) -> (x, y, z, w) (pybullet / scipy order); leading dims kept."""
    q = _as_quat(q)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def wxyz_from_xyzw(q) -> np.ndarray:
    """Reorder (x, y, z, w) (pybullet / scipy order) -> (w, x, y, z); leading dims kept."""
    q = _as_quat(q)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def _qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    pw, px, py, pz = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def qmul(p, q) -> np.ndarray:
    """Hamilton product ``p * q`` (w, x, y, z), broadcast over leading dims.

    ``(p_w q_w - p_v . q_v,  p_w q_v + q_w p_v + p_v x q_v)``; the rotation of
    ``p * q`` applies ``q`` first, then ``p``.
    """
    return _qmul(_as_quat(p, "p"), _as_quat(q, "q"))


def qconj(q) -> np.ndarray:
    """Conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion."""
    q = _as_quat(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def qinv(q) -> np.ndarray:
    """Inverse ``conj(q) / ||q||^2`` (equals :func:`qconj` for unit quaternions)."""
    q = _as_quat(q)
    return qconj(q) / np.sum(q * q, axis=-1, keepdims=True)


def qnormalize(q) -> np.ndarray:
    """Scale to unit norm; raises ValueError for a (near) zero or non-finite quaternion."""
    q = _as_quat(q)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(q)) or np.any(n < 1e-12):
        raise ValueError("cannot normalize a quaternion that is zero or not finite")
    return q / n


def _qlog(q: np.ndarray) -> np.ndarray:
    w = q[..., 0]
    u = q[..., 1:]
    n = np.sqrt(np.einsum("...i,...i->...", u, u))
    small = n < _SMALL
    safe_n = np.where(small, 1.0, n)
    # Limit of atan2(n, w)/n as n -> 0 is 1/w for w > 0; for w < 0 (a 2 pi rotation)
    # the axis is undefined and 0 is returned, matching the "u = 0 -> 0" case of eq. 15.
    factor = np.arctan2(n, w) / safe_n
    if np.any(small):
        factor = np.where(small, np.where(w > 0, 1.0 / np.where(w > 0, w, 1.0), 0.0), factor)
    return u * factor[..., None]


def qlog(q) -> np.ndarray:
    """Logarithm of a unit quaternion, a 3-vector (Ude et al. 2014, eq. 15).

    ``log(q) = arccos(w) u/||u||`` with ``u`` the vector part, ``0`` for
    ``u = 0``. Computed as ``atan2(||u||, w) u/||u||`` which equals the
    arccos form for unit ``q`` but stays accurate near the identity.
    ``2 log(q)`` is the rotation vector in radians. ``q`` and ``-q`` give
    different logs (angles ``theta`` and ``2 pi - theta``): the caller
    chooses the hemisphere (e.g. with :func:`quaternion_continuous`).
    """
    return _qlog(_as_quat(q))


def _qexp(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))
    # np.sinc(x) = sin(pi x)/(pi x), so sinc(n/pi) = sin(n)/n with the correct limit 1 at 0.
    s = np.sinc(n / np.pi)
    return np.concatenate([np.cos(n)[..., None], v * s[..., None]], axis=-1)


def qexp(v) -> np.ndarray:
    """Exponential of a 3-vector, a unit quaternion (Ude et al. 2014, eq. 16).

    ``exp(r) = (cos||r||, sin||r|| r/||r||)``, ``(1, 0, 0, 0)`` for ``r = 0``;
    ``exp(r/2)`` rotates by ``||r||`` radians about ``r/||r||``.
    """
    return _qexp(_as_vec3(v))


def qrotate(q, v) -> np.ndarray:
    """Rotate 3-vectors ``v`` by unit quaternions ``q``: the vector part of ``q (0, v) conj(q)``."""
    q = _as_quat(q)
    v = _as_vec3(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def qangle(p, q) -> np.ndarray:
    """Rotation angle (radians, in [0, pi]) between orientations ``p`` and ``q``.

    ``2 * ||log(p * conj(q))||`` with the sign of ``p * conj(q)`` chosen so that
    ``q`` and ``-q`` (the same orientation) give the same angle.
    """
    d = qmul(_as_quat(p, "p"), qconj(q))
    n = np.linalg.norm(d[..., 1:], axis=-1)
    return 2.0 * np.arctan2(n, np.abs(d[..., 0]))


def qslerp(p, q, s) -> np.ndarray:
    """Spherical linear interpolation ``exp(s log(q conj(p))) p`` along the shorter arc.

    ``s`` in [0, 1] broadcasts against the leading dims; ``s = 0`` gives ``p``,
    ``s = 1`` gives ``q`` (or ``-q``, the same orientation).
    """
    p = _as_quat(p, "p")
    q = _as_quat(q, "q")
    d = qmul(q, qconj(p))
    d = np.where(d[..., :1] < 0.0, -d, d)
    s = np.asarray(s, dtype=float)[..., None]
    return qmul(qexp(s * qlog(d)), p)


def quaternion_continuous(quaternions) -> np.ndarray:
    """Flip signs along axis -2 so neighbours lie in the same hemisphere.

    ``q_j <- -q_j`` whenever ``q_j . q_{j-1} < 0`` (after the earlier flips),
    so a sequence of shape (..., T, 4) describes a continuous path on the
    sphere; ``q`` and ``-q`` are the same orientation, so nothing physical
    changes. The first sample keeps its sign.
    """
    q = _as_quat(quaternions, "quaternions")
    if q.ndim < 2:
        raise ValueError(f"quaternions must have shape (..., T, 4), got {q.shape}")
    dots = np.sum(q[..., 1:, :] * q[..., :-1, :], axis=-1)
    # A flip at step j flips every later comparison, so the sign of sample j is the
    # parity of the number of negative dot products up to j.
    flips = np.cumsum(dots < 0.0, axis=-1) % 2
    sign = np.concatenate([np.ones(q.shape[:-2] + (1,)), 1.0 - 2.0 * flips], axis=-1)
    return q * sign[..., None]


def angular_velocities(t, quaternions) -> np.ndarray:
    """World-frame angular velocities (rad/s) of a quaternion sequence, shape (T, 3).

    With ``dq/dt = 1/2 omega * q`` (Ude et al. 2014, eq. 13) the local
    coordinates ``theta_j(s) = 2 log(q(t_j + s) * conj(q_j))`` satisfy
    ``theta_j(s) = s omega_j + s^2/2 domega_j + O(s^3)``. So ``omega_j`` is the
    derivative at 0 of the rotation vectors to two neighbours at signed time
    offsets ``h1, h2`` (centred in the interior, one-sided at the ends):

        omega_j = (h2^2 theta(h1) - h1^2 theta(h2)) / (h1 h2 (h2 - h1)),

    second-order accurate on non-uniform grids, the analogue of
    ``numpy.gradient(edge_order=2)`` on the sphere. The sequence is made
    continuous first (:func:`quaternion_continuous`), so sign flips are harmless.

    Parameters
    ----------
    t : array_like, shape (T,)
        Strictly increasing times, seconds, T >= 3.
    quaternions : array_like, shape (T, 4)
        Unit quaternions (w, x, y, z).
    """
    t = np.asarray(t, dtype=float)
    q = quaternion_continuous(_as_quat(quaternions, "quaternions"))
    if t.ndim != 1 or q.ndim != 2 or q.shape[0] != t.shape[0] or t.shape[0] < 3:
        raise ValueError(f"need t (T,) and quaternions (T, 4) with T >= 3, got {t.shape} and {q.shape}")
    n = t.shape[0]
    j = np.arange(n)
    i1 = np.where(j == 0, 1, np.where(j == n - 1, n - 2, j + 1))
    i2 = np.where(j == 0, 2, np.where(j == n - 1, n - 3, j - 1))
    qc = _qconj_fast(q)
    th1 = 2.0 * _qlog(_qmul(q[i1], qc))
    th2 = 2.0 * _qlog(_qmul(q[i2], qc))
    h1 = (t[i1] - t)[:, None]
    h2 = (t[i2] - t)[:, None]
    return (h2**2 * th1 - h1**2 * th2) / (h1 * h2 * (h2 - h1))


def _qconj_fast(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def check_unit_quaternions(q, name: str = "quaternion", tolerance: float = UNIT_NORM_TOLERANCE) -> np.ndarray:
    """Return ``q`` as a float array after checking shape, finiteness and unit norm.

    Raises ValueError saying which sample is off when ``| ||q|| - 1 | > tolerance``.
    """
    q = _as_quat(q, name)
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{name} contains NaN or inf values")
    err = np.abs(np.linalg.norm(q, axis=-1) - 1.0)
    if np.any(err > tolerance):
        idx = np.unravel_index(int(np.argmax(err)), err.shape) if err.ndim else ()
        raise ValueError(
            f"{name} must be unit quaternions (w, x, y, z) with norm 1 +- {tolerance:g}; "
            f"sample {tuple(int(i) for i in idx)} has norm {float(np.linalg.norm(q[idx])):.9g}"
        )
    return q


def quaternion_from_matrix(matrix) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) in (w, x, y, z), w >= 0."""
    m = np.asarray(matrix, dtype=float)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"matrix must have shape (..., 3, 3), got {m.shape}")
    lead = m.shape[:-2]
    q = wxyz_from_xyzw(Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat())
    q = np.where(q[..., :1] < 0.0, -q, q)
    return q.reshape(lead + (4,))


def matrix_from_quaternion(q) -> np.ndarray:
    """Unit quaternions (..., 4) in (w, x, y, z) -> rotation matrices (..., 3, 3)."""
    q = _as_quat(q)
    lead = q.shape[:-1]
    return Rotation.from_quat(xyzw_from_wxyz(q).reshape(-1, 4)).as_matrix().reshape(lead + (3, 3))


def quaternion_from_rotvec(rotvec) -> np.ndarray:
    """Rotation vectors (axis * angle, radians) -> unit quaternions ``exp(r / 2)``."""
    return qexp(0.5 * _as_vec3(rotvec, "rotvec"))


def rotvec_from_quaternion(q) -> np.ndarray:
    """Unit quaternions -> rotation vectors ``2 log(q)`` (radians); angle in [0, 2 pi)."""
    return 2.0 * qlog(q)

# ---------------------------------------------------------------------------- rotation kernel
# Pure numpy, no validation beyond shapes: scipy's ``Rotation`` costs 30-60 us per call in
# validation and object construction, too much for per-step and per-sample conversions
# (a throw converts its whole path a few times, pouring a constraint frame per step). They
# agree with ``quaternion_from_matrix`` / ``matrix_from_quaternion`` to rounding (tested
# against scipy in tests/test_quaternion.py).


def matrices_from_wxyz(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in (w, x, y, z).

    ``R = I + 2 w [u]x + 2 [u]x^2`` written out (u = (x, y, z)); the quaternion
    is normalised first, as scipy does.
    """
    q = np.asarray(q, dtype=float)
    q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1.0 - 2.0 * (yy + zz)
    m[..., 0, 1] = 2.0 * (xy - wz)
    m[..., 0, 2] = 2.0 * (xz + wy)
    m[..., 1, 0] = 2.0 * (xy + wz)
    m[..., 1, 1] = 1.0 - 2.0 * (xx + zz)
    m[..., 1, 2] = 2.0 * (yz - wx)
    m[..., 2, 0] = 2.0 * (xz - wy)
    m[..., 2, 1] = 2.0 * (yz + wx)
    m[..., 2, 2] = 1.0 - 2.0 * (xx + yy)
    return m


def wxyz_from_matrices(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4), (w, x, y, z) with w >= 0, of rotation matrices (..., 3, 3).

    Shepperd's method (J. Guidance and Control 1(3), 1978): of the four
    expressions for 4 w^2, 4 x^2, 4 y^2, 4 z^2 (trace and diagonal) the largest is
    used to divide, so no branch loses precision.
    """
    m = np.asarray(m, dtype=float)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must have shape (..., 3, 3), got {m.shape}")
    lead = m.shape[:-2]
    m = m.reshape(-1, 3, 3)
    n = m.shape[0]
    d0, d1, d2 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    cand = np.stack([d0 + d1 + d2, d0, d1, d2], axis=1)
    k = cand.argmax(axis=1)
    q = np.empty((n, 4))
    # Branch w (trace largest): 4 w^2 = 1 + trace.
    s = k == 0
    if s.any():
        t = 1.0 + cand[s, 0]
        q[s, 0] = t
        q[s, 1] = m[s, 2, 1] - m[s, 1, 2]
        q[s, 2] = m[s, 0, 2] - m[s, 2, 0]
        q[s, 3] = m[s, 1, 0] - m[s, 0, 1]
    for axis in (1, 2, 3):
        s = k == axis
        if not s.any():
            continue
        i = axis - 1
        j, l = (i + 1) % 3, (i + 2) % 3
        mm = m[s]
        q[s, axis] = 1.0 + 2.0 * mm[:, i, i] - cand[s, 0]  # 4 u_i^2 = 1 + 2 m_ii - trace
        q[s, 0] = mm[:, l, j] - mm[:, j, l]
        q[s, 1 + j] = mm[:, j, i] + mm[:, i, j]
        q[s, 1 + l] = mm[:, l, i] + mm[:, i, l]
    q /= np.sqrt(np.einsum("ij,ij->i", q, q))[:, None]
    return np.where(q[:, :1] < 0.0, -q, q).reshape(lead + (4,))
