"""The Talos left arm holding the elastic spoon, as one body of the throw's physics world.

The spoon is part of the arm's multibody: its handle is a fixed link of
``gripper_left_base_link`` (the spoon frame S at the flange times
``SPOON_IN_FLANGE``), its cup hangs on the passive hinge
(:func:`~kinpractice.tasks.throwing.spoon.spoon_links_xml`). The arm is
:class:`kinpractice.sim.arm.Arm` loaded from that URDF (URDF inertias, joint
limits, efforts and velocity limits kept) into the throw's session client.

Control: the arm's own position controller, as :meth:`kinpractice.sim.arm.Arm.track`
drives it in pouring -- pybullet's joint motors (``POSITION_CONTROL``: an
implicit PD at the velocity level, solved with the contacts) with the planned
(q, qd) as target and feed-forward velocity, each motor's force capped at the
URDF effort. The feed-forward velocity carries the flick, the position term
only removes the drift, so the joint error stays within a few milliradians
while the efforts suffice, and grows when a motor saturates: the saturation
shapes the throw. (A computed-torque controller would need the inverse
dynamics every step, about as costly as the step itself, and at the same
effort caps it cannot track better than a motor that already meets the
planned velocity within the caps.)

Collisions: the arm's own links never collide with one another (pybullet's
default without ``URDF_USE_SELF_COLLISION``) and collide with the ball only
(collision filter groups below), so the floor and basket bodies of a picture
never cost the arm contact tests.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from dataclasses import dataclass

import numpy as np

from kinpractice.tasks.throwing.spoon import (
    SPOON_CUP_LINK,
    SPOON_HINGE_JOINT,
    SpoonSpec,
    spoon_links_xml,
)

#: Collision filter groups: the ball collides with everything, the rest only with the ball.
BALL_GROUP, ARM_GROUP, SURFACE_GROUP = 1, 2, 4
BALL_MASK, ARM_MASK, SURFACE_MASK = ARM_GROUP | SURFACE_GROUP, BALL_GROUP, BALL_GROUP
#: Coulomb friction of the spoon's surfaces (as the holder spoon's).
SPOON_FRICTION = 0.6


@functools.lru_cache(maxsize=8)
def arm_with_spoon_urdf_path(spec: SpoonSpec, with_visuals: bool = False) -> str:
    """Path of the derived arm URDF with the spoon ``spec`` in its hand (written once, atomically).

    The file name is a hash of the arm URDF's text and of the spoon's links, so a
    changed arm or spoon never reuses a stale file.
    """
    from kinpractice.sim import urdf as _urdf
    from kinpractice.sim.kinematics import FLANGE_IN_GRIPPER
    from kinpractice.tasks.throwing.arm_path import SPOON_IN_FLANGE

    arm_text = _urdf.left_arm_urdf_path().read_text()
    links = spoon_links_xml(spec, _urdf.GRIPPER_LINK, FLANGE_IN_GRIPPER @ SPOON_IN_FLANGE, with_visuals)
    end = arm_text.rindex("</robot>")
    text = arm_text[:end] + links + "\n" + arm_text[end:]
    key = hashlib.sha1((text + MERGE_VERSION).encode()).hexdigest()[:16]
    path = _urdf.cache_dir() / f"talos_left_arm_spoon_{key}.urdf"
    if not path.is_file():
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".urdf")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        try:
            merged = merge_fixed_descendants(tmp, _urdf.ARM_JOINTS[-1].replace("_joint", "_link"), with_visuals)
        finally:
            os.unlink(tmp)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".urdf.tmp")
        with os.fdopen(fd, "w") as f:
            f.write(merged)
        os.replace(tmp, path)
    return str(path)


#: Bump when :func:`merge_fixed_descendants` changes, so cached files are rebuilt.
MERGE_VERSION = "merge-1"


def merge_fixed_descendants(urdf_path: str, link_name: str, with_visuals: bool) -> str:
    """URDF text in which every link hanging on fixed joints below ``link_name`` is part of it.

    The same rigid body: the merged link's mass is the sum of the masses, its
    centre of mass their mass-weighted mean, its inertia the sum of the links'
    inertias turned into its frame and moved to that centre (parallel-axis
    theorem), written in its principal axes; collision (and visual) elements keep
    their poses. A moving joint below a merged link hangs on ``link_name`` then,
    at its pose there. (pybullet's own ``URDF_MERGE_FIXED_LINKS`` loses 0.1 kg of
    the Talos wrist and turns inertias wrongly: its inverse dynamics differed by
    up to 30 % from the unmerged arm's.)
    """
    import yourdfpy
    from lxml import etree

    u = yourdfpy.URDF.load(urdf_path, build_scene_graph=False, load_meshes=False,
                           filename_handler=yourdfpy.filename_handler_null)
    links = {lk.name: lk for lk in u.robot.links}
    children: dict = {}
    for j in u.robot.joints:
        children.setdefault(j.parent, []).append(j)
    eye = np.eye(4)
    parts = [(eye, links[link_name])]
    moving, merged_names = [], set()
    stack = [(eye, link_name)]
    while stack:
        t, name = stack.pop()
        for j in children.get(name, []):
            tj = t @ (eye if j.origin is None else np.asarray(j.origin, dtype=float))
            if j.type == "fixed":
                parts.append((tj, links[j.child]))
                merged_names.add(j.child)
                stack.append((tj, j.child))
            else:
                j.parent, j.origin = link_name, tj
                moving.append(j)
    masses, coms, inertias = [], [], []
    for t, lk in parts:
        if lk.inertial is None or not lk.inertial.mass:
            continue
        o = t @ (eye if lk.inertial.origin is None else np.asarray(lk.inertial.origin, dtype=float))
        masses.append(float(lk.inertial.mass))
        coms.append(o[:3, 3])
        inertias.append(o[:3, :3] @ np.asarray(lk.inertial.inertia, dtype=float) @ o[:3, :3].T)
    m = float(np.sum(masses))
    com = np.sum([mi * ci for mi, ci in zip(masses, coms)], axis=0) / m
    inertia = np.zeros((3, 3))
    for mi, ci, ii in zip(masses, coms, inertias):
        d = ci - com
        inertia += ii + mi * (float(d @ d) * np.eye(3) - np.outer(d, d))
    principal, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1.0
    origin = np.eye(4)
    origin[:3, :3], origin[:3, 3] = axes, com
    base = links[link_name]
    base.inertial = yourdfpy.Inertial(origin=origin, mass=m, inertia=np.diag(principal))
    collisions, visuals = [], []
    for t, lk in parts:
        for c in lk.collisions:
            collisions.append(yourdfpy.Collision(name=c.name, geometry=c.geometry,
                                                 origin=t @ (eye if c.origin is None else c.origin)))
        for v in lk.visuals if with_visuals else ():
            visuals.append(yourdfpy.Visual(name=v.name, geometry=v.geometry, material=v.material,
                                           origin=t @ (eye if v.origin is None else v.origin)))
    base.collisions, base.visuals = collisions, visuals
    keep_links = [lk for lk in u.robot.links if lk.name not in merged_names]
    keep_joints = [j for j in u.robot.joints if j.child not in merged_names]
    robot = yourdfpy.Robot(name=u.robot.name, links=keep_links, joints=keep_joints, materials=u.robot.materials)
    out = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False,
                        filename_handler=yourdfpy.filename_handler_null)
    return etree.tostring(out.write_xml(), pretty_print=True, xml_declaration=True, encoding="UTF-8").decode()


class _ClientWorld:
    """What :class:`kinpractice.sim.arm.Arm` needs of a world, for the throw's session client.

    The throw steps the client itself (its loop calls pybullet directly), so the
    arm's pre-step hook (compliant mode only) is kept but never needed.
    """

    def __init__(self, client, timestep_s: float, gravity_m_s2=(0.0, 0.0, -9.81)):
        self.client = client
        self.client_id = client.client_id
        self.timestep_s = float(timestep_s)
        self.gravity = np.asarray(gravity_m_s2, dtype=float)
        self.hooks: list = []

    def add_pre_step(self, fn) -> None:
        self.hooks.append(fn)

    def step(self, n: int = 1) -> None:
        for _ in range(int(n)):
            for fn in self.hooks:
                fn()
            self.client.stepSimulation()


@dataclass
class ArmWithSpoon:
    """The loaded arm (:class:`kinpractice.sim.arm.Arm`) and the pybullet indices a throw uses."""

    arm: object
    body_id: int
    joint_indices: list
    hinge_joint: int | None
    handle_link: int
    cup_link: int
    effort_limits: np.ndarray
    velocity_limits: np.ndarray
    spec: SpoonSpec

    @classmethod
    def load(cls, client, spec: SpoonSpec, timestep_s: float, base_position_m, q_init,
             with_visuals: bool = False, base_quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> "ArmWithSpoon":
        """Load the arm with the spoon into ``client`` at rest at ``q_init`` (radians), torso at the given pose."""
        from kinpractice.sim._silence import c_stdout_silenced
        from kinpractice.sim.arm import Arm
        from kinpractice.sim.urdf import ARM_JOINTS

        # The URDF's fixed links are merged (the F/T sensor link, the gripper and the
        # spoon's handle are part of arm_left_7_link, :func:`merge_fixed_descendants`):
        # 8 links instead of 19, so a step costs half as much, with the same rigid bodies.
        with c_stdout_silenced():
            arm = Arm(_ClientWorld(client, timestep_s), base_position_m=base_position_m,
                      base_quat_wxyz=base_quat_wxyz, q_init=q_init,
                      urdf_path=arm_with_spoon_urdf_path(spec, with_visuals))
        body = arm.body_id
        names = {client.getJointInfo(body, j)[1].decode(): j for j in range(client.getNumJoints(body))}
        # The handle is merged into the last arm link, the cup hangs on the hinge.
        handle = arm.link_index(ARM_JOINTS[-1].replace("_joint", "_link"))
        # A rigid spoon's cup is on a fixed joint: merged into the last arm link too.
        cup = arm.link_index(SPOON_CUP_LINK) if spec.elastic else handle
        self = cls(arm=arm, body_id=body, joint_indices=list(arm.joint_indices),
                   hinge_joint=names.get(SPOON_HINGE_JOINT), handle_link=handle, cup_link=cup,
                   effort_limits=arm.effort_limits.copy(), velocity_limits=arm.velocity_limits.copy(), spec=spec)
        for j in range(-1, client.getNumJoints(body)):
            client.setCollisionFilterGroupMask(body, j, ARM_GROUP, ARM_MASK)
        for link in sorted({handle, cup}):
            client.changeDynamics(body, link, lateralFriction=SPOON_FRICTION, restitution=0.0, rollingFriction=0.0,
                                  spinningFriction=0.0)
        # The hinge is passive: the default velocity motor would hold it rigid.
        if spec.elastic:
            client.setJointMotorControl2(body, self.hinge_joint, client.VELOCITY_CONTROL, targetVelocity=0.0,
                                         force=0.0)
        self.reset(q_init)
        return self

    def reset(self, q) -> None:
        """At rest at joint angles ``q`` (radians), the hinge at its rest angle, the motors holding ``q``."""
        self.arm.reset(np.asarray(q, dtype=float))
        if self.spec.elastic:
            self.arm._c.resetJointState(self.body_id, self.hinge_joint, float(self.spec.rest_angle_rad), 0.0)
