"""One throw in a fresh (or reset) pybullet world: the arm holding the spoon, ball, basket, floor.

:func:`simulate_throw` drives the spoon along a planned path (positions in
metres, unit quaternions (w, x, y, z), one sample per simulation step): with a
joint path, the Talos arm holding the spoon is a body of the world and its
position controller follows the joints (:mod:`.arm_body`; every throw of the
task); without one, the spoon alone on its holder follows the tool path
(:mod:`.spoon`). It lets the ball fly and measures release and landing:

- *Settling*: before the motion the spoon holds the start pose for
  ``settle_s`` with the hinge critically damped, so the ball comes to rest in
  the cup and the spring reaches its static sag; the throw starts from rest.
- *Release*: the ball's last contact with the spoon; the release state is the
  ball's position and velocity after the last step in which pybullet reported a
  ball-spoon contact (contacts are computed at the start of a step, so every
  later step is contact-free flight).
- *Landing*: the first instant the ball touches the floor or the basket
  (geometric test on the ball centre against their exact surfaces,
  :mod:`kinpractice.tasks.throwing.flight`), interpolated on the free-flight
  parabola from the last step before the touch. The simulation stops there
  (nothing after landing is measured), so floor and basket need no contact
  dynamics and are pybullet bodies only in pictures (``with_surface_bodies``).
- *Free flight*: once the ball has left the spoon for good (its drag-free
  parabola stays clear of the spoon's path and, with the arm, of the arm's links
  in the pose it holds after its motion), pybullet would step a lone free
  body, the semi-implicit Euler recurrence ``v_i = v_{i-1} + g dt``,
  ``x_i = x_{i-1} + v_i dt``; a throw without pictures integrates that
  recurrence in numpy instead (the same to rounding, 1e-15 m; tested against
  pybullet stepping) and keeps its spoon and ball for the next throw (reset to
  rest, bit-identical to a new world; tested).

The ball has ``linearDamping = 0`` and ``angularDamping = 0`` (pybullet's default
0.04 would be a velocity-proportional drag the projectile model does not have):
the flight is drag-free and agrees with :func:`flight.projectile` up to the
integrator's discretisation (semi-implicit Euler shifts the parabola up by
``g dt t / 2``, 1.6 cm vertically after 0.8 s at dt = 1/240 s, which moves the
landing spot by about 6 mm).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from kinpractice.primitives.quaternion import matrices_from_wxyz
from kinpractice.tasks.throwing.flight import Basket, _point_distance, crossing_on_parabola
from kinpractice.tasks.throwing.spoon import CUP_LINK, HOLDER_JOINTS, Spoon, SpoonSpec, holder_angles

#: Simulation time step used for demonstrations and learning alike, seconds.
TIMESTEP_S = 1.0 / 240.0


@dataclass(frozen=True)
class SceneSpec:
    """Everything physical about a throw except the tool path (SI units).

    Attributes
    ----------
    timestep_s : float
        Fixed step (1/240 s: hinge ``sqrt(k/I) dt`` = 0.25 for the empty cup, and the
        semi-implicit Euler bias of the flight, ``g dt t / 2`` vertically, stays below
        1 cm at landing for flights up to ~0.9 s; measured 6 mm after 0.8 s).
    ball_radius_m, ball_mass_kg : float
        A 4 cm, 25 g rubber ball.
    ball_friction : float
        Ball-spoon Coulomb friction coefficient.
    spoon : SpoonSpec
    basket_inner_radius_m, basket_height_m : float
        The basket: a 15 cm radius, 12 cm high open cylinder on the floor.
    settle_s : float
        Rest period before the motion (ball settles, spring sags).
    max_flight_s : float
        Time after the end of the motion within which the ball must land.
    ball_placement_noise_m : float
        Standard deviation of the ball's placement in the cup (per horizontal
        axis of the cup), drawn from the rollout's seed.
    """

    timestep_s: float = TIMESTEP_S
    ball_radius_m: float = 0.02
    ball_mass_kg: float = 0.025
    ball_friction: float = 0.6
    spoon: SpoonSpec = field(default_factory=SpoonSpec)
    basket_inner_radius_m: float = 0.15
    basket_height_m: float = 0.12
    settle_s: float = 0.25
    max_flight_s: float = 2.5
    ball_placement_noise_m: float = 5e-4
    solver_iterations: int = 20

    def basket_at(self, centre_xy_m) -> Basket:
        return Basket(centre_xy_m=(float(centre_xy_m[0]), float(centre_xy_m[1])),
                      inner_radius_m=self.basket_inner_radius_m, height_m=self.basket_height_m)

    def rigid(self) -> "SceneSpec":
        """The same scene with the cup welded to the handle (a rigid spoon)."""
        return replace(self, spoon=replace(self.spoon, elastic=False))


@dataclass
class ThrowRecord:
    """What :func:`simulate_throw` measured. Times in seconds from the start of the motion.

    ``settle_steps``: simulation steps of the rest period before the motion;
    ``spoon_steps``: steps after it that pybullet simulated with the spoon (the rest
    of the recorded steps, ``len(t_s) - spoon_steps``, are the free ball's flight:
    integrated in numpy, or stepped by pybullet without the spoon in pictures).

    A throw by the arm (``joint_path`` of :func:`simulate_throw`) also records, over
    the ``arm_steps`` steps of the settling and the motion that pybullet simulated
    with the arm: ``joint_positions_rad`` (arm_steps, 7) measured;
    ``tracking_error_rad``, the largest joint error |q - q_planned|;
    ``tracking_error_m``, the largest distance of the spoon frame (forward
    kinematics of the measured joints) from the planned one; and
    ``peak_torque_fraction``, the largest |applied motor torque| / URDF effort
    (1.0: a motor saturated); ``ball_touched_arm``, whether the ball touched the
    arm's links other than the hand and spoon, or the torso link the arm hangs on (e.g. fell on
    the shoulder).
    """

    landed: bool
    failure: str | None
    landing_centre_m: np.ndarray | None = None
    landing_time_s: float | None = None
    landing_surface: int | None = None
    hit: bool = False
    released: bool = False
    release_time_s: float | None = None
    release_position_m: np.ndarray | None = None
    release_velocity_m_s: np.ndarray | None = None
    t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tool_positions_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    tool_quats_wxyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    hinge_angle_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ball_positions_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    ball_velocities_m_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    tracking_error_m: float = 0.0
    settle_steps: int = 0
    spoon_steps: int = 0
    tracking_error_rad: float = 0.0
    peak_torque_fraction: float = 0.0
    joint_positions_rad: np.ndarray | None = None
    arm_steps: int = 0
    ball_touched_arm: bool = False


def _build_basket(client, basket: Basket, segments: int = 16) -> int:
    """Static basket body: a bottom disc and ``segments`` wall boxes on a ring."""
    r_mid = 0.5 * (basket.inner_radius_m + basket.outer_radius_m)
    half_w = r_mid * np.tan(np.pi / segments) + 0.5 * basket.wall_thickness_m
    types, halves, poss, orns = [], [], [], []
    for k in range(segments):
        a = 2 * np.pi * k / segments
        types.append(client.GEOM_BOX)
        halves.append([0.5 * basket.wall_thickness_m, half_w, 0.5 * basket.height_m])
        poss.append([r_mid * np.cos(a), r_mid * np.sin(a), 0.5 * basket.height_m])
        orns.append(client.getQuaternionFromEuler([0, 0, a]))
    types.append(client.GEOM_CYLINDER)
    halves.append([0, 0, 0])
    poss.append([0, 0, 0.5 * basket.bottom_thickness_m])
    orns.append([0, 0, 0, 1])
    radii = [0.0] * segments + [basket.outer_radius_m]
    lengths = [0.0] * segments + [basket.bottom_thickness_m]
    col = client.createCollisionShapeArray(types, radii=radii, halfExtents=halves, lengths=lengths,
                                           collisionFramePositions=poss, collisionFrameOrientations=orns)
    # Visuals: the wall boxes only (a cylinder inside a visual shape array crashes pybullet 3.2.7).
    vis = client.createVisualShapeArray([client.GEOM_BOX] * segments, halfExtents=halves[:segments],
                                        visualFramePositions=poss[:segments], visualFrameOrientations=orns[:segments],
                                        rgbaColors=[[0.3, 0.55, 0.3, 1]] * segments)
    cx, cy = basket.centre_xy_m
    return client.createMultiBody(0.0, col, vis, basePosition=[cx, cy, 0.0])


def _clear_of_spoon(p, v, i_next: int, spoon_points: np.ndarray, ball_radius_m: float, g: np.ndarray,
                    dt: float, clearance_m: float = 0.12, arm_segments: np.ndarray | None = None,
                    arm_clearance_m: float = 0.15) -> bool:
    """True if the free ball from (p, v) stays ``clearance_m`` from the spoon until it reaches the floor.

    ``spoon_points`` (T, 3, 3): grip point, handle middle and cup centre of the
    commanded spoon path at every step (the last pose holds after the motion);
    the ball's drag-free parabola is compared with them at the same instants.
    0.12 m covers the cup's half size (5 cm), the ball radius (2 cm) and the
    hinge flex (< 3 cm at 0.3 rad), none of which the commanded points include.

    ``arm_segments`` (k, 2, 3): the axes of the arm's links (shoulder to elbow, elbow
    to wrist, wrist to flange) in the pose the arm holds from ``i_next`` on; the
    ball must stay ``arm_clearance_m`` from them (0.15 m: the Talos links' radius,
    under 0.1 m around their axes with the motors, plus the ball's 2 cm and a margin).
    """
    from kinpractice.tasks.throwing.flight import projectile, projectile_floor_landing

    # The parabola starts at p: if p itself is within the clearance, no need to follow it.
    here = spoon_points[min(i_next, spoon_points.shape[0] - 1)] - np.asarray(p, dtype=float)
    if np.einsum("ij,ij->i", here, here).min() <= clearance_m * clearance_m:
        return False
    try:
        _, t_land = projectile_floor_landing(p, v, ball_radius_m, g)
    except ValueError:
        return False
    steps = np.arange(0, int(np.ceil(t_land / dt)) + 1, 2)
    ball = projectile(p, v, steps * dt, g)
    idx = np.minimum(i_next + steps, spoon_points.shape[0] - 1)
    d = np.linalg.norm(spoon_points[idx] - ball[:, None, :], axis=2)
    if d.min() <= clearance_m:
        return False
    if arm_segments is not None:
        a, b = arm_segments[:, 0], arm_segments[:, 1]
        ab = b - a
        rel = ball[:, None, :] - a[None]
        u = np.clip(np.einsum("tki,ki->tk", rel, ab) / np.einsum("ki,ki->k", ab, ab), 0.0, 1.0)
        dist = np.linalg.norm(rel - u[..., None] * ab[None], axis=2)
        if dist.min() <= arm_clearance_m:
            return False
    return True


def _arm_tracking(rec: ThrowRecord, states, arm_q, positions_m, effort_limits, n_settle: int,
                  base_position_m, base_quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> None:
    """Fill the arm's tracking measurements of ``rec`` from the joint states read after every step.

    Step k of the settling should be at the start sample, step k of the motion at
    sample k + 1 (the motor target of that step).
    """
    from kinpractice.tasks.throwing.arm_path import chain_at, fk_batch

    q = np.array([[st[0] for st in row[:7]] for row in states], dtype=float)
    tau = np.array([[st[3] for st in row[:7]] for row in states], dtype=float)
    m = q.shape[0]
    q_des = np.concatenate([np.broadcast_to(arm_q[0], (n_settle, 7)), arm_q[1:]])[:m]
    p_des = np.concatenate([np.broadcast_to(positions_m[0], (n_settle, 3)), positions_m[1:]])[:m]
    chain = chain_at(base_position_m, base_quat_wxyz)
    p = fk_batch(chain, q)[0]
    rec.joint_positions_rad = q
    rec.arm_steps = m
    rec.tracking_error_rad = float(np.max(np.abs(q - q_des)))
    rec.tracking_error_m = float(np.max(np.linalg.norm(p - p_des, axis=1)))
    rec.peak_torque_fraction = float(np.max(np.abs(tau) / np.asarray(effort_limits)))


def _check_tool_path(positions_m: np.ndarray, quats_wxyz: np.ndarray) -> str | None:
    if positions_m.ndim != 2 or positions_m.shape[1] != 3 or quats_wxyz.shape != (positions_m.shape[0], 4):
        return f"tool path must be (T, 3) positions and (T, 4) quaternions, got {positions_m.shape}, {quats_wxyz.shape}"
    if positions_m.shape[0] < 2:
        return "tool path needs at least 2 samples"
    if not (np.all(np.isfinite(positions_m)) and np.all(np.isfinite(quats_wxyz))):
        return "tool path contains NaN or inf"
    return None


def _watched(on_step, pacer):
    """``on_step`` for a throw in the GUI: the caller's, then pacing to the wall clock if asked."""
    if pacer is None:
        return on_step if on_step is not None else (lambda c, i, t: None)

    def paced(c, i, t):
        if on_step is not None:
            on_step(c, i, t)
        pacer(t)

    return paced


def _look_at_throw(c, spoon_start_m, basket) -> None:
    """Point the GUI's camera across the throw (as the rendered pictures look), arm and basket in view."""
    start = np.asarray(spoon_start_m, dtype=float)
    end = np.array([*basket.centre_xy_m, 0.0]) if basket is not None else start + np.array([1.0, 0.0, -start[2]])
    along = end[:2] - start[:2]
    span = float(np.hypot(*along))
    along = along / span if span > 1e-6 else np.array([1.0, 0.0])
    across = np.array([-along[1], along[0]])
    if across.sum() < 0:
        across = -across
    # pybullet's camera at yaw Y looks along the horizontal direction at angle Y + 90 degrees.
    yaw = float(np.degrees(np.arctan2(-across[1], -across[0]))) - 90.0
    c.resetDebugVisualizerCamera(cameraDistance=1.0 + 1.2 * span, cameraYaw=yaw, cameraPitch=-15.0,
                                 cameraTargetPosition=(0.5 * (start + end) + np.array([0.0, 0.0, 0.2])).tolist())


def simulate_throw(
    scene: SceneSpec,
    positions_m,
    quats_wxyz,
    basket_xy_m=None,
    seed: int = 0,
    on_step: Callable[[object, int, float], None] | None = None,
    setup: Callable[[object], None] | None = None,
    with_surface_bodies: bool = False,
    joint_path=None,
    arm_base_position_m=None,
    full_physics: bool = False,
    arm_base_quat_wxyz=None,
) -> ThrowRecord:
    """Drive the spoon along a tool path (one sample per step) and measure the ball.

    Parameters
    ----------
    scene : SceneSpec
    positions_m, quats_wxyz : arrays (T, 3), (T, 4)
        Pose of the spoon frame S at t_k = k * scene.timestep_s.
    basket_xy_m : (2,) or None
        Basket centre on the floor; None: no basket (floor only).
    seed : int
        Seeds the ball placement noise.
    setup : callable(client), optional
        Adds extra bodies (e.g. the arm for a picture) after the scene is built;
        ``client`` is a :class:`~kinpractice.tasks.throwing._session.BoundClient`.
    with_surface_bodies : bool
        Add the floor and the basket as pybullet bodies too (for pictures). The
        measurement never needs them: the flight ends at the first touch of the
        exact floor and basket surfaces (:mod:`.flight`), before any contact force
        could act, so the rollouts leave them out (two bodies fewer to build and step).
    on_step : callable(client, step_index, time_s), optional
        Called after every step of the motion and flight (rendering, arm display).
    joint_path : (q, qd) arrays (T, 7), optional
        The arm throws: the Talos arm holding the spoon
        (:mod:`~kinpractice.tasks.throwing.arm_body`) is a body of the world and its
        position controller follows this joint path (radians, rad/s, one sample per
        step); ``positions_m, quats_wxyz`` are then the spoon path it plans
        (forward kinematics of ``q``), which places the ball and bounds where the
        spoon can be. None: the spoon alone on its holder follows the tool path.
    arm_base_position_m : (3,), optional
        World position of the arm's torso_2_link, metres (default: the task's,
        :data:`~kinpractice.tasks.throwing.arm_path.ARM_BASE_POSITION_M`).
    arm_base_quat_wxyz : (4,), optional
        Its orientation in the world, unit quaternion w, x, y, z (default: the task's,
        :data:`~kinpractice.tasks.throwing.arm_path.ARM_BASE_QUAT_WXYZ`).
    full_physics : bool
        Step everything in pybullet until the landing (no free flight in numpy,
        the arm and spoon stay in the world); the tests compare it with the
        default, which integrates the ball's flight in numpy once nothing can
        touch it any more.

    Returns
    -------
    ThrowRecord
        ``failure`` is set (and ``landed`` False) when the path is invalid, the
        state became NaN, or the ball did not land within ``max_flight_s``
        after the motion.
    """
    from kinpractice.tasks.throwing import arm_path as _arm_path
    from kinpractice.tasks.throwing._session import fresh_client, pybullet_module

    if arm_base_position_m is None:
        arm_base_position_m = _arm_path.ARM_BASE_POSITION_M
    if arm_base_quat_wxyz is None:
        arm_base_quat_wxyz = _arm_path.ARM_BASE_QUAT_WXYZ

    positions_m = np.asarray(positions_m, dtype=float)
    quats_wxyz = np.asarray(quats_wxyz, dtype=float)
    bad = _check_tool_path(positions_m, quats_wxyz)
    if bad:
        return ThrowRecord(landed=False, failure=bad)
    dt = scene.timestep_s
    rng = np.random.default_rng(seed)
    basket = scene.basket_at(basket_xy_m) if basket_xy_m is not None else None
    g = np.array([0.0, 0.0, -9.81])
    scene.spoon.check_timestep(dt)
    by_arm = joint_path is not None
    if by_arm:
        arm_q = np.asarray(joint_path[0], dtype=float)
        arm_qd = np.asarray(joint_path[1], dtype=float)
        if arm_q.shape != (positions_m.shape[0], 7) or arm_qd.shape != arm_q.shape:
            return ThrowRecord(landed=False, failure=f"joint path must be ({positions_m.shape[0]}, 7) angles and "
                                                     f"velocities, got {arm_q.shape}, {arm_qd.shape}")
        holder_q = None
    else:
        holder_q = holder_angles(quats_wxyz[0], positions_m, quats_wxyz)
        if np.max(np.abs(holder_q[:, 4])) > 1.3:
            return ThrowRecord(landed=False, failure="tool path tilts the spoon sideways by more than 1.3 rad "
                                                     "from its start orientation (holder singularity)")
    from kinpractice.sim.world import WallClockPacer, default_gui, default_realtime

    # In the GUI (``--gui``) the throw is watched: visual shapes, the floor and the basket,
    # and the ball's whole flight stepped in pybullet.
    gui = default_gui()
    if gui:
        with_surface_bodies = True
        on_step = _watched(on_step, WallClockPacer() if default_realtime() else None)
    # Visual shapes only for pictures (a caller with setup/on_step may render); physics never uses them.
    visuals = with_surface_bodies or setup is not None or on_step is not None
    # A throw without pictures keeps its bodies for the next throw of the same scene
    # (and, for the holder spoon, start orientation: its structure holds it, R_ref; and
    # for the arm, base position): building them costs ~0.5 ms for the spoon and ~10 ms
    # for the arm (URDF parsing), resetting their state 0.05 ms, and the throw is the
    # same to the last bit (tested).
    if visuals:
        reuse_key = None
    elif by_arm:
        reuse_key = (scene, "arm", tuple(float(v) for v in arm_base_position_m),
                     tuple(float(v) for v in arm_base_quat_wxyz))
    else:
        reuse_key = (scene, quats_wxyz[0].tobytes())
    c = fresh_client(dt, scene.solver_iterations, for_pictures=visuals, reuse_key=reuse_key, gui=gui)
    # Ball at rest on the cup plate centre, nudged by the placement noise.
    s = scene.spoon
    r = scene.ball_radius_m
    offset_s = np.array([s.cup_half_extents_m[0] + s.handle_length_m, 0.0, s.cup_half_extents_m[2] + r + 1e-4])
    offset_s[:2] += rng.normal(0.0, scene.ball_placement_noise_m, size=2)
    rot0 = matrices_from_wxyz(quats_wxyz[0])
    ball_start = positions_m[0] + rot0 @ offset_s
    holder_qd = np.gradient(holder_q, dt, axis=0) if not by_arm else None
    if c.kept is not None:
        spoon, ball = c.kept
        # Contacts (and their warm-start impulses) between ball and spoon live in
        # Bullet's pair cache until the broadphase sees the two apart: move the ball
        # far away and run collision detection (no dynamics), so the throw starts
        # without any, as in a new world; then put both at rest at the start.
        c.resetBasePositionAndOrientation(ball, [0.0, 0.0, -100.0], [0.0, 0.0, 0.0, 1.0])
        c.performCollisionDetection()
        spoon.reset(arm_q[0] if by_arm else holder_q[0])
        c.resetBasePositionAndOrientation(ball, ball_start.tolist(), [0.0, 0.0, 0.0, 1.0])
        c.resetBaseVelocity(ball, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    else:
        if by_arm:
            from kinpractice.tasks.throwing.arm_body import ArmWithSpoon

            spoon = ArmWithSpoon.load(c, scene.spoon, dt, arm_base_position_m, arm_q[0], with_visuals=visuals,
                                      base_quat_wxyz=arm_base_quat_wxyz)
        else:
            spoon = Spoon(c, scene.spoon, quats_wxyz[0], positions_m[0], quats_wxyz[0], dt, with_visuals=visuals,
                          start_holder_q=holder_q[0])
        if with_surface_bodies:
            from kinpractice.tasks.throwing.arm_body import SURFACE_GROUP, SURFACE_MASK

            plane = c.createCollisionShape(c.GEOM_PLANE)
            surfaces = [c.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=plane)]
            if basket is not None:
                surfaces.append(_build_basket(c, basket))
            for body in surfaces if by_arm else ():
                c.setCollisionFilterGroupMask(body, -1, SURFACE_GROUP, SURFACE_MASK)
        ball_col = c.cached_shape(("ball", r), lambda: c.createCollisionShape(c.GEOM_SPHERE, radius=r))
        ball_vis = c.createVisualShape(c.GEOM_SPHERE, radius=r, rgbaColor=[0.9, 0.2, 0.1, 1]) if visuals else -1
        ball = c.createMultiBody(scene.ball_mass_kg, ball_col, ball_vis, basePosition=ball_start.tolist())
        c.changeDynamics(ball, -1, linearDamping=0.0, angularDamping=0.0, lateralFriction=scene.ball_friction,
                         restitution=0.0, rollingFriction=0.0, spinningFriction=0.0)
        if by_arm:
            from kinpractice.tasks.throwing.arm_body import BALL_GROUP, BALL_MASK

            c.setCollisionFilterGroupMask(ball, -1, BALL_GROUP, BALL_MASK)
    # Kept only if the throw ends in a finite state (set below); else the next one empties the world.
    c.kept = c.kept_key = None
    if gui:
        _look_at_throw(c, positions_m[0], basket)
    if setup is not None:
        setup(c)
    # The loop calls pybullet's functions directly with the client id and keeps the
    # Python per step to those calls (7 per step while the spoon is simulated):
    # everything that can be is computed before the loop or after it, all at once.
    pb = pybullet_module()

    cid = c.client_id
    step = pb.stepSimulation
    get_joint = pb.getJointState
    set_motor = pb.setJointMotorControl2
    set_motors = pb.setJointMotorControlArray
    get_pose = pb.getBasePositionAndOrientation
    get_vel = pb.getBaseVelocity
    contacts = pb.getContactPoints
    torque = pb.TORQUE_CONTROL
    sid = spoon.body_id
    if by_arm:
        # The arm's position controller (Arm.track's motor commands, efforts capped at the URDF's).
        arm = spoon.arm
        holder_joints, position_control = spoon.joint_indices, pb.POSITION_CONTROL
        forces = spoon.effort_limits.tolist()
        kp, kd = [arm.position_gain] * 7, [arm.velocity_gain] * 7
        hinge_joint = spoon.hinge_joint
        drive_q, drive_qd = arm_q, arm_qd
        get_states = pb.getJointStates
        arm_states = []
        # One read per step: the arm's joints and the hinge after the step, which is the
        # hinge state the next step's spring torque needs (the same numbers a read before it gives).
        read_joints = list(holder_joints) + ([hinge_joint] if s.elastic else [])
        state = get_states(sid, read_joints, cid)
    else:
        holder_joints, position_control = HOLDER_JOINTS, spoon.position_control
        forces, kp, kd = spoon.motor_forces, spoon.motor_position_gains, spoon.motor_velocity_gains
        hinge_joint = CUP_LINK
        drive_q, drive_qd = holder_q, holder_qd
    elastic = s.elastic
    k = s.stiffness_nm_per_rad
    c_hinge = s.damping_nms_per_rad
    phi0 = s.rest_angle_rad
    # Settle: hold the start pose with a critically damped hinge. The holder's motor
    # targets persist in pybullet until they are set again, so they are set once.
    c_settle = max(2.0 * np.sqrt(k * s.hinge_inertia_kg_m2), s.damping_nms_per_rad)
    zero = [0.0] * len(holder_joints)
    set_motors(sid, holder_joints, position_control, targetPositions=drive_q[0].tolist(), targetVelocities=zero,
               forces=forces, positionGains=kp, velocityGains=kd, physicsClientId=cid)
    n_settle = int(round(scene.settle_s / dt))
    for _ in range(n_settle):
        if elastic:
            phi, dphi = state[7][:2] if by_arm else get_joint(sid, hinge_joint, cid)[:2]
            set_motor(sid, hinge_joint, torque, force=-k * (phi - phi0) - c_settle * dphi, physicsClientId=cid)
        step(cid)
        if by_arm:
            state = get_states(sid, read_joints, cid)
            arm_states.append(state)
    n_motion = positions_m.shape[0]
    half = 0.5 * s.handle_length_m
    n_max = n_motion + int(round(scene.max_flight_s / dt))
    targets_q = drive_q.tolist()
    targets_qd = drive_qd.tolist()
    ball_p, ball_v, hinge = [], [], []
    last_contact = -1
    landing = None
    failure = None
    tracking = None
    release_check_step = n_motion // 2
    # Cheap per-step pre-test of the landing test: could the ball centre touch the
    # floor or the basket (or is it NaN)?
    z_floor = r + 1e-9
    z_rim = r + (basket.height_m if basket is not None else 0.0) + 1e-9
    has_basket = basket is not None
    bx, by = basket.centre_xy_m if has_basket else (0.0, 0.0)
    near2 = (basket.outer_radius_m + r) ** 2 if has_basket else 0.0
    inv_dt = 1.0 / dt
    n_read = [0]  # steps whose ball velocity was read from pybullet (the rest: from positions)

    def velocity(j):
        if j < n_read[0]:
            return ball_v[j]
        a, b = ball_p[j - 1], ball_p[j]
        return ((b[0] - a[0]) * inv_dt, (b[1] - a[1]) * inv_dt, (b[2] - a[2]) * inv_dt)

    def touch_down(i, p) -> bool:
        """Landing test at step i (ball centre p below the basket rim height); sets landing/failure."""
        nonlocal landing, failure
        if not all(np.isfinite(p)):
            failure = "ball state became NaN"
            return True
        if _point_distance(p[0], p[1], p[2], basket)[0] - r > 0.0:
            return False
        if i == 0:
            failure = "the ball fell off the spoon before the throw (while settling in the start pose)"
            return True
        tau, centre, surface = crossing_on_parabola(ball_p[i - 1], velocity(i - 1), dt, r, basket, g)
        landing = (i * dt + tau, centre, surface)
        return True

    def free_flight(i0: int, p0, v0) -> None:
        """Steps i0 .. n_max - 1 of the ball alone from its state (p0, v0) after step i0 - 1."""
        m = n_max - i0
        gdt = np.broadcast_to(g * dt, (m, 3)).copy()
        gdt[0] += v0
        vel = np.cumsum(gdt, axis=0)
        dx = vel * dt
        dx[0] += p0
        pos = np.cumsum(dx, axis=0)
        z = pos[:, 2]
        near = z <= z_floor
        if has_basket:
            near |= (z <= z_rim) & ((pos[:, 0] - bx) ** 2 + (pos[:, 1] - by) ** 2 <= near2)
        start = 0
        for k in np.flatnonzero(near):
            ball_p.extend(map(tuple, pos[start:k + 1].tolist()))
            start = k + 1
            if touch_down(i0 + k, ball_p[-1]):
                return
        ball_p.extend(map(tuple, pos[start:].tolist()))

    spoon_points = arm_segments = None
    arm_touched = False
    # Phase 1: the spoon carries the ball and may still touch it.
    i = 0
    done = False
    while i < n_max:
        if i + 1 < n_motion:
            set_motors(sid, holder_joints, position_control, targetPositions=targets_q[i + 1],
                       targetVelocities=targets_qd[i + 1], forces=forces, positionGains=kp, velocityGains=kd,
                       physicsClientId=cid)
        elif i + 1 == n_motion:
            set_motors(sid, holder_joints, position_control, targetPositions=targets_q[-1], targetVelocities=zero,
                       forces=forces, positionGains=kp, velocityGains=kd, physicsClientId=cid)
        if i == release_check_step and not by_arm:
            # How well the holder reproduces the tool path: its pose at this step.
            tracking = float(np.linalg.norm(spoon.tool_pose()[0] - positions_m[i]))
        if elastic:
            # The hinge spring-damper of Spoon.apply_spring, inlined.
            phi, dphi = state[7][:2] if by_arm else get_joint(sid, hinge_joint, cid)[:2]
            set_motor(sid, hinge_joint, torque, force=-k * (phi - phi0) - c_hinge * dphi, physicsClientId=cid)
            hinge.append(phi)
        else:
            hinge.append(0.0)
        step(cid)
        if by_arm:
            state = get_states(sid, read_joints, cid)
            if i + 1 < n_motion:
                arm_states.append(state)
        p = get_pose(ball, cid)[0]
        ball_p.append(p)
        ball_v.append(get_vel(ball, cid)[0])
        if on_step is not None:
            on_step(c, i, (i + 1) * dt)
        touching = contacts(ball, sid, physicsClientId=cid)
        if touching:
            last_contact = i
            if by_arm and not arm_touched:
                # Links below the last arm link are the arm itself (not the hand and spoon).
                arm_touched = any(cp[4] < spoon.handle_link for cp in touching)
        elif (last_contact >= 0 and i > last_contact + 10 and (i - last_contact) % 5 == 1 and not full_physics
              and (not by_arm or i + 2 >= n_motion)):
            # The ball has been free for 10 steps. If its free-flight parabola to the floor
            # stays clear of the spoon's commanded path, the spoon cannot touch it again:
            # the rest is the flight of a lone free body (phase 2). The arm is simulated
            # to the end of its motion (its tracking is measured over all of it); after
            # that it holds still, and the ball must clear its forearm too.
            if spoon_points is None:
                points_s = np.array([[0.0, 0.0, 0.0], [half, 0.0, 0.0], offset_s - np.array([0.0, 0.0, r])])
                spoon_points = positions_m[:, None, :] + np.einsum("tij,kj->tki", matrices_from_wxyz(quats_wxyz),
                                                                   points_s)
                if by_arm:
                    from kinpractice.tasks.throwing.arm_path import chain_at

                    chain = chain_at(arm_base_position_m, arm_base_quat_wxyz)
                    frames = chain.joint_frames(arm_q[-1])
                    # Shoulder, elbow, wrist and flange in the final (held) pose: the link axes.
                    joints_p = np.stack([chain.base_in_world[:3, 3], frames[1, :3, 3], frames[3, :3, 3],
                                         frames[5, :3, 3], frames[7, :3, 3]])
                    arm_segments = np.stack([joints_p[:-1], joints_p[1:]], axis=1)
            if _clear_of_spoon(p, ball_v[-1], i + 1, spoon_points, r, g, dt,
                               arm_segments=arm_segments if by_arm else None):
                if visuals and not gui:  # pybullet steps the rest of the flight: without the spoon, cheaper
                    c.removeBody(sid)
                i += 1
                break
        z = p[2]
        if (z <= z_floor or z != z or (has_basket and z <= z_rim and (p[0] - bx) ** 2 + (p[1] - by) ** 2 <= near2)) \
                and touch_down(i, p):
            done = True
            break
        i += 1
    n_read[0] = len(ball_v)  # the steps with the spoon in the world
    # Phase 2: free flight of the ball alone. Semi-implicit Euler without contacts
    # gives x_i = x_{i-1} + v_i dt exactly, so the velocity is read off the positions
    # (after the loop, all at once).
    if not done and i < n_max and not visuals:
        # The ball is a lone free body now (nothing can touch it before it lands): pybullet's
        # step of it is the semi-implicit Euler step v_i = v_{i-1} + g dt, x_i = x_{i-1} + v_i dt,
        # so the flight is integrated here with the same recurrence (cumulative sums add in
        # the same order) and pybullet is not stepped again (the spoon stays where it is,
        # for the next throw). It agrees with pybullet stepping the ball alone to rounding
        # (pybullet turns g into the spinning ball's frame and back: 1 ulp of velocity now
        # and then; tests/test_throwing_fast_paths.py compares the two).
        free_flight(i, np.asarray(ball_p[-1], dtype=float), np.asarray(ball_v[-1], dtype=float))
        done = True
    while not done and i < n_max:
        step(cid)
        p = get_pose(ball, cid)[0]
        ball_p.append(p)
        if on_step is not None:
            on_step(c, i, (i + 1) * dt)
        z = p[2]
        if (z <= z_floor or z != z or (has_basket and z <= z_rim and (p[0] - bx) ** 2 + (p[1] - by) ** 2 <= near2)) \
                and touch_down(i, p):
            break
        i += 1
    if hinge:
        hinge.extend([hinge[-1]] * (len(ball_p) - len(hinge)))
    n = len(ball_p)
    rec = ThrowRecord(landed=landing is not None, failure=failure, settle_steps=n_settle, spoon_steps=n_read[0])
    rec.t_s = dt * np.arange(1, n + 1)
    rec.ball_positions_m = np.asarray(ball_p, dtype=float).reshape(-1, 3)
    velocities = np.empty((n, 3))
    velocities[:n_read[0]] = np.asarray(ball_v, dtype=float).reshape(-1, 3)
    if n > n_read[0]:
        pos = rec.ball_positions_m
        velocities[n_read[0]:] = (pos[n_read[0]:] - pos[n_read[0] - 1:n - 1]) * inv_dt
    rec.ball_velocities_m_s = velocities
    m = min(n, n_motion - 1)
    rec.tool_positions_m = positions_m[1:m + 1]
    rec.tool_quats_wxyz = quats_wxyz[1:m + 1]
    rec.hinge_angle_rad = np.asarray(hinge)
    if tracking is not None:
        rec.tracking_error_m = tracking
    rec.ball_touched_arm = arm_touched
    if by_arm and arm_states:
        _arm_tracking(rec, arm_states, arm_q, positions_m, spoon.effort_limits, n_settle, arm_base_position_m,
                      arm_base_quat_wxyz)
    if failure is None and not np.all(np.isfinite(rec.ball_velocities_m_s)):
        failure = rec.failure = "ball state became NaN"
    if failure is None and 0 <= last_contact < n - 1:
        rec.released = True
        rec.release_time_s = float(rec.t_s[last_contact])
        rec.release_position_m = rec.ball_positions_m[last_contact].copy()
        rec.release_velocity_m_s = rec.ball_velocities_m_s[last_contact].copy()
    if landing is not None and failure is None:
        rec.landing_time_s, rec.landing_centre_m, rec.landing_surface = float(landing[0]), landing[1], landing[2]
        rec.hit = bool(landing[2] == 2 or (basket is not None and landing[2] == 1 and np.hypot(
            landing[1][0] - basket.centre_xy_m[0], landing[1][1] - basket.centre_xy_m[1]) < basket.inner_radius_m))
    elif failure is None:
        rec.landed = False
        rec.failure = f"ball did not land within {scene.max_flight_s:g} s after the motion"
    if reuse_key is not None and np.all(np.isfinite(rec.ball_positions_m)) and np.all(np.isfinite(velocities)):
        # Any finite end state can be reset (a NaN one could have spread into the spoon's).
        c.kept, c.kept_key = (spoon, ball), reuse_key
    return rec
