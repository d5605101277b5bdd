"""The 7-DoF left arm of Talos in a :class:`~kinpractice.sim.world.World`.

Loaded from the derived URDF (:mod:`kinpractice.sim.urdf`) with
``URDF_USE_INERTIA_FROM_FILE``, a fixed torso base, fixed links not merged
(the wrist F/T joint stays) and self-collision off. Joint order everywhere is
``arm_left_1_joint ... arm_left_7_joint``; angles in radians, velocities in
rad/s, torques in N m.

Control modes (applied by a pre-step hook of the world, so ``world.step()``
always runs the current controller):

``"position"``
    pybullet joint motors (``POSITION_CONTROL``, an implicit PD solved inside
    the constraint solver, stable at high gains) track the commanded
    (q, qd), each motor's force capped at the URDF effort limit.
``"compliant"``
    motors released; every step the joints get gravity-compensation torques
    ``tau = g(q) + J_c^T (-m_p * gravity) - D qd`` (model gravity from
    ``calculateInverseDynamics(q, 0, 0)``, an optional payload model ``m_p`` at
    ``c``, and a small viscous damping ``D``), clipped to the effort limits.
    The arm then moves only when pushed (kinesthetic guiding).
"""

from __future__ import annotations

import gc
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kinpractice.primitives.quaternion import (
    quaternion_from_matrix,
    wxyz_from_xyzw,
    xyzw_from_wxyz,
)
from kinpractice.sim import urdf as _urdf
from kinpractice.sim.kinematics import FLANGE_IN_GRIPPER, IKResult, KinematicChain, pose_matrix, quat_from_rotation
from kinpractice.sim.world import World

#: Start configuration: elbow bent 90 deg, flange about (0.51, 0.35, -0.01) m from
#: torso_2_link, approach axis (flange z) pointing forward (+x), flange x up.
Q_HOME = np.array([0.0, 0.2, 0.0, -1.57, 0.0, 0.0, 0.0])

#: Default compliant-mode viscous damping, N m s / rad: light, so a push moves the
#: arm freely, yet it stops null-space drift. The torque is explicit (computed from
#: the last step's velocity), so D must stay well below I / dt for the wrist's
#: small inertia (about 0.005 kg m^2 / (1/240 s) = 1.2 N m s / rad).
COMPLIANT_DAMPING = np.full(7, 0.1)

#: Default position-control gains (pybullet motor positionGain / velocityGain, dimensionless).
POSITION_GAIN = 0.3
VELOCITY_GAIN = 1.0


class TrajectoryLimitError(ValueError):
    """A commanded joint trajectory leaves the joint position or velocity limits."""


@dataclass
class TrackResult:
    """What :meth:`Arm.track` executed, sampled after every physics step.

    Attributes
    ----------
    t : ndarray (n,)
        Time since the start of the trajectory, seconds.
    q_des, qd_des : ndarray (n, 7)
        Commanded joint angles (rad) and velocities (rad/s).
    q, qd : ndarray (n, 7)
        Measured joint angles and velocities.
    stopped_early : bool
        True if ``on_step`` asked to stop.
    """

    t: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    stopped_early: bool = False

    @property
    def max_error_rad(self) -> float:
        """Largest absolute joint tracking error, radians."""
        return float(np.max(np.abs(self.q - self.q_des))) if len(self.t) else 0.0


class Arm:
    """The loaded Talos left arm.

    Parameters
    ----------
    world : World
    base_position_m : array (3,)
        World position of torso_2_link (the fixed base), metres.
    base_quat_wxyz : array (4,)
        World orientation of torso_2_link, (w, x, y, z).
    q_init : array (7,), optional
        Initial joint angles (radians); :data:`Q_HOME` if None.
    urdf_path : str or Path, optional
        The arm's URDF; the derived left arm (:func:`kinpractice.sim.urdf.left_arm_urdf_path`)
        if None. Another file must hold the same arm joints and links, with
        whatever it adds distal of the gripper (e.g. a tool fixed to the hand).
        A file whose fixed links below the wrist are merged into
        ``arm_left_7_link`` has no wrist F/T joint and no gripper link: then
        ``ft_joint_index`` and ``gripper_link_index`` are None and the F/T
        sensor, the physics-state flange pose and :meth:`attach_tool` are unavailable.
    visuals : bool
        Load the links' visual meshes (False: no camera will draw the arm; the
        URDF loads in half the time, 9 instead of 19 ms measured, with the same
        collision shapes and inertias, so the same physics).

    Attributes
    ----------
    body_id : int
    joint_names : tuple of str
    joint_indices : list of int
        pybullet joint indices of the 7 arm joints.
    lower, upper : ndarray (7,)
        Joint limits, radians (from the URDF).
    velocity_limits : ndarray (7,)
        rad/s (URDF).
    effort_limits : ndarray (7,)
        N m (URDF).
    ft_joint_index : int
        pybullet index of ``wrist_left_ft_joint`` (sensor enabled).
    gripper_link_index : int
        pybullet link index of ``gripper_left_base_link``; the flange is fixed to it.
    chain : KinematicChain
        Pure-numpy kinematics with this arm's base pose (tool frame = flange).
    """

    def __init__(
        self,
        world: World,
        base_position_m=(0.0, 0.0, 1.0),
        base_quat_wxyz=(1.0, 0.0, 0.0, 0.0),
        q_init=None,
        urdf_path=None,
        visuals: bool = True,
    ):
        self.world = world
        c = world.client
        self._c = c
        self.base_position_m = np.asarray(base_position_m, dtype=float)
        self.base_quat_wxyz = np.asarray(base_quat_wxyz, dtype=float)
        path = str(_urdf.left_arm_urdf_path() if urdf_path is None else urdf_path)
        self.body_id = c.loadURDF(
            path,
            basePosition=self.base_position_m.tolist(),
            baseOrientation=xyzw_from_wxyz(self.base_quat_wxyz).tolist(),
            useFixedBase=True,
            flags=c.URDF_USE_INERTIA_FROM_FILE | (0 if visuals else c.URDF_IGNORE_VISUAL_SHAPES),
        )
        self._link_index: dict[str, int] = {}
        self._joint_index: dict[str, int] = {}
        for j in range(c.getNumJoints(self.body_id)):
            info = c.getJointInfo(self.body_id, j)
            self._joint_index[info[1].decode()] = j
            self._link_index[info[12].decode()] = j
        self.joint_names = _urdf.ARM_JOINTS
        self.joint_indices = [self._joint_index[n] for n in self.joint_names]
        infos = [c.getJointInfo(self.body_id, j) for j in self.joint_indices]
        self.lower = np.array([i[8] for i in infos])
        self.upper = np.array([i[9] for i in infos])
        self.effort_limits = np.array([i[10] for i in infos])
        self.velocity_limits = np.array([i[11] for i in infos])
        self.ft_joint_index = self._joint_index.get(_urdf.FT_JOINT)
        self.gripper_link_index = self._link_index.get(_urdf.GRIPPER_LINK)
        if self.ft_joint_index is not None:
            c.enableJointForceTorqueSensor(self.body_id, self.ft_joint_index, enableSensor=True)
        # No velocity-dependent damping beyond the URDF joint damping: the
        # F/T and guiding tests compare against the undamped dynamics.
        for j in range(-1, c.getNumJoints(self.body_id)):
            c.changeDynamics(self.body_id, j, linearDamping=0.0, angularDamping=0.0)
        self.chain = KinematicChain(base_in_world=pose_matrix(self.base_position_m, self.base_quat_wxyz))
        self.dof = 7
        self.position_gain = POSITION_GAIN
        self.velocity_gain = VELOCITY_GAIN
        self.compliant_damping = COMPLIANT_DAMPING.copy()
        self._payload_mass_kg = 0.0
        self._payload_com_in_flange = np.zeros(3)
        self._mode = "position"
        self.tools: list[tuple[int, int]] = []  # (body_id, constraint_id)
        world.add_pre_step(self._control)
        q0 = Q_HOME if q_init is None else q_init
        self.reset(q0)

    # ------------------------------------------------------------------ state
    def reset(self, q, qd=None) -> None:
        """Set joint angles (rad) and velocities (rad/s) instantly and hold ``q`` in position mode."""
        q = self._check_vec(q, "q")
        if np.any(q < self.lower - 1e-9) or np.any(q > self.upper + 1e-9):
            raise ValueError(f"reset q={np.round(q, 4).tolist()} is outside the joint limits")
        qd = np.zeros(7) if qd is None else self._check_vec(qd, "qd")
        for j, a, v in zip(self.joint_indices, q, qd):
            self._c.resetJointState(self.body_id, j, float(a), float(v))
        self._mode = "position"
        self.command_position(q, qd)

    def joint_positions(self) -> np.ndarray:
        """Current joint angles, radians (7,)."""
        return np.array([s[0] for s in self._c.getJointStates(self.body_id, self.joint_indices)])

    def joint_velocities(self) -> np.ndarray:
        """Current joint velocities, rad/s (7,)."""
        return np.array([s[1] for s in self._c.getJointStates(self.body_id, self.joint_indices)])

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q in rad, qd in rad/s), each (7,)."""
        states = self._c.getJointStates(self.body_id, self.joint_indices)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def link_index(self, link_name: str) -> int:
        """pybullet link index of a link of the derived URDF (e.g. ``"wrist_left_ft_link"``)."""
        if link_name not in self._link_index:
            raise ValueError(f"no link {link_name!r} in the arm; links: {sorted(self._link_index)}")
        return self._link_index[link_name]

    def link_pose(self, link_name: str) -> tuple[np.ndarray, np.ndarray]:
        """Current world pose of a link's URDF frame: (position m, quaternion (w, x, y, z))."""
        s = self._c.getLinkState(self.body_id, self.link_index(link_name), computeForwardKinematics=True)
        return np.array(s[4]), wxyz_from_xyzw(np.array(s[5]))

    def link_matrix(self, link_name: str) -> np.ndarray:
        """Current world transform (4, 4) of a link's URDF frame."""
        s = self._c.getLinkState(self.body_id, self.link_index(link_name), computeForwardKinematics=True)
        t = np.eye(4)
        t[:3, :3] = np.reshape(self._c.getMatrixFromQuaternion(s[5]), (3, 3))
        t[:3, 3] = s[4]
        return t

    def flange_matrix(self) -> np.ndarray:
        """Current world transform (4, 4) of the flange (physics state, not the model)."""
        return self.link_matrix(_urdf.GRIPPER_LINK) @ FLANGE_IN_GRIPPER

    def fk(self, q=None) -> tuple[np.ndarray, np.ndarray]:
        """Flange pose (position m, quaternion (w, x, y, z)) in the world.

        With ``q=None`` it is read from the physics state (pybullet link state);
        with ``q`` it is computed by the numpy chain without touching the simulation.
        """
        if q is None:
            t = self.flange_matrix()
            return t[:3, 3].copy(), quat_from_rotation(t[:3, :3])
        return self.chain.fk(q)

    def flange_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Current linear (m/s, at the flange origin) and angular (rad/s) velocity, world frame."""
        q, qd = self.joint_state()
        v = self.chain.jacobian(q) @ qd
        return v[:3], v[3:]

    # ------------------------------------------------------------ kinematics
    def jacobian(self, q=None) -> np.ndarray:
        """Geometric Jacobian (6, 7) of the flange in the world frame at ``q`` (current if None)."""
        return self.chain.jacobian(self.joint_positions() if q is None else q)

    def point_jacobian(self, point_in_flange_m, q=None) -> np.ndarray:
        """Jacobian (6, 7) of a point fixed in the flange frame (metres), world frame.

        ``J_v(p') = J_v(p) - [p' - p]_x J_w`` (rigid-body velocity transfer).
        """
        q = self.joint_positions() if q is None else np.asarray(q, dtype=float)
        frames = self.chain.joint_frames(q)
        t = frames[7]
        j = self.chain.jacobian(q)
        d = t[:3, :3] @ np.asarray(point_in_flange_m, dtype=float)
        skew = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
        out = j.copy()
        out[:3] -= skew @ j[3:]
        return out

    def ik(self, position, quat_wxyz=None, q_init=None, **kwargs) -> IKResult:
        """Flange IK (see :meth:`KinematicChain.ik`); seeds from the current state if ``q_init`` is None."""
        return self.chain.ik(position, quat_wxyz, self.joint_positions() if q_init is None else q_init, **kwargs)

    def ik_path(self, positions, quats_wxyz=None, q_init=None, **kwargs):
        """Flange IK along a path (see :meth:`KinematicChain.ik_path`)."""
        return self.chain.ik_path(positions, quats_wxyz, self.joint_positions() if q_init is None else q_init, **kwargs)

    # --------------------------------------------------------------- control
    @property
    def mode(self) -> str:
        """``"position"`` or ``"compliant"``."""
        return self._mode

    def command_position(self, q, qd=None) -> None:
        """Position mode: motors track ``q`` (rad) with feed-forward velocity ``qd`` (rad/s)."""
        q = self._check_vec(q, "q")
        qd = np.zeros(7) if qd is None else self._check_vec(qd, "qd")
        self._mode = "position"
        self._c.setJointMotorControlArray(
            self.body_id,
            self.joint_indices,
            self._c.POSITION_CONTROL,
            targetPositions=q.tolist(),
            targetVelocities=qd.tolist(),
            forces=self.effort_limits.tolist(),
            positionGains=[self.position_gain] * 7,
            velocityGains=[self.velocity_gain] * 7,
        )

    def hold(self) -> None:
        """Position mode holding the current joint angles."""
        self.command_position(self.joint_positions())

    def set_compliant(self, damping_nms_rad=None) -> None:
        """Switch to gravity-compensated compliant mode (see module docstring).

        Parameters
        ----------
        damping_nms_rad : float or array (7,), optional
            Viscous joint damping D in N m s / rad (default :data:`COMPLIANT_DAMPING`).
        """
        if damping_nms_rad is not None:
            d = np.broadcast_to(np.asarray(damping_nms_rad, dtype=float), (7,)).copy()
            if np.any(d < 0):
                raise ValueError(f"damping must be >= 0 N m s/rad, got {d.tolist()}")
            self.compliant_damping = d
        # Release the motors: a velocity motor with zero max force does nothing.
        self._c.setJointMotorControlArray(
            self.body_id, self.joint_indices, self._c.VELOCITY_CONTROL, targetVelocities=[0.0] * 7, forces=[0.0] * 7
        )
        self._mode = "compliant"

    def set_payload(self, mass_kg: float, com_in_flange_m=(0.0, 0.0, 0.0)) -> None:
        """Payload model used by compliant-mode gravity compensation (a tool's mass and centre of mass)."""
        if mass_kg < 0:
            raise ValueError(f"payload mass must be >= 0 kg, got {mass_kg}")
        self._payload_mass_kg = float(mass_kg)
        self._payload_com_in_flange = np.asarray(com_in_flange_m, dtype=float).reshape(3)

    def gravity_torques(self, q=None) -> np.ndarray:
        """Joint torques (N m) that hold the arm (and the payload model) static at ``q``."""
        q = self.joint_positions() if q is None else self._check_vec(q, "q")
        tau = np.array(self._c.calculateInverseDynamics(self.body_id, q.tolist(), [0.0] * 7, [0.0] * 7))
        if self._payload_mass_kg > 0:
            jc = self.point_jacobian(self._payload_com_in_flange, q)
            tau += jc[:3].T @ (-self._payload_mass_kg * self.world.gravity)
        return tau

    def _control(self) -> None:
        if self._mode != "compliant":
            return
        q, qd = self.joint_state()
        tau = self.gravity_torques(q) - self.compliant_damping * qd
        tau = np.clip(tau, -self.effort_limits, self.effort_limits)
        self._c.setJointMotorControlArray(self.body_id, self.joint_indices, self._c.TORQUE_CONTROL, forces=tau.tolist())

    def check_trajectory(self, q, qd=None, tolerance_rad: float = 1e-6) -> str | None:
        """Why a joint trajectory cannot be executed on this arm, or None (see :func:`joint_limit_violation`)."""
        return joint_limit_violation(
            q, qd, self.lower, self.upper, self.velocity_limits, self.joint_names, tolerance_rad
        )

    def track(
        self,
        t_s,
        q,
        qd=None,
        on_step: Callable[[float], bool | None] | None = None,
        settle_s: float = 0.0,
        on_step_state: Callable[[float, np.ndarray, np.ndarray], bool | None] | None = None,
    ) -> TrackResult:
        """Follow a joint trajectory in position mode.

        Samples are linearly interpolated to the physics step; the motor
        target for a step is the trajectory at the end of that step.

        Parameters
        ----------
        t_s : array (n,)
            Increasing sample times in seconds (any start).
        q : array (n, 7)
            Joint angles, radians.
        qd : array (n, 7), optional
            Joint velocities (rad/s); finite differences of ``q`` if None.
        on_step : callable(t) -> bool, optional
            Called after every step with the time since start; returning True stops early.
        settle_s : float
            Extra seconds holding the final sample after the trajectory ends.
        on_step_state : callable(t, q, qd) -> bool, optional
            Like ``on_step``, but also given the joint angles (rad) and
            velocities (rad/s) this step just measured, (7,) arrays that are
            rows of the result (read them, do not modify them): a caller that
            checks the joint state needs no second ``getJointStates``.
            Called after ``on_step``; returning True stops early.

        Raises
        ------
        TrajectoryLimitError
            If :meth:`check_trajectory` reports a violation; nothing is executed then.
        """
        t = np.asarray(t_s, dtype=float)
        q = np.asarray(q, dtype=float)
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
            raise ValueError(f"t_s must be >= 2 strictly increasing times in seconds, got shape {t.shape}")
        if q.shape != (len(t), 7):
            raise ValueError(f"q must have shape ({len(t)}, 7), got {q.shape}")
        qd = np.gradient(q, t, axis=0) if qd is None else np.asarray(qd, dtype=float)
        reason = self.check_trajectory(q, qd)
        if reason is not None:
            raise TrajectoryLimitError("joint trajectory not executed: " + reason)
        dt = self.world.timestep_s
        n = int(round((t[-1] - t[0]) / dt)) + int(round(settle_s / dt))
        # Interpolate the whole command grid at once: the per-step loop below is
        # the hot path of every rollout and should only talk to the simulator.
        tk = np.minimum(t[0] + np.arange(1, n + 1) * dt, t[-1])
        qs_des = np.column_stack([np.interp(tk, t, q[:, j]) for j in range(7)])
        qds_des = np.column_stack([np.interp(tk, t, qd[:, j]) for j in range(7)])
        qds_des[tk >= t[-1]] = 0.0
        qs, qds = np.empty((n, 7)), np.empty((n, 7))
        c, body, joints = self._c, self.body_id, self.joint_indices
        forces = self.effort_limits.tolist()
        kp, kd = [self.position_gain] * 7, [self.velocity_gain] * 7
        self._mode = "position"
        stopped = False
        done = n
        targets_q, targets_qd = qs_des.tolist(), qds_des.tolist()
        # Bound once: the client's attribute access builds a new partial each time (~2 us, 3 per step).
        set_motors, get_states, step = c.setJointMotorControlArray, c.getJointStates, self.world.step
        position_control = c.POSITION_CONTROL
        # The loop allocates only short-lived tuples that reference counting frees; the cyclic
        # collector's passes over the whole heap, every few hundred steps, are pure overhead here.
        gc_was_enabled = gc.isenabled()
        gc.disable()
        try:
            for k in range(n):
                set_motors(
                    body, joints, position_control,
                    targetPositions=targets_q[k], targetVelocities=targets_qd[k],
                    forces=forces, positionGains=kp, velocityGains=kd,
                )
                step()
                # One transposition of the (7, 4) state tuples gives the angle and velocity rows.
                columns = zip(*get_states(body, joints))
                q_now, qd_now = qs[k], qds[k]
                q_now[:] = next(columns)
                qd_now[:] = next(columns)
                if (on_step is not None and on_step((k + 1) * dt)) or (
                    on_step_state is not None and on_step_state((k + 1) * dt, q_now, qd_now)
                ):
                    stopped = True
                    done = k + 1
                    break
        finally:
            if gc_was_enabled:
                gc.enable()
        ts = np.arange(1, done + 1) * dt
        return TrackResult(ts, qs_des[:done], qds_des[:done], qs[:done], qds[:done], stopped)

    # ------------------------------------------------------------------ tools
    def attach_tool(self, body_id: int, tool_in_flange_position_m=(0.0, 0.0, 0.0),
                    tool_in_flange_quat_wxyz=(1.0, 0.0, 0.0, 0.0), max_force_n: float = 1e5) -> int:
        """Weld a body's base frame to the flange with a fixed constraint; returns the constraint id.

        The body is first moved to the flange pose times ``tool_in_flange``
        (position m, quaternion (w, x, y, z)), with zero velocity, so the weld
        starts without error. Collisions between the tool and the gripper links
        are disabled (the tool sits between the fingers). The constraint acts on
        gripper_left_base_link, which is distal of the wrist F/T joint, so the
        sensor feels the tool.
        """
        c = self._c
        t_tool = pose_matrix(tool_in_flange_position_m, tool_in_flange_quat_wxyz)
        # pybullet places a body by its centre-of-mass frame; put the URDF
        # frame at flange * tool_in_flange, where the weld below expects it.
        world_com = self.flange_matrix() @ t_tool @ self._com_in_urdf_frame(body_id, -1)
        c.resetBasePositionAndOrientation(
            body_id, world_com[:3, 3].tolist(), xyzw_from_wxyz(quaternion_from_matrix(world_com[:3, :3])).tolist()
        )
        c.resetBaseVelocity(body_id, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        # pybullet constraint frames are relative to the centre-of-mass frames
        # of parent link and child base, not to their URDF frames.
        parent_com = self._com_in_urdf_frame(self.body_id, self.gripper_link_index)
        child_com = self._com_in_urdf_frame(body_id, -1)
        parent_frame = np.linalg.inv(parent_com) @ FLANGE_IN_GRIPPER @ t_tool
        child_frame = np.linalg.inv(child_com)
        cid = c.createConstraint(
            self.body_id,
            self.gripper_link_index,
            body_id,
            -1,
            c.JOINT_FIXED,
            [0.0, 0.0, 0.0],
            parent_frame[:3, 3].tolist(),
            child_frame[:3, 3].tolist(),
            xyzw_from_wxyz(quaternion_from_matrix(parent_frame[:3, :3])).tolist(),
            xyzw_from_wxyz(quaternion_from_matrix(child_frame[:3, :3])).tolist(),
        )
        c.changeConstraint(cid, maxForce=float(max_force_n))
        for name, j in self._link_index.items():
            if name.startswith("gripper_left") or name.startswith("wrist_left"):
                for tl in range(-1, c.getNumJoints(body_id)):
                    c.setCollisionFilterPair(self.body_id, body_id, j, tl, enableCollision=0)
        self.tools.append((body_id, cid))
        return cid

    def _com_in_urdf_frame(self, body_id: int, link: int) -> np.ndarray:
        info = self._c.getDynamicsInfo(body_id, link)
        return pose_matrix(info[3], wxyz_from_xyzw(np.array(info[4])))

    def distal_mass_kg(self) -> float:
        """Mass distal of the wrist F/T joint (sensor link, tool flange link, gripper), kg, from the URDF."""
        total = 0.0
        for name, j in self._link_index.items():
            if j >= self.ft_joint_index:
                total += self._c.getDynamicsInfo(self.body_id, j)[0]
        return total

    def _check_vec(self, v, name: str) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        if v.shape != (7,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be 7 finite values (joint order {self.joint_names[0]}..7), got {v!r}")
        return v


__all__ = ["Arm", "TrackResult", "TrajectoryLimitError", "Q_HOME"]


def joint_limit_violation(q, qd, lower, upper, velocity_limits, joint_names, tolerance_rad: float = 1e-6) -> str | None:
    """Why a joint trajectory leaves the limits, or None if it is within them.

    Parameters
    ----------
    q : array (n, dof)
        Joint angles, radians.
    qd : array (n, dof) or None
        Joint velocities, rad/s (checked against ``velocity_limits`` when given).
    lower, upper, velocity_limits : array (dof,)
        Position limits (rad) and velocity limits (rad/s), e.g. the URDF's.
    joint_names : sequence of str
        Names used in the message.
    tolerance_rad : float
        Slack on the position limits (rad) and relative slack on the velocity limits.
    """
    q = np.asarray(q, dtype=float)
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    dof = len(lower)
    if q.ndim != 2 or q.shape[1] != dof:
        return f"trajectory must have shape (n, {dof}), got {q.shape}"
    checks = [(q, lower - tolerance_rad, upper + tolerance_rad, "position", "rad")]
    if qd is not None:
        vmax = np.asarray(velocity_limits, dtype=float) * (1.0 + tolerance_rad)
        checks.append((np.asarray(qd, dtype=float), -vmax, vmax, "velocity", "rad/s"))
    for arr, lo, hi, what, unit in checks:
        if arr.shape != q.shape:
            return f"{what} array must have shape {q.shape}, got {arr.shape}"
        if not np.all(np.isfinite(arr)):
            return f"trajectory has non-finite joint {what}s"
        bad = (arr < lo) | (arr > hi)
        if np.any(bad):
            k, j = np.argwhere(bad)[0]
            return f"sample {k}: {joint_names[j]} {what} {arr[k, j]:.4f} {unit} outside [{lo[j]:.4f}, {hi[j]:.4f}] {unit}"
    return None
