"""Batched rotation conversions of a throw in plain numpy (w, x, y, z quaternions).

The library's :mod:`kinpractice.primitives.quaternion` converts through
``scipy.spatial.transform.Rotation``, which costs 30-60 us per call in
validation and object construction; a throw converts its whole path a few
times, so these do the same mathematics directly. They agree with the scipy
versions to rounding (1e-15; tested in ``tests/test_throwing_fast_paths.py``).
"""

from __future__ import annotations

import numpy as np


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
    """Unit quaternions (n, 4), (w, x, y, z) with w >= 0, of rotation matrices (n, 3, 3).

    Shepperd's method (J. Guidance and Control 1(3), 1978): of the four
    expressions for 4 w^2, 4 x^2, 4 y^2, 4 z^2 (trace and diagonal) the largest is
    used to divide, so no branch loses precision.
    """
    m = np.asarray(m, dtype=float)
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
    return np.where(q[:, :1] < 0.0, -q, q)


def yxz_angles_from_matrices(rel: np.ndarray) -> np.ndarray:
    """Intrinsic Y-X-Z Euler angles (T, 3) (a, b, c) with ``rel = Ry(a) Rx(b) Rz(c)``, radians.

    Written out, ``rel[1, 2] = -sin b``, ``rel[0, 2] / rel[2, 2] = tan a``,
    ``rel[1, 0] / rel[1, 1] = tan c`` (all scaled by cos b > 0 for |b| < pi/2),
    so b = atan2(-r12, hypot(r10, r11)), a = atan2(r02, r22), c = atan2(r10, r11).
    Singular at ``|b| = pi/2`` (callers keep |b| <= 1.3 rad).
    """
    r = np.asarray(rel, dtype=float)
    b = np.arctan2(-r[:, 1, 2], np.hypot(r[:, 1, 0], r[:, 1, 1]))
    a = np.arctan2(r[:, 0, 2], r[:, 2, 2])
    c = np.arctan2(r[:, 1, 0], r[:, 1, 1])
    return np.stack([a, b, c], axis=1)
