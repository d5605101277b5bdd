"""From a tool path to an executable joint path of the Talos left arm, and back (kinematics only).

A throw's Cartesian path (the spoon frame S over time) is turned into joint
commands once per throw, before any physics runs:

1. damped-least-squares IK (the kinematics' IK kernel,
   :class:`kinpractice.sim.kinematics.FastIK`) at ``ik_rate_hz`` samples
   along the path, each seeded by the previous ones;
2. a shape-preserving cubic (PCHIP, Fritsch & Carlson 1980) through those joint
   samples gives q(t), qd(t) at every simulation step; unlike a C2 spline it never
   overshoots the samples, so IK solutions on a joint limit stay on it;
3. joint position and velocity limits (URDF) are checked on the dense path;
4. forward kinematics of the dense joint path gives the spoon pose the arm
   really produces, which the spoon's holder then follows.

Spoon frame in the flange frame (``SPOON_IN_FLANGE``): the handle leaves the
gripper along the flange approach axis (x_S = z_F, extending the forearm like
a catapult arm) and the cup opens towards the flange x axis (z_S = x_F).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from kinpractice.primitives.quaternion import matrices_from_wxyz
from kinpractice.sim.kinematics import FastIK, fk_batch, fk_matrices, pose_errors  # noqa: F401 (the throw's API)
from kinpractice.sim.kinematics import fast_ik as _fast_ik

#: Spoon frame S in the flange frame F (pure rotation: the grip point is the flange origin).
SPOON_IN_FLANGE = np.array(
    [
        [0.0, 0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
)

#: How closely the planned joint path follows the DMP's tool path (metres, radians).
FOLLOW_POS_TOL_M = 2e-3
FOLLOW_ROT_TOL_RAD = np.deg2rad(1.0)

#: Torso (torso_2_link) position in the world, metres (as the sim's Arm default).
ARM_BASE_POSITION_M = (0.0, 0.0, 1.0)
#: Torso pitch, radians: the torso leans forward (a rotation about the world y axis), as the
#: Talos torso's pitch joint can. Upright (0), the flick's ball passes just above the
#: shoulder: an explored throw slightly slower than the demonstration's drops on it (13-17 %
#: of the throws at weight noise 0.005, scenarios/throw_exploration_room.py, seeds 0-2);
#: leaning forward by 0.2 rad turns the release forward, the ball lands 0.3-0.4 m farther and
#: touches the robot in 1-4 % of the explored throws at noise 0.01 (0 at 0.005).
ARM_BASE_PITCH_RAD = 0.2
#: Torso orientation in the world, unit quaternion (w, x, y, z).
ARM_BASE_QUAT_WXYZ = (float(np.cos(ARM_BASE_PITCH_RAD / 2)), 0.0, float(np.sin(ARM_BASE_PITCH_RAD / 2)), 0.0)


@functools.lru_cache(maxsize=1)
def default_spoon_chain():
    """:func:`spoon_chain` at the default torso position, built once per process (read-only use)."""
    return spoon_chain()


def spoon_chain(base_position_m=None, base_quat_wxyz=None):
    """The arm's kinematic chain with the spoon frame S as its tool frame (torso pose: the defaults)."""
    from kinpractice.sim.kinematics import KinematicChain, pose_matrix

    base = pose_matrix(ARM_BASE_POSITION_M if base_position_m is None else base_position_m,
                       ARM_BASE_QUAT_WXYZ if base_quat_wxyz is None else base_quat_wxyz)
    return KinematicChain(base_in_world=base, tool_in_flange=SPOON_IN_FLANGE)


def chain_at(base_position_m, base_quat_wxyz):
    """:func:`spoon_chain` at a torso pose; the cached default chain when it is the default pose."""
    if (tuple(map(float, base_position_m)) == tuple(ARM_BASE_POSITION_M)
            and tuple(map(float, base_quat_wxyz)) == tuple(ARM_BASE_QUAT_WXYZ)):
        return default_spoon_chain()
    return spoon_chain(base_position_m, base_quat_wxyz)


def _pchip_edge(h0, h1, m0, m1):
    """One-sided three-point end slope, kept shape-preserving (Moler, Numerical Computing with MATLAB, 3.6)."""
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(m0), 0.0, d)
    return np.where((np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0)), 3.0 * m0, d)


def pchip(x, y, t) -> tuple[np.ndarray, np.ndarray]:
    """Shape-preserving piecewise cubic Hermite interpolation (Fritsch & Carlson 1980) and its derivative.

    The slopes of ``scipy.interpolate.PchipInterpolator``: at interior knots the
    weighted harmonic mean ``(w1 + w2) / d_k = w1 / m_{k-1} + w2 / m_k``
    (``w1 = 2 h_k + h_{k-1}``, ``w2 = h_k + 2 h_{k-1}``, ``m`` the secant slopes),
    0 where the secants change sign or vanish; three-point end slopes
    (:func:`_pchip_edge`). Evaluated as the cubic Hermite polynomial of each
    interval, ``y = h00 y_k + h10 h d_k + h01 y_{k+1} + h11 h d_{k+1}`` (s = (t - x_k) / h).
    Agrees with scipy to rounding (tested); here because building scipy's object costs 0.25 ms.

    Parameters
    ----------
    x : array (m,)
        Increasing knots (m >= 2), seconds.
    y : array (m, d)
        Values at the knots.
    t : array (n,)
        Evaluation times within [x_0, x_{m-1}].

    Returns
    -------
    values, derivatives : arrays (n, d)
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    h = np.diff(x)
    mk = np.diff(y, axis=0) / h[:, None]
    d = np.empty_like(y)
    if x.shape[0] == 2:
        d[:] = mk[0]
    else:
        hc = h[:, None]
        smk = np.sign(mk)
        flat = (smk[1:] != smk[:-1]) | (mk[1:] == 0.0) | (mk[:-1] == 0.0)
        w1 = 2.0 * hc[1:] + hc[:-1]
        w2 = hc[1:] + 2.0 * hc[:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            whmean = (w1 / mk[:-1] + w2 / mk[1:]) / (w1 + w2)
            d[1:-1] = np.where(flat, 0.0, 1.0 / whmean)
        d[0] = _pchip_edge(h[0], h[1], mk[0], mk[1])
        d[-1] = _pchip_edge(h[-1], h[-2], mk[-1], mk[-2])
    t = np.asarray(t, dtype=float)
    k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, x.shape[0] - 2)
    hk = h[k][:, None]
    s = ((t - x[k]) / h[k])[:, None]
    s2 = s * s
    s3 = s2 * s
    y0, y1, d0, d1 = y[k], y[k + 1], d[k] * hk, d[k + 1] * hk
    values = (2.0 * s3 - 3.0 * s2 + 1.0) * y0 + (s3 - 2.0 * s2 + s) * d0 + (3.0 * s2 - 2.0 * s3) * y1 + (s3 - s2) * d1
    slopes = ((6.0 * s2 - 6.0 * s) * (y0 - y1) + (3.0 * s2 - 4.0 * s + 1.0) * d0 + (3.0 * s2 - 2.0 * s) * d1) / hk
    return values, slopes


@dataclass
class JointPath:
    """A dense joint path and the tool poses it produces, or why there is none."""

    t_s: np.ndarray
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    positions_m: np.ndarray | None = None
    quats_wxyz: np.ndarray | None = None
    failure: str | None = None
    ik_position_error_m: float = 0.0
    ik_orientation_error_rad: float = 0.0


def plan_joint_path(chain, t_s, positions_m, quats_wxyz, q_start, ik_rate_hz: float = 60.0,
                    pos_tol_m: float = 0.005, rot_tol_rad: float = np.deg2rad(2.0),
                    velocity_margin: float = 1.0, ik_damping: float = 0.01) -> JointPath:
    """IK along the tool path, spline to every sample, check limits, forward kinematics.

    Parameters
    ----------
    chain : KinematicChain
        With the spoon frame as tool (:func:`spoon_chain`).
    t_s : array (T,)
        Sample times of the tool path, seconds (uniform).
    positions_m, quats_wxyz : arrays (T, 3), (T, 4)
    q_start : array (7,)
        Seed of the first IK solve (radians).
    ik_rate_hz : float
        IK samples per second (the spline fills the steps between).
    pos_tol_m, rot_tol_rad : float
        An IK sample further than this from its target makes the path fail (unreachable pose).
    velocity_margin : float
        Fraction of the URDF velocity limit allowed.
    ik_damping : float
        lambda of the damped least squares (metres); it keeps the wrist, which
        passes close to its singularity (joints 5 and 7 aligned), from spinning
        up to reach the last millimetre.

    Returns
    -------
    JointPath
        ``failure`` says why the path cannot be executed (unreachable pose,
        joint position or velocity limit), with the joint and time.
    """
    t = np.asarray(t_s, dtype=float)
    n = t.shape[0]
    stride = max(1, int(round(1.0 / (ik_rate_hz * (t[1] - t[0])))))
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    solver = _fast_ik(chain, ik_damping)
    lower, upper = chain.lower, chain.upper
    targets_r = matrices_from_wxyz(quats_wxyz[idx])
    targets_p = positions_m[idx]
    # The start pose gets a long solve, so the path starts in the arm configuration
    # nearest the seed; every later sample is seeded by the previous solution(s).
    q, pe0, re0 = solver.solve_cached(targets_p[0], targets_r[0], np.asarray(q_start, dtype=float), iterations=300)
    q_ik = np.empty((len(idx), 7))
    pe = np.empty(len(idx))
    re = np.empty(len(idx))
    q_ik[0], pe[0], re[0] = q, pe0, re0
    for k in range(1, len(idx)):
        # Constant-velocity guess, then one damped Newton step: along a smooth path
        # this lands within a millimetre; all samples are checked together below.
        guess = q_ik[k - 1] if k == 1 else np.minimum(np.maximum(2 * q_ik[k - 1] - q_ik[k - 2], lower), upper)
        q_ik[k] = solver.step(targets_p[k], targets_r[k], guess)
    pe[1:], re[1:] = pose_errors(chain, q_ik[1:], targets_p[1:], targets_r[1:])
    # 2 mm / 1 deg: the spoon follows the forward kinematics of the joints anyway,
    # so this only bounds how far the executed throw is from the DMP.
    for k in np.nonzero((pe > FOLLOW_POS_TOL_M) | (re > FOLLOW_ROT_TOL_RAD))[0]:
        # Missed (fast part of the path, or next to a joint limit): more Newton steps from
        # there (no random restarts: they could change the IK branch).
        q_ik[k], pe[k], re[k] = solver.solve(targets_p[k], targets_r[k], q_ik[k], iterations=200,
                                             pos_tol_m=FOLLOW_POS_TOL_M, rot_tol_rad=FOLLOW_ROT_TOL_RAD)
    path = JointPath(t_s=t, ik_position_error_m=float(pe.max()), ik_orientation_error_rad=float(re.max()))
    bad = np.nonzero((pe > pos_tol_m) | (re > rot_tol_rad))[0]
    if bad.size:
        k = bad[0]
        path.failure = (f"IK failed: tool pose at t={t[idx[k]]:.3f} s is unreachable "
                        f"(position error {pe[k] * 1000:.1f} mm, orientation error {np.rad2deg(re[k]):.1f} deg)")
        return path
    q, qd = pchip(t[idx], q_ik, t)
    return _checked(chain, path, q, qd, velocity_margin)


def joint_path(chain, t_s, q, qd, velocity_margin: float = 1.0) -> JointPath:
    """A given joint path (radians, rad/s at times ``t_s``) checked against the URDF limits, with its tool poses.

    For movements that are joint paths already (joint-space DMPs): the arm follows
    them as they are, no IK in between. A path that passes a position limit by at most
    ``JOINT_LIMIT_SLACK_RAD`` is held at the limit there (as the arm's controller would
    hold it): a DMP fitted to a recording that touches a limit (the teacher's guiding
    takes ``arm_left_2_joint`` to 0) undershoots it by its fitting error. Farther is a
    joint limit failure.
    """
    t = np.asarray(t_s, dtype=float)
    q = np.array(q, dtype=float)
    qd = np.array(qd, dtype=float)
    lower, upper = chain.lower, chain.upper
    held = ((q < lower) & (q >= lower - JOINT_LIMIT_SLACK_RAD)) | ((q > upper) & (q <= upper + JOINT_LIMIT_SLACK_RAD))
    if held.any():
        q = np.where(held, np.clip(q, lower, upper), q)
        qd = np.where(held, 0.0, qd)
    return _checked(chain, JointPath(t_s=t), q, qd, velocity_margin)


#: How far (radians) a joint path may pass a position limit and be held at it (:func:`joint_path`).
JOINT_LIMIT_SLACK_RAD = 0.02


def _checked(chain, path: JointPath, q, qd, velocity_margin: float) -> JointPath:
    """``path`` with the dense joint path q, qd, or the first joint limit it exceeds as its failure."""
    t = path.t_s
    lower, upper, vmax = chain.lower, chain.upper, chain.velocity_limits * velocity_margin
    for name, viol in (("below its lower", q < lower - 1e-6), ("above its upper", q > upper + 1e-6),
                       ("faster than its", np.abs(qd) > vmax)):
        if np.any(viol):
            k, j = np.argwhere(viol)[0]
            what = "velocity limit" if "faster" in name else "position limit"
            value = f"{qd[k, j]:.2f} rad/s vs {vmax[j]:.2f}" if "faster" in name else (
                f"{q[k, j]:.3f} rad vs [{lower[j]:.3f}, {upper[j]:.3f}]")
            path.failure = f"joint limits exceeded: arm_left_{j + 1}_joint {name} {what} at t={t[k]:.3f} s ({value})"
            path.q, path.qd = q, qd
            return path
    path.q, path.qd = q, qd
    path.positions_m, path.quats_wxyz = fk_batch(chain, q)
    return path
