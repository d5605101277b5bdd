"""The passive elastic spoon: in the arm's hand, or on a driven holder.

A throw of the task holds the spoon in the Talos arm's hand: its links are
part of the arm's URDF (:func:`spoon_links_xml`, loaded by
:mod:`~kinpractice.tasks.throwing.arm_body`), the handle fixed to the gripper,
the cup on the passive hinge below. :class:`Spoon` is the same spoon on a
six-joint holder that follows a given tool path without an arm
(:func:`~kinpractice.tasks.throwing.scene.simulate_throw` without a joint
path; the tests of the spoon and the ball's flight use it).

The holder spoon is one pybullet multibody with a fixed base at the world origin:

    base -> px, py, pz (prismatic, world x, y, z)
         -> ry, rx, rz (revolute, intrinsic Y-X-Z Euler angles)
         -> handle (fixed joint; orientation offset ``R_ref``)
         -> cup (revolute hinge about the handle's y axis, passive)

The six holder joints are the "hand": they are driven by pybullet's joint
motors (POSITION_CONTROL with a feed-forward velocity: constraints solved
together with the contacts) so that the handle follows a given tool pose. Because the holder joints are constraints and not state
resets, the accelerations of the hand reach the cup through the hinge reaction
and the cup lags and whips as a flexible spoon does; resetting states instead
would keep the hinge's relative velocity and lose exactly that effect.
On the holder the spoon's physics does not depend on an arm: the holder
reproduces the given tool pose over time.

Spoon frame S (the tool frame of the throw): origin at the grip point, the
handle along +x_S, the cup's opening towards +z_S, the hinge axis along y_S.

The hinge carries a torsional spring-damper applied as joint torque every
step (pybullet's default joint motor is disabled first with
``VELOCITY_CONTROL, force=0``):

    tau_hinge = -k (phi - phi_0) - c dphi      (N m)

with ``phi`` the hinge angle (rad, positive rotates the cup about +y_S, i.e.
bends its front end downwards). The torque is evaluated explicitly from the
state at the start of the step; this is stable while
``omega_n * dt = sqrt(k / I) * dt`` is well below 1 (checked in
:class:`SpoonSpec`) and ``c * dt / I`` is well below 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinpractice.primitives.quaternion import matrices_from_wxyz, wxyz_from_xyzw, xyzw_from_wxyz

#: Stability margin: ``sqrt(k / I_unloaded) * dt`` must stay below this.
MAX_OMEGA_DT = 0.35


@dataclass(frozen=True)
class SpoonSpec:
    """Geometry, masses and hinge spring of the spoon (SI units).

    The defaults are a soft plastic spoon: a 20 cm, 60 g handle and an 8 x 7 cm,
    40 g cup on the hinge. Cup inertia about the hinge I = 8.5e-5 kg m^2
    (1.4e-4 with the ball); k = 0.3 N m/rad gives sqrt(k/I) = 59 rad/s
    (9.4 Hz) empty and 46 rad/s (7.3 Hz) loaded, so sqrt(k/I) dt = 0.25 at
    dt = 1/240 s; c = 1.5e-3 N m s/rad is a damping ratio of 0.15 empty and
    0.11 loaded (c dt / I = 0.07); the ball makes the cup sag by 0.085 rad (4.9 deg).

    Attributes
    ----------
    handle_length_m : float
        Grip point to hinge, along +x_S.
    handle_mass_kg : float
        Handle mass (a 2 x 1 cm bar).
    cup_half_extents_m : tuple
        Half extents (x, y, z) of the cup's floor plate; the plate starts at the hinge.
    lip_height_m : float
        Height of the four lips above the plate top (they keep the ball in the cup
        while the spoon is carried; the ball leaves over the front lip).
    cup_mass_kg : float
        Cup mass (plate and lips), centre of mass at the plate centre.
    stiffness_nm_per_rad : float
        Torsional spring stiffness k of the hinge, N m / rad.
    damping_nms_per_rad : float
        Torsional damping c of the hinge, N m s / rad.
    rest_angle_rad : float
        Spring rest angle phi_0 (0: the cup in line with the handle).
    elastic : bool
        False welds the cup to the handle (a rigid spoon of the same geometry and mass).
    """

    handle_length_m: float = 0.20
    handle_mass_kg: float = 0.06
    cup_half_extents_m: tuple[float, float, float] = (0.040, 0.035, 0.003)
    lip_height_m: float = 0.010
    cup_mass_kg: float = 0.04
    stiffness_nm_per_rad: float = 0.30
    damping_nms_per_rad: float = 1.5e-3
    rest_angle_rad: float = 0.0
    elastic: bool = True

    def __post_init__(self) -> None:
        for name in ("handle_length_m", "handle_mass_kg", "cup_mass_kg", "lip_height_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SpoonSpec.{name} must be > 0, got {getattr(self, name)}")
        if len(self.cup_half_extents_m) != 3 or min(self.cup_half_extents_m) <= 0:
            raise ValueError(f"cup_half_extents_m must be 3 positive half extents, got {self.cup_half_extents_m}")
        if self.stiffness_nm_per_rad <= 0 or self.damping_nms_per_rad < 0:
            raise ValueError(
                "the hinge needs stiffness > 0 N m/rad and damping >= 0 N m s/rad, got "
                f"{self.stiffness_nm_per_rad}, {self.damping_nms_per_rad}"
            )

    @property
    def cup_com_m(self) -> np.ndarray:
        """Cup centre of mass in the hinge frame (plate centre), metres."""
        ax = self.cup_half_extents_m[0]
        return np.array([ax, 0.0, 0.0])

    @property
    def cup_inertia_diag(self) -> np.ndarray:
        """Principal inertia of the cup plate about its centre of mass, kg m^2 (solid box)."""
        a, b, c = (2.0 * h for h in self.cup_half_extents_m)
        m = self.cup_mass_kg
        return m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])

    @property
    def hinge_inertia_kg_m2(self) -> float:
        """Cup inertia about the hinge axis (y_S), kg m^2 (parallel-axis theorem)."""
        d = self.cup_com_m
        return float(self.cup_inertia_diag[1] + self.cup_mass_kg * (d[0] ** 2 + d[2] ** 2))

    def natural_frequency_rad_s(self, extra_inertia_kg_m2: float = 0.0) -> float:
        """Undamped hinge frequency ``sqrt(k / I)``, rad/s (``extra_inertia`` e.g. for the ball)."""
        return float(np.sqrt(self.stiffness_nm_per_rad / (self.hinge_inertia_kg_m2 + extra_inertia_kg_m2)))

    def check_timestep(self, timestep_s: float) -> None:
        """Raise ValueError unless the explicit spring torque is stable at ``timestep_s``."""
        if not self.elastic:
            return
        wdt = self.natural_frequency_rad_s() * timestep_s
        cdt = self.damping_nms_per_rad * timestep_s / self.hinge_inertia_kg_m2
        if wdt > MAX_OMEGA_DT or cdt > MAX_OMEGA_DT:
            raise ValueError(
                f"spoon hinge too stiff for dt={timestep_s:g} s: sqrt(k/I)*dt={wdt:.3f}, c*dt/I={cdt:.3f} "
                f"(both must be <= {MAX_OMEGA_DT}); lower the stiffness or the time step"
            )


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


#: Holder joint indices (px, py, pz, ry, rx, rz), handle link and cup link in the multibody.
HOLDER_JOINTS = (0, 1, 2, 3, 4, 5)
HANDLE_LINK = 6
CUP_LINK = 7
_HOLDER_MASS_KG = 1e-3
_HOLDER_INERTIA = (1e-6, 1e-6, 1e-6)


def euler_from_matrices(rel: np.ndarray) -> np.ndarray:
    """Holder angles (ry, rx, rz) for rotations ``rel`` (T, 3, 3), unwrapped over time.

    ``rel = Ry(ry) Rx(rx) Rz(rz)`` (intrinsic Y-X-Z, the holder's joint order).
    The decomposition is singular at ``|rx| = pi/2``; callers check
    :func:`max_holder_tilt_rad`.
    """
    return np.unwrap(yxz_angles_from_matrices(rel), axis=0)


def holder_angles(reference_quat_wxyz, positions_m: np.ndarray, quats_wxyz: np.ndarray) -> np.ndarray:
    """Holder joint positions (T, 6) of spoon-frame poses: x, y, z in metres, then ry, rx, rz in radians.

    The angles decompose ``R(q) R_ref^T`` (:func:`euler_from_matrices`), ``R_ref``
    the orientation at holder angles 0.
    """
    r_ref_t = matrices_from_wxyz(np.asarray(reference_quat_wxyz, dtype=float)).T
    rel = matrices_from_wxyz(quats_wxyz) @ r_ref_t
    return np.concatenate([np.asarray(positions_m, float), euler_from_matrices(rel)], axis=1)


class Spoon:
    """The spoon multibody in one pybullet client, with its hinge spring and holder drive.

    Parameters
    ----------
    client : pybullet_utils.bullet_client.BulletClient
        The world's client.
    spec : SpoonSpec
    reference_quat_wxyz : array (4,)
        Orientation ``R_ref`` of the spoon frame at holder angles 0 (the start
        orientation of the throw keeps the Euler angles small).
    start_position_m, start_quat_wxyz : arrays
        Initial pose of the spoon frame S.
    with_visuals : bool
        Give the handle and cup visual shapes (pictures only; physics never uses them).
    start_holder_q : array (6,), optional
        ``holder_angles`` of the start pose when the caller has it already.
    """

    def __init__(self, client, spec: SpoonSpec, reference_quat_wxyz, start_position_m, start_quat_wxyz,
                 timestep_s: float, with_visuals: bool = True, start_holder_q=None):
        spec.check_timestep(timestep_s)
        self._dt = float(timestep_s)
        self.client = client
        #: Holder motor settings of :meth:`drive` (force bound N / N m, position and velocity gains).
        self.position_control = client.POSITION_CONTROL
        self.motor_forces = [500.0] * 6
        self.motor_position_gains = [0.5] * 6
        self.motor_velocity_gains = [1.0] * 6
        self.spec = spec
        self.reference_quat_wxyz = np.asarray(reference_quat_wxyz, dtype=float)
        self.body_id = self._build(with_visuals)
        c = client
        # pybullet damps every body by default (0.04); the spoon's damping is the hinge's alone.
        # (Damping is a property of the whole multibody; the inertias are per link.)
        c.changeDynamics(self.body_id, -1, linearDamping=0.0, angularDamping=0.0)
        self.configure_inertia()
        c.changeDynamics(self.body_id, HANDLE_LINK, lateralFriction=0.6)
        c.changeDynamics(self.body_id, CUP_LINK, lateralFriction=0.6, restitution=0.0, rollingFriction=0.0)
        # The hinge is passive: the default velocity motor would hold it rigid.
        c.setJointMotorControl2(self.body_id, CUP_LINK, c.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)
        if start_holder_q is None:
            start_holder_q = self.holder_angles(np.asarray(start_position_m, float)[None],
                                                np.asarray(start_quat_wxyz, float)[None])[0]
        self.reset(start_holder_q)

    def reset(self, start_holder_q) -> None:
        """Put the spoon at rest at holder angles ``start_holder_q`` (6,), the hinge at its rest angle.

        The whole state a throw changes (joint positions and velocities); the
        motor settings are set again by every throw before its first step.
        """
        c = self.client
        for j, v in zip(HOLDER_JOINTS, np.asarray(start_holder_q, dtype=float)):
            c.resetJointState(self.body_id, j, float(v), 0.0)
        if self.spec.elastic:
            c.resetJointState(self.body_id, CUP_LINK, float(self.spec.rest_angle_rad), 0.0)

    # -- construction -------------------------------------------------------
    def _build(self, with_visuals: bool = True) -> int:
        c = self.client
        s = self.spec
        hx, hy, hz = s.cup_half_extents_m
        half_len = 0.5 * s.handle_length_m
        # A client that keeps shapes between worlds (the throw session) builds them once.
        cached = getattr(type(c), "cached_shape", None)
        shape = (lambda key, make: cached(c, key, make)) if cached is not None else (lambda key, make: make())
        handle_col = shape(("spoon_handle", half_len), lambda: c.createCollisionShape(
            c.GEOM_BOX, halfExtents=[half_len, 0.01, 0.005], collisionFramePosition=[half_len, 0.0, 0.0]))
        handle_vis = c.createVisualShape(c.GEOM_BOX, halfExtents=[half_len, 0.01, 0.005],
                                         visualFramePosition=[half_len, 0.0, 0.0],
                                         rgbaColor=[0.55, 0.35, 0.2, 1]) if with_visuals else -1
        lip_h = 0.5 * s.lip_height_m
        lip_t = 0.002
        z_lip = hz + lip_h
        # Plate, back lip, front lip, two side lips (all in the hinge frame).
        half = [[hx, hy, hz], [lip_t, hy, lip_h], [lip_t, hy, lip_h], [hx, lip_t, lip_h], [hx, lip_t, lip_h]]
        pos = [[hx, 0, 0], [lip_t, 0, z_lip], [2 * hx - lip_t, 0, z_lip], [hx, hy - lip_t, z_lip],
               [hx, -(hy - lip_t), z_lip]]
        n = len(half)
        cup_col = shape(("spoon_cup", tuple(s.cup_half_extents_m), s.lip_height_m), lambda: c.createCollisionShapeArray(
            [c.GEOM_BOX] * n, halfExtents=half, collisionFramePositions=pos))
        cup_vis = c.createVisualShapeArray([c.GEOM_BOX] * n, halfExtents=half, visualFramePositions=pos,
                                           rgbaColors=[[0.75, 0.75, 0.8, 1]] * n) if with_visuals else -1
        hinge_type = c.JOINT_REVOLUTE if s.elastic else c.JOINT_FIXED
        ident = [0, 0, 0, 1]
        ref_xyzw = list(xyzw_from_wxyz(self.reference_quat_wxyz))
        handle_inertia_frame = [half_len, 0.0, 0.0]
        return c.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=-1,
            basePosition=[0, 0, 0],
            linkMasses=[_HOLDER_MASS_KG] * 6 + [s.handle_mass_kg, s.cup_mass_kg],
            linkCollisionShapeIndices=[-1] * 6 + [handle_col, cup_col],
            linkVisualShapeIndices=[-1] * 6 + [handle_vis, cup_vis],
            linkPositions=[[0, 0, 0]] * 7 + [[s.handle_length_m, 0, 0]],
            linkOrientations=[ident] * 6 + [ref_xyzw, ident],
            linkInertialFramePositions=[[0, 0, 0]] * 6 + [handle_inertia_frame, list(s.cup_com_m)],
            linkInertialFrameOrientations=[ident] * 8,
            linkParentIndices=[0, 1, 2, 3, 4, 5, 6, 7],
            linkJointTypes=[c.JOINT_PRISMATIC] * 3 + [c.JOINT_REVOLUTE] * 3 + [c.JOINT_FIXED, hinge_type],
            linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 0, 1], [0, 0, 1], [0, 1, 0]],
            flags=0,
        )

    def configure_inertia(self) -> None:
        """Set the link inertias explicitly (createMultiBody derives them from the shapes otherwise)."""
        c = self.client
        for j in HOLDER_JOINTS:
            c.changeDynamics(self.body_id, j, localInertiaDiagonal=list(_HOLDER_INERTIA))
        l = self.spec.handle_length_m
        m = self.spec.handle_mass_kg
        c.changeDynamics(self.body_id, HANDLE_LINK,
                         localInertiaDiagonal=[m * (0.02**2 + 0.01**2) / 12, m * (l**2 + 0.01**2) / 12,
                                               m * (l**2 + 0.02**2) / 12])
        c.changeDynamics(self.body_id, CUP_LINK, localInertiaDiagonal=list(self.spec.cup_inertia_diag))

    # -- kinematics -----------------------------------------------------------
    def holder_angles(self, positions_m: np.ndarray, quats_wxyz: np.ndarray) -> np.ndarray:
        """Holder joint positions (T, 6): x, y, z in metres, then ry, rx, rz in radians."""
        return holder_angles(self.reference_quat_wxyz, positions_m, quats_wxyz)

    # -- per-step -------------------------------------------------------------
    def drive(self, target_q, target_qd) -> None:
        """Servo the holder joints to ``target_q`` (at the end of this step) with feed-forward ``target_qd``.

        pybullet's POSITION_CONTROL motor is a velocity constraint solved with the
        contacts, ``v_target = kp (q* - q) / dt + kd (qd* - qd)`` (kp = 0.5, kd = 1):
        the feed-forward carries the motion and the position term removes drift.
        The force bound (500 N / N m) is far above what the 0.15 kg spoon needs,
        so the holder is effectively kinematic.
        """
        self.client.setJointMotorControlArray(
            self.body_id, HOLDER_JOINTS, self.position_control, targetPositions=target_q,
            targetVelocities=target_qd, forces=self.motor_forces, positionGains=self.motor_position_gains,
            velocityGains=self.motor_velocity_gains)

    def apply_spring(self) -> float:
        """Apply the hinge spring-damper torque (N m) for this step; returns the hinge angle (rad)."""
        if not self.spec.elastic:
            return 0.0
        c = self.client
        phi, dphi = c.getJointState(self.body_id, CUP_LINK)[:2]
        s = self.spec
        tau = -s.stiffness_nm_per_rad * (phi - s.rest_angle_rad) - s.damping_nms_per_rad * dphi
        c.setJointMotorControl2(self.body_id, CUP_LINK, c.TORQUE_CONTROL, force=float(tau))
        return float(phi)

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Current pose of the spoon frame S: position (m) and unit quaternion (w, x, y, z)."""
        st = self.client.getLinkState(self.body_id, HANDLE_LINK, computeForwardKinematics=1)
        return np.asarray(st[4]), wxyz_from_xyzw(np.asarray(st[5]))

    def cup_centre(self) -> np.ndarray:
        """World position (m) of the cup plate centre's top surface (where the ball rests)."""
        st = self.client.getLinkState(self.body_id, CUP_LINK, computeForwardKinematics=1)
        pos, orn = np.asarray(st[4]), np.asarray(st[5])
        rot = np.asarray(self.client.getMatrixFromQuaternion(orn)).reshape(3, 3)
        hx, _, hz = self.spec.cup_half_extents_m
        return pos + rot @ np.array([hx, 0.0, hz])


# ---------------------------------------------------------------------------- the spoon in the hand
#: Names of the spoon's links and joints when it is part of the arm's URDF (:func:`arm_with_spoon_urdf_text`).
SPOON_GRIP_JOINT = "spoon_grip_joint"
SPOON_HANDLE_LINK = "spoon_handle_link"
SPOON_HINGE_JOINT = "spoon_hinge_joint"
SPOON_CUP_LINK = "spoon_cup_link"


def _origin_xml(t: np.ndarray) -> str:
    """``<origin>`` of a 4x4 transform (URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)).

    At pitch = +-pi/2 (the spoon's grip is one) only yaw -+ roll is defined: roll is
    set to 0 and the yaw taken from the remaining entries.
    """
    r = np.asarray(t, dtype=float)[:3, :3]
    pitch = float(np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0])))
    if np.hypot(r[0, 0], r[1, 0]) > 1e-9:
        roll, yaw = float(np.arctan2(r[2, 1], r[2, 2])), float(np.arctan2(r[1, 0], r[0, 0]))
    else:
        roll, yaw = 0.0, float(np.arctan2(-r[0, 1], r[1, 1]))
    rpy = (roll, pitch, yaw)
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    back = np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])
    if not np.allclose(back, r, atol=1e-12):
        raise ValueError(f"not a rotation matrix: {r.tolist()}")
    xyz = " ".join(repr(float(v)) for v in t[:3, 3])
    return f'<origin xyz="{xyz}" rpy="{" ".join(repr(float(v)) for v in rpy)}"/>'


def _box_xml(tag: str, centre_m, size_m) -> str:
    xyz = " ".join(repr(float(v)) for v in centre_m)
    size = " ".join(repr(float(v)) for v in size_m)
    return f'<{tag}><origin xyz="{xyz}" rpy="0 0 0"/><geometry><box size="{size}"/></geometry></{tag}>'


def _inertial_xml(mass_kg: float, com_m, diag_kg_m2) -> str:
    xyz = " ".join(repr(float(v)) for v in com_m)
    ixx, iyy, izz = (repr(float(v)) for v in diag_kg_m2)
    return (f'<inertial><origin xyz="{xyz}" rpy="0 0 0"/><mass value="{float(mass_kg)!r}"/>'
            f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>')


def spoon_links_xml(spec: SpoonSpec, parent_link: str, spoon_in_parent: np.ndarray, with_visuals: bool) -> str:
    """URDF links and joints of the spoon held by ``parent_link`` (the spoon frame S at ``spoon_in_parent``).

    The handle is rigidly fixed to the hand (a fixed joint); the cup hangs on
    the hinge about y_S (``continuous``, no limits, zero URDF damping: the
    spring-damper is the torque of the hinge applied every step, see the module
    docstring). Geometry, masses and inertias are those of the holder spoon
    (:class:`Spoon`), so the two carry the ball alike.
    """
    s = spec
    hx, hy, hz = s.cup_half_extents_m
    half_len = 0.5 * s.handle_length_m
    l, m = s.handle_length_m, s.handle_mass_kg
    handle_diag = (m * (0.02**2 + 0.01**2) / 12, m * (l**2 + 0.01**2) / 12, m * (l**2 + 0.02**2) / 12)
    lip_h, lip_t = 0.5 * s.lip_height_m, 0.002
    z_lip = hz + lip_h
    boxes = [([hx, 0, 0], [hx, hy, hz]), ([lip_t, 0, z_lip], [lip_t, hy, lip_h]),
             ([2 * hx - lip_t, 0, z_lip], [lip_t, hy, lip_h]), ([hx, hy - lip_t, z_lip], [hx, lip_t, lip_h]),
             ([hx, -(hy - lip_t), z_lip], [hx, lip_t, lip_h])]
    handle_box = ([half_len, 0.0, 0.0], [half_len, 0.01, 0.005])
    tags = ("collision", "visual") if with_visuals else ("collision",)

    def geoms(pairs):
        return "".join(_box_xml(tag, c, 2.0 * np.asarray(h)) for tag in tags for c, h in pairs)

    hinge_type = "continuous" if s.elastic else "fixed"
    hinge_axis = '<axis xyz="0 1 0"/><dynamics damping="0" friction="0"/>' if s.elastic else ""
    hinge = np.eye(4)
    hinge[0, 3] = s.handle_length_m
    return (
        f'<link name="{SPOON_HANDLE_LINK}">{_inertial_xml(m, [half_len, 0, 0], handle_diag)}'
        f'{geoms([handle_box])}</link>'
        f'<joint name="{SPOON_GRIP_JOINT}" type="fixed"><parent link="{parent_link}"/>'
        f'<child link="{SPOON_HANDLE_LINK}"/>{_origin_xml(np.asarray(spoon_in_parent, dtype=float))}</joint>'
        f'<link name="{SPOON_CUP_LINK}">{_inertial_xml(s.cup_mass_kg, s.cup_com_m, s.cup_inertia_diag)}'
        f'{geoms(boxes)}</link>'
        f'<joint name="{SPOON_HINGE_JOINT}" type="{hinge_type}"><parent link="{SPOON_HANDLE_LINK}"/>'
        f'<child link="{SPOON_CUP_LINK}"/>{_origin_xml(hinge)}{hinge_axis}</joint>'
    )
