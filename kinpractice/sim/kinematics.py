"""Pure-numpy kinematics of the derived left arm: FK, Jacobian, IK.

Nothing here touches a physics client, so IK and path planning never disturb
a running simulation. The chain is read from the derived URDF
(:func:`kinpractice.sim.urdf.left_arm_urdf_path`); the tests check it against
pybullet's and yourdfpy's forward kinematics.

Forward kinematics (product of homogeneous transforms along the chain)::

    T_world_frame(q) = T_world_base * prod_i [ T_origin_i * Rot(a_i, q_i) ] * T_7_frame

Geometric Jacobian of a point p on the last link (Siciliano et al.,
*Robotics: Modelling, Planning and Control*, eq. 3.30)::

    J_v,i = a_i x (p - o_i),   J_w,i = a_i      (a_i, o_i: joint i's world axis and origin)

Inverse kinematics by damped least squares (Wampler 1986; Buss 2004, eq. 11)::

    dq = J^T (J J^T + lambda^2 I)^-1 e,   e = [p* - p ; rotvec(R* R^T)]

clamped to the joint limits after every iteration: one kernel, :class:`FastIK`,
for :meth:`KinematicChain.ik` and the throw's joint paths.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from kinpractice.primitives.quaternion import (
    matrix_from_quaternion,
    quaternion_continuous,
    wxyz_from_matrices,
)
from kinpractice.sim import urdf as _urdf

#: Flange (tool) frame in the gripper_left_base_link frame: between the three
#: fingertips (fingertip links sit at z = -0.1215 m), z along the approach axis
#: (out of the palm, i.e. -z of gripper_left_base_link), x as the gripper's x.
FLANGE_IN_GRIPPER = np.array(
    [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0, -0.13],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def _skew_matrices(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cross-product matrices K of unit axes (n, 3) and their squares, for Rodrigues' formula."""
    k = np.zeros((len(axes), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = axes[:, 2], -axes[:, 1], axes[:, 0]
    return k, k @ k


def _axis_rotations(k: np.ndarray, k2: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3) by ``angles`` about the axes of ``k`` (Rodrigues: I + sin a K + (1 - cos a) K^2)."""
    a = angles[:, None, None]
    return np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * k2


def quat_from_rotation(r: np.ndarray) -> np.ndarray:
    """One rotation matrix (3, 3) -> unit quaternion (w, x, y, z), w >= 0.

    The rotation kernel's Shepperd method
    (:func:`kinpractice.primitives.quaternion.wxyz_from_matrices`).
    """
    return wxyz_from_matrices(np.asarray(r, dtype=float)[None])[0]


def pose_matrix(position, quat_wxyz) -> np.ndarray:
    """4x4 homogeneous transform from a position (metres) and a (w, x, y, z) quaternion."""
    t = np.eye(4)
    t[:3, :3] = matrix_from_quaternion(np.asarray(quat_wxyz, dtype=float))
    t[:3, 3] = np.asarray(position, dtype=float)
    return t


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    Attributes
    ----------
    q : ndarray (7,)
        Joint angles in radians (within the limits), best found.
    success : bool
        Position error <= ``pos_tol_m`` and orientation error <= ``rot_tol_rad``.
    position_error_m : float
        Residual distance in metres.
    orientation_error_rad : float
        Residual rotation angle in radians.
    iterations : int
        Iterations used.
    """

    q: np.ndarray
    success: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int


class KinematicChain:
    """The 7 revolute joints of the left arm, base pose and tool (flange) offset.

    Parameters
    ----------
    base_in_world : ndarray (4, 4), optional
        Pose of torso_2_link in the world (``T_world_base``); identity if None.
    tool_in_flange : ndarray (4, 4), optional
        Extra offset of the frame of interest in the flange frame (identity: the flange).
    """

    def __init__(self, base_in_world: np.ndarray | None = None, tool_in_flange: np.ndarray | None = None):
        origins, axes, lower, upper, vel, eff, rest = _chain_data(str(_urdf.left_arm_urdf_path()))
        self.origins = origins  # (7, 4, 4) parent link -> joint frame at q = 0
        self.axes = axes  # (7, 3) joint axes in the joint frame
        self._k, self._k2 = _skew_matrices(axes)
        self.lower = lower
        self.upper = upper
        self.velocity_limits = vel
        self.effort_limits = eff
        self.seventh_to_gripper = rest  # arm_left_7_link -> gripper_left_base_link
        self.base_in_world = np.eye(4) if base_in_world is None else np.asarray(base_in_world, dtype=float)
        tif = np.eye(4) if tool_in_flange is None else np.asarray(tool_in_flange, dtype=float)
        self.last_to_tool = rest @ FLANGE_IN_GRIPPER @ tif
        self.dof = 7

    def joint_frames(self, q) -> np.ndarray:
        """World transforms (8, 4, 4): after each joint i (link i frame), then the tool frame."""
        q = self._check_q(q)
        rot = _axis_rotations(self._k, self._k2, q)
        out = np.empty((8, 4, 4))
        t = self.base_in_world
        r = np.eye(4)
        for i in range(7):
            r[:3, :3] = rot[i]
            t = t @ self.origins[i] @ r
            out[i] = t
        out[7] = t @ self.last_to_tool
        return out

    def link_transform(self, q, frame: str = "tool") -> np.ndarray:
        """World transform of ``"tool"`` (flange x tool offset), ``"flange"``, ``"gripper"``, or ``"arm7"``."""
        frames = self.joint_frames(q)
        if frame == "tool":
            return frames[7]
        if frame == "arm7":
            return frames[6]
        if frame == "gripper":
            return frames[6] @ self.seventh_to_gripper
        if frame == "flange":
            return frames[6] @ self.seventh_to_gripper @ FLANGE_IN_GRIPPER
        raise ValueError(f"unknown frame {frame!r}; expected 'tool', 'flange', 'gripper' or 'arm7'")

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Tool position (metres, world) and orientation (w, x, y, z) at joint angles ``q`` (radians)."""
        t = self.joint_frames(q)[7]
        return t[:3, 3].copy(), quat_from_rotation(t[:3, :3])

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian (6, 7) of the tool frame: rows (v_x, v_y, v_z, w_x, w_y, w_z), world frame."""
        frames = self.joint_frames(q)
        p = frames[7, :3, 3]
        a = np.einsum("nij,nj->ni", frames[:7, :3, :3], self.axes)
        d = p - frames[:7, :3, 3]
        j = np.empty((6, 7))
        # a x d, written out: np.cross costs more than the rest of the Jacobian.
        j[0] = a[:, 1] * d[:, 2] - a[:, 2] * d[:, 1]
        j[1] = a[:, 2] * d[:, 0] - a[:, 0] * d[:, 2]
        j[2] = a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]
        j[3:] = a.T
        return j

    def ik(
        self,
        position,
        quat_wxyz=None,
        q_init=None,
        *,
        pos_tol_m: float = 1e-4,
        rot_tol_rad: float = 1e-3,
        max_iterations: int = 200,
        damping: float = 0.05,
        orientation_weight_m: float = 0.2,
        restarts: int = 8,
        rng: np.random.Generator | None = None,
    ) -> IKResult:
        """Damped-least-squares IK for the tool pose, joint limits enforced by clamping.

        Parameters
        ----------
        position : array (3,)
            Target tool position in metres (world frame).
        quat_wxyz : array (4,), optional
            Target orientation (w, x, y, z); position-only IK if None.
        q_init : array (7,), optional
            Start configuration (radians); mid-range if None.
        pos_tol_m, rot_tol_rad : float
            Success tolerances.
        damping : float
            lambda of the damped pseudo-inverse (metres); larger is more robust near singularities.
        orientation_weight_m : float
            Metres per radian when mixing orientation and position errors.
        restarts : int
            Extra attempts from random configurations (drawn with ``rng``, default seed 0)
            if the first solve does not converge.

        Returns
        -------
        IKResult
            ``success`` is False for unreachable poses; ``q`` is then the closest found.
        """
        target_p = np.asarray(position, dtype=float)
        if target_p.shape != (3,) or not np.all(np.isfinite(target_p)):
            raise ValueError(f"position must be 3 finite numbers (metres), got {position!r}")
        target_q = None
        if quat_wxyz is not None:
            target_q = np.asarray(quat_wxyz, dtype=float)
            if target_q.shape != (4,) or not np.isclose(np.linalg.norm(target_q), 1.0, atol=1e-6):
                raise ValueError(f"quat_wxyz must be a unit quaternion (w, x, y, z), got {quat_wxyz!r}")
        q0 = 0.5 * (self.lower + self.upper) if q_init is None else self._check_q(q_init)
        q0 = np.clip(q0, self.lower, self.upper)
        best = self._dls(target_p, target_q, q0, pos_tol_m, rot_tol_rad, max_iterations, damping, orientation_weight_m)
        if best.success or restarts <= 0:
            return best
        rng = np.random.default_rng(0) if rng is None else rng
        for _ in range(restarts):
            start = rng.uniform(self.lower, self.upper)
            res = self._dls(target_p, target_q, start, pos_tol_m, rot_tol_rad, max_iterations, damping, orientation_weight_m)
            if _score(res, orientation_weight_m) < _score(best, orientation_weight_m):
                best = res
            if best.success:
                break
        return best

    def _dls(self, tp, tq, q, pos_tol, rot_tol, iters, damping, w_rot) -> IKResult:
        target_r = None if tq is None else matrix_from_quaternion(tq)
        q, pe, re, it = fast_ik(self, damping, w_rot).solve_counted(tp, target_r, q, iters, pos_tol, rot_tol)
        return IKResult(q, pe <= pos_tol and re <= rot_tol, pe, re, it)

    def ik_path(
        self,
        positions,
        quats_wxyz=None,
        q_init=None,
        *,
        pos_tol_m: float = 1e-3,
        rot_tol_rad: float = np.deg2rad(0.5),
        max_iterations: int = 100,
        damping: float = 0.05,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """IK along a Cartesian path, each sample seeded by the previous solution (continuity).

        No random restarts are used: a restart could jump to another IK branch
        and break the continuity of the joint path.

        Returns
        -------
        q : ndarray (n, 7)
            Joint path in radians.
        success : ndarray (n,) of bool
        position_error_m, orientation_error_rad : ndarray (n,)
        """
        pos = np.asarray(positions, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise ValueError(f"positions must have shape (n, 3), got {pos.shape}")
        quats = None
        if quats_wxyz is not None:
            quats = quaternion_continuous(np.asarray(quats_wxyz, dtype=float))
            if quats.shape != (len(pos), 4):
                raise ValueError(f"quats_wxyz must have shape ({len(pos)}, 4), got {quats.shape}")
        q = 0.5 * (self.lower + self.upper) if q_init is None else self._check_q(q_init)
        out = np.empty((len(pos), 7))
        ok = np.empty(len(pos), dtype=bool)
        pe = np.empty(len(pos))
        re = np.empty(len(pos))
        for k in range(len(pos)):
            r = self.ik(
                pos[k],
                None if quats is None else quats[k],
                q,
                pos_tol_m=pos_tol_m,
                rot_tol_rad=rot_tol_rad,
                max_iterations=max_iterations,
                damping=damping,
                restarts=0,
            )
            out[k], ok[k], pe[k], re[k] = r.q, r.success, r.position_error_m, r.orientation_error_rad
            q = r.q
        return out, ok, pe, re

    def _check_q(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (7,):
            raise ValueError(f"joint angles must have shape (7,) in radians, got {q.shape}")
        return q


def fk_matrices(chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool positions (n, 3) in metres and rotation matrices (n, 3, 3) for many joint vectors (n, 7).

    The product of transforms of ``KinematicChain.joint_frames``,
    ``T = B prod_i (O_i Rot(a_i, q_i)) L``, split into rotation and translation
    (``p_i = p_{i-1} + R_{i-1} o_i``, ``R_i = R_{i-1} O_i Rot(a_i, q_i)``, Rodrigues'
    formula for ``Rot``) and vectorized over the samples.
    """
    f = fast_ik(chain)
    q = np.asarray(q, dtype=float)
    sin, cos = np.sin(q)[:, :, None, None], np.cos(q)[:, :, None, None]
    rot = f.o_r + sin * f.o_k + (1.0 - cos) * f.o_k2  # O_i Rot(a_i, q_i), (n, 7, 3, 3)
    r = np.broadcast_to(f.base_r, rot.shape[:1] + (3, 3))
    p = np.broadcast_to(f.base_t, rot.shape[:1] + (3,))
    for i in range(7):
        p = p + r @ f.o_t[i]
        r = r @ rot[:, i]
    return p + r @ f.tool_t, r @ f.tool_r


def fk_batch(chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool poses for many joint vectors at once: positions (n, 3) m, quaternions (n, 4) (w, x, y, z), w >= 0.

    :func:`fk_matrices` with the rotations as quaternions (Shepperd's method).
    """
    p, r = fk_matrices(chain, q)
    return p, wxyz_from_matrices(r)


def _rotation_error(r_err: np.ndarray) -> tuple[np.ndarray, float]:
    """Rotation vector (rad) of a rotation matrix and its angle: axis from the skew part, angle by atan2."""
    v = 0.5 * np.array([r_err[2, 1] - r_err[1, 2], r_err[0, 2] - r_err[2, 0], r_err[1, 0] - r_err[0, 1]])
    sv = float(np.sqrt(v @ v))
    angle = float(np.arctan2(sv, 0.5 * (r_err[0, 0] + r_err[1, 1] + r_err[2, 2] - 1.0)))
    return (v * (angle / sv) if sv > 1e-12 else v), angle


def pose_errors(chain, q, target_p, target_r) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and orientation (rad) errors of the tool at many joint vectors at once."""
    p, r = fk_matrices(chain, q)
    r_err = target_r @ np.swapaxes(r, -1, -2)
    v = 0.5 * np.stack([r_err[:, 2, 1] - r_err[:, 1, 2], r_err[:, 0, 2] - r_err[:, 2, 0],
                        r_err[:, 1, 0] - r_err[:, 0, 1]], axis=1)
    angle = np.arctan2(np.linalg.norm(v, axis=1), 0.5 * (np.trace(r_err, axis1=1, axis2=2) - 1.0))
    return np.linalg.norm(p - target_p, axis=1), angle


class FastIK:
    """The IK kernel: damped least squares of the chain's tool frame, written for speed.

    Buss 2004, eq. 11; joint limits by clamping; orientation errors weighted
    ``orientation_weight_m`` (metres per radian); steps limited to 0.3 rad; the
    best iterate (position error + weight x angle) is returned. Forward
    kinematics and the geometric Jacobian are computed in one pass from
    precomputed Rodrigues factors. :meth:`KinematicChain.ik` and the throw's joint
    path planning both solve with it::

        dq = J_w^T (J_w J_w^T + lambda^2 I)^-1 e_w,   e = [p* - p ; rotvec(R* R^T)]

    Stops when the position and orientation errors are below the tolerances
    (0.1 mm and 1 mrad by default), or after ``iterations``.
    """

    def __init__(self, chain, damping_m: float = 0.05, orientation_weight_m: float = 0.2):
        self.lower, self.upper = chain.lower, chain.upper
        self.o_r = chain.origins[:, :3, :3].copy()
        self.o_t = chain.origins[:, :3, 3].copy()
        k = np.zeros((7, 3, 3))
        for i, a in enumerate(chain.axes):
            k[i] = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        self.k = k
        self.k2 = k @ k
        # O_i K_i and O_i K_i^2: the joint rotations of many samples without a matrix product each.
        self.o_k = self.o_r @ self.k
        self.o_k2 = self.o_r @ self.k2
        self.axes = chain.axes
        self.base_r = chain.base_in_world[:3, :3]
        self.base_t = chain.base_in_world[:3, 3]
        self.tool_r = chain.last_to_tool[:3, :3]
        self.tool_t = chain.last_to_tool[:3, 3]
        self.origins_h = chain.origins.copy()
        self.base_h = chain.base_in_world.copy()
        self.tool_h = chain.last_to_tool.copy()
        self.orientation_weight_m = float(orientation_weight_m)
        self.w = np.array([1.0, 1.0, 1.0] + [orientation_weight_m] * 3)
        self.w_col = self.w[:, None]
        self.lam2 = damping_m**2 * np.eye(6)
        self.eye3 = np.eye(3)
        self._solved: dict = {}

    def fk_jacobian(self, q):
        """Tool position (m), rotation matrix and geometric Jacobian (6, 7) at joint angles ``q`` (rad)."""
        sin, cos = np.sin(q)[:, None, None], np.cos(q)[:, None, None]
        m = self.origins_h.copy()
        m[:, :3, :3] = self.o_r @ (self.eye3 + sin * self.k + (1.0 - cos) * self.k2)
        frames = np.empty((7, 4, 4))
        f = self.base_h
        for i in range(7):
            f = f @ m[i]
            frames[i] = f
        tool = f @ self.tool_h
        p = tool[:3, 3]
        axes = np.einsum("ijk,ik->ij", frames[:, :3, :3], self.axes)
        d = p - frames[:, :3, 3]
        j = np.empty((6, 7))
        j[0] = axes[:, 1] * d[:, 2] - axes[:, 2] * d[:, 1]
        j[1] = axes[:, 2] * d[:, 0] - axes[:, 0] * d[:, 2]
        j[2] = axes[:, 0] * d[:, 1] - axes[:, 1] * d[:, 0]
        j[3:] = axes.T
        return p, tool[:3, :3], j

    def step(self, target_p, target_r, q):
        """One damped Newton step from ``q`` towards the pose (no convergence check)."""
        p, r, j = self.fk_jacobian(q)
        return self._update(q, j, target_p - p, _rotation_error(target_r @ r.T)[0])

    def _update(self, q, j, e_p, e_o):
        jw = j * self.w_col
        dq = jw.T @ np.linalg.solve(jw @ jw.T + self.lam2, np.concatenate([e_p, e_o]) * self.w)
        m = np.abs(dq).max()
        if m > 0.3:
            dq *= 0.3 / m  # keep the linearization valid far from the target
        # np.minimum(np.maximum(.)) is np.clip's operation without its dispatch cost.
        return np.minimum(np.maximum(q + dq, self.lower), self.upper)

    def solve(self, target_p, target_r, q0, iterations: int = 8, pos_tol_m: float = 1e-4,
              rot_tol_rad: float = 1e-3):
        """Joint angles (rad) for a tool pose, and the residual position (m) and angle (rad) errors."""
        return self.solve_counted(target_p, target_r, q0, iterations, pos_tol_m, rot_tol_rad)[:3]

    def solve_counted(self, target_p, target_r, q0, iterations: int = 8, pos_tol_m: float = 1e-4,
                      rot_tol_rad: float = 1e-3):
        """:meth:`solve`, plus the iteration of the returned iterate; ``target_r`` None: position only."""
        q = np.asarray(q0, dtype=float).copy()
        w_rot = self.orientation_weight_m
        best = (q.copy(), np.inf, np.inf, 0)
        for it in range(iterations + 1):
            p, r, j = self.fk_jacobian(q)
            e_p = target_p - p
            if target_r is None:
                e_o, angle = None, 0.0
            else:
                e_o, angle = _rotation_error(target_r @ r.T)
            pe, re = float(np.linalg.norm(e_p)), angle
            if pe + w_rot * re < best[1] + w_rot * best[2]:
                best = (q.copy(), pe, re, it)
            if (pe <= pos_tol_m and re <= rot_tol_rad) or it == iterations:
                break
            q = self._update(q, j, e_p, e_o) if e_o is not None else self._update_position(q, j, e_p)
        return best

    def _update_position(self, q, j, e_p):
        jp = j[:3]
        dq = jp.T @ np.linalg.solve(jp @ jp.T + self.lam2[:3, :3], e_p)
        m = np.abs(dq).max()
        if m > 0.3:
            dq *= 0.3 / m
        return np.minimum(np.maximum(q + dq, self.lower), self.upper)

    def solve_cached(self, target_p, target_r, q0, iterations: int = 8):
        """:meth:`solve`, remembered for the exact same arguments (bit for bit).

        Throws of one learning run often share their start pose (and it gets the
        long solve); a deterministic function of its arguments can be looked up.
        """
        key = (np.asarray(target_p, float).tobytes(), np.asarray(target_r, float).tobytes(),
               np.asarray(q0, float).tobytes(), int(iterations))
        hit = self._solved.get(key)
        if hit is None:
            if len(self._solved) >= 256:
                self._solved.clear()
            hit = self._solved[key] = self.solve(target_p, target_r, q0, iterations=iterations)
        return hit[0].copy(), hit[1], hit[2]


_FAST_IK: dict = {}


def fast_ik(chain, damping_m: float = 0.01, orientation_weight_m: float = 0.2) -> FastIK:
    """The :class:`FastIK` of ``chain`` (built once per chain object and settings; it only reads the chain)."""
    key = (id(chain), float(damping_m), float(orientation_weight_m))
    hit = _FAST_IK.get(key)
    if hit is None or hit[0] is not chain:
        if len(_FAST_IK) > 16:
            _FAST_IK.clear()
        hit = _FAST_IK[key] = (chain, FastIK(chain, damping_m=damping_m, orientation_weight_m=orientation_weight_m))
    return hit[1]


def _score(r: IKResult, w_rot: float) -> float:
    return r.position_error_m + w_rot * r.orientation_error_rad


@functools.lru_cache(maxsize=4)
def _chain_data(path: str):
    """Joint origins, axes, limits and the fixed tail of the derived URDF (cached per path)."""
    import yourdfpy

    u = yourdfpy.URDF.load(path, build_scene_graph=False, load_meshes=False)
    joints = {j.name: j for j in u.robot.joints}
    origins, axes, lower, upper, vel, eff = [], [], [], [], [], []
    for name in _urdf.ARM_JOINTS:
        j = joints[name]
        origins.append(np.asarray(j.origin, dtype=float))
        a = np.asarray(j.axis, dtype=float)
        axes.append(a / np.linalg.norm(a))
        lower.append(j.limit.lower)
        upper.append(j.limit.upper)
        vel.append(j.limit.velocity)
        eff.append(j.limit.effort)
    by_child = {j.child: j for j in u.robot.joints}
    rest = np.eye(4)
    link = _urdf.GRIPPER_LINK
    last = joints[_urdf.ARM_JOINTS[-1]].child
    chain = []
    while link != last:
        j = by_child[link]
        chain.append(np.asarray(j.origin, dtype=float))
        link = j.parent
    for t in reversed(chain):
        rest = rest @ t
    arr = lambda v: np.asarray(v, dtype=float)  # noqa: E731
    return arr(origins), arr(axes), arr(lower), arr(upper), arr(vel), arr(eff), rest


__all__ = ["KinematicChain", "IKResult", "FLANGE_IN_GRIPPER", "FastIK", "fast_ik", "fk_batch", "fk_matrices",
           "pose_errors", "pose_matrix"]
