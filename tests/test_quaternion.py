"""Quaternion helpers (w, x, y, z) against scipy's Rotation and closed-form kinematics."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kinpractice.primitives.quaternion import (
    angular_velocities,
    check_unit_quaternions,
    matrix_from_quaternion,
    qangle,
    qconj,
    qexp,
    qinv,
    qlog,
    qmul,
    qnormalize,
    qrotate,
    qslerp,
    quaternion_continuous,
    quaternion_from_matrix,
    quaternion_from_rotvec,
    rotvec_from_quaternion,
    wxyz_from_xyzw,
    xyzw_from_wxyz,
)

# Products of a handful of unit quaternions agree with scipy to a few ulps; 1e-12 leaves margin.
EXACT = 1e-12


def _random_quats(n, seed):
    q = wxyz_from_xyzw(Rotation.random(n, random_state=seed).as_quat())
    return np.where(q[:, :1] < 0, -q, q)


def _same_rotation(p, q):
    # q and -q are the same rotation: |p . q| = 1.
    return np.abs(np.abs(np.sum(p * q, axis=-1)) - 1.0)


def test_order_conversion_roundtrip_and_vectorized():
    q = np.arange(24, dtype=float).reshape(2, 3, 4)
    x = xyzw_from_wxyz(q)
    assert x.shape == (2, 3, 4)
    assert np.array_equal(x[..., 3], q[..., 0]) and np.array_equal(x[..., :3], q[..., 1:])
    assert np.array_equal(wxyz_from_xyzw(x), q)


def test_qmul_matches_scipy_composition():
    p, q = _random_quats(50, 1), _random_quats(50, 2)
    ref = (Rotation.from_quat(xyzw_from_wxyz(p)) * Rotation.from_quat(xyzw_from_wxyz(q))).as_quat()
    assert _same_rotation(xyzw_from_wxyz(qmul(p, q)), ref).max() < EXACT


def test_qmul_identity_inverse_and_associativity():
    p, q, r = _random_quats(20, 3), _random_quats(20, 4), _random_quats(20, 5)
    ident = np.array([1.0, 0, 0, 0])
    assert np.abs(qmul(p, qconj(p)) - ident).max() < EXACT
    assert np.abs(qmul(ident, p) - p).max() == 0.0
    assert np.abs(qmul(qmul(p, q), r) - qmul(p, qmul(q, r))).max() < EXACT
    assert np.abs(qinv(2.0 * p) - qconj(p) / 2.0).max() < EXACT


def test_log_is_half_the_rotation_vector_and_exp_inverts_it():
    q = _random_quats(50, 6)
    rv = Rotation.from_quat(xyzw_from_wxyz(q)).as_rotvec()
    assert np.abs(2.0 * qlog(q) - rv).max() < EXACT
    assert np.abs(rotvec_from_quaternion(q) - rv).max() < EXACT
    assert np.abs(qexp(qlog(q)) - q).max() < EXACT
    assert np.abs(quaternion_from_rotvec(rv) - q).max() < EXACT
    assert np.array_equal(qlog(np.array([1.0, 0, 0, 0])), np.zeros(3))
    assert np.array_equal(qexp(np.zeros(3)), np.array([1.0, 0, 0, 0]))


def test_log_and_exp_accurate_near_identity():
    # arccos(w) loses half the digits near w = 1; atan2 must not: relative error at the
    # 1e-15 level for a 1e-9 rad vector, where arccos would be wrong by ~1e-1.
    axis = np.array([1.0, -2.0, 2.0]) / 3.0
    v = 1e-9 * axis
    q = qexp(v)
    assert np.abs(qlog(q) - v).max() / 1e-9 < 1e-12
    assert abs(np.linalg.norm(q) - 1.0) < 1e-15


def test_rotate_matrix_and_angle_match_scipy():
    q = _random_quats(30, 7)
    rot = Rotation.from_quat(xyzw_from_wxyz(q))
    v = np.random.default_rng(0).normal(size=(30, 3))
    assert np.abs(qrotate(q, v) - rot.apply(v)).max() < EXACT
    assert np.abs(matrix_from_quaternion(q) - rot.as_matrix()).max() < EXACT
    assert _same_rotation(quaternion_from_matrix(rot.as_matrix()), q).max() < EXACT
    p = _random_quats(30, 8)
    ref = (Rotation.from_quat(xyzw_from_wxyz(p)) * rot.inv()).magnitude()
    assert np.abs(qangle(p, q) - ref).max() < 1e-10  # atan2 of values with 1e-16 error
    assert np.abs(qangle(p, -q) - ref).max() < 1e-10


def test_slerp_endpoints_and_midpoint():
    p, q = _random_quats(10, 9), _random_quats(10, 10)
    assert _same_rotation(qslerp(p, q, 0.0), p).max() < EXACT
    assert _same_rotation(qslerp(p, q, 1.0), q).max() < EXACT
    mid = qslerp(p, q, 0.5)
    assert np.abs(qangle(p, mid) - qangle(mid, q)).max() < 1e-10
    assert np.abs(qangle(p, mid) - 0.5 * qangle(p, q)).max() < 1e-10


def test_continuous_removes_sign_flips():
    rv = np.linspace(0, 1, 50)[:, None] * np.array([0.5, 2.0, -1.0])
    q = quaternion_from_rotvec(rv)
    flipped = q * np.where(np.random.default_rng(1).random(50) < 0.5, -1.0, 1.0)[:, None]
    flipped[0] = q[0]
    assert np.array_equal(quaternion_continuous(flipped), q)


def test_normalize_and_unit_check():
    q = np.array([[2.0, 0, 0, 0], [0, 3.0, 4.0, 0]])
    assert np.abs(np.linalg.norm(qnormalize(q), axis=1) - 1).max() < EXACT
    with pytest.raises(ValueError, match="zero"):
        qnormalize(np.zeros(4))
    with pytest.raises(ValueError, match="unit"):
        check_unit_quaternions(np.array([1.0 + 2e-6, 0, 0, 0]))
    with pytest.raises(ValueError, match="NaN"):
        check_unit_quaternions(np.array([np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match="4 values"):
        qmul(np.zeros(3), np.zeros(4))


def _two_axis_motion(t):
    """q(t) = exp(a(t)/2 e1) * exp(b(t)/2 e2), two rotations about different fixed axes.

    World angular velocity (dq/dt = 1/2 omega q): omega = a' e1 + R(a e1) (b' e2).
    """
    e1 = np.array([0.0, 0.0, 1.0])
    e2 = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    a, da = 1.5 * np.sin(2 * t), 3.0 * np.cos(2 * t)
    b, db = 0.8 * t**2, 1.6 * t
    qa = quaternion_from_rotvec(a[:, None] * e1)
    qb = quaternion_from_rotvec(b[:, None] * e2)
    omega = da[:, None] * e1 + qrotate(qa, db[:, None] * e2)
    return qmul(qa, qb), omega


def test_angular_velocities_second_order_on_nonuniform_grid():
    rng = np.random.default_rng(2)
    errors = []
    for n in (101, 201):
        # Jittered grid: +-30 % of the step, so the non-uniform formula is exercised.
        t = np.linspace(0, 1.5, n)
        t[1:-1] += rng.uniform(-0.3, 0.3, n - 2) * (t[1] - t[0])
        q, omega = _two_axis_motion(t)
        errors.append(np.abs(angular_velocities(t, q) - omega).max())
    # Second order: halving the step quarters the error (jitter differs per grid: ratio > 3).
    assert errors[0] / errors[1] > 3.0
    # Truncation error ~ h^2 |omega'''| / 6 with h = 0.015 s and |omega'''| ~ 25 rad/s^4 at the ends.
    assert errors[1] < 5e-3


def test_angular_velocities_ignore_sign_flips():
    t = np.linspace(0, 1, 60)
    q, _ = _two_axis_motion(t)
    flipped = q.copy()
    flipped[1::3] *= -1
    assert np.abs(angular_velocities(t, flipped) - angular_velocities(t, q)).max() < EXACT


def test_rotation_kernel_agrees_with_scipy_batched():
    from kinpractice.primitives.quaternion import matrices_from_wxyz, wxyz_from_matrices

    rot = Rotation.random(600, random_state=11)
    m = rot.as_matrix().reshape(20, 30, 3, 3)
    xyzw = rot.as_quat()
    wxyz = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    wxyz = np.where(wxyz[:, :1] < 0, -wxyz, wxyz).reshape(20, 30, 4)
    # A few dozen floating-point operations on unit-size numbers: a few ulp; 1e-14 allows ~50.
    assert np.abs(matrices_from_wxyz(wxyz) - m).max() < 1e-14
    assert np.abs(wxyz_from_matrices(m) - wxyz).max() < 1e-14
    assert wxyz_from_matrices(m[0, 0]).shape == (4,) and matrices_from_wxyz(wxyz[0, 0]).shape == (3, 3)
    # Every branch of Shepperd's method: rotations by ~pi about x, y, z (trace near -1).
    flips = Rotation.from_rotvec(np.eye(3) * 3.1).as_matrix()
    assert np.abs(matrices_from_wxyz(wxyz_from_matrices(flips)) - flips).max() < 1e-14
    # The library's scipy-based conversions give the same (w >= 0) quaternions.
    assert np.abs(wxyz_from_matrices(m) - quaternion_from_matrix(m)).max() < 1e-14
    with pytest.raises(ValueError, match="3, 3"):
        wxyz_from_matrices(np.eye(4))


def test_single_matrix_conversions_of_sim_and_pouring_are_the_kernel():
    from kinpractice.sim.kinematics import quat_from_rotation
    from kinpractice.tasks.pouring.scene import _pybullet_quat_from_matrix

    m = Rotation.random(50, random_state=3).as_matrix()
    ref = quaternion_from_matrix(m)
    for k in range(50):
        assert np.abs(quat_from_rotation(m[k]) - ref[k]).max() < 1e-14
        xyzw = np.asarray(_pybullet_quat_from_matrix(m[k]))
        assert np.abs(np.r_[xyzw[3], xyzw[:3]] - ref[k]).max() < 1e-14
