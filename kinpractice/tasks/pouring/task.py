"""The pouring task (issue 4; seed A section IV): pour 0.2 l into a glass on a scale, whatever the bottle holds.

Scene (world frame, metres; the arm's torso_2_link at ``base_position_m``):
a table, a kitchen scale at the query position (x, y) with a glass on it, and
the Talos left arm holding a bottle with v litres upright at a fixed home
pose. Query ``q = [x, y, v]``: the glass position over the rectangle whose
corners are the demonstrated positions (as in seed A, Fig. 2) and the volume
in the bottle, 0.3 to 1.0 l.

Reward (seed A, eq. 7), from the sensors only::

    m_g = scale reading after the pour (litres, water 1 kg/l)
    m_p = (F_before - F_after) . (-g_hat) / g   (static wrist F/T, world frame, at home, at rest)
    m_s = max(0, m_p - m_g)
    R   = 5 (0.2 - |0.2 - m_g| - m_s)  clipped to [0, 1]

The simulator's bookkeeping of every liquid unit is reported beside the
readings (keys ending in ``_true``) and never enters R.

A :class:`PouringTask` holds plain configuration (picklable); every
:meth:`PouringTask.execute` and :meth:`PouringTask.demonstrate` builds a
fresh :class:`PouringScene` (its own pybullet client) in the calling process.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from kinpractice.tasks.base import Outcome, QuerySpace
from kinpractice.tasks.base import load_queries_file as _load_queries
from kinpractice.tasks.pouring.teacher import (
    BOTTLE_IN_FLANGE_ROTATION,
    PourScript,
    bottle_in_flange_position_m,
    flange_pose_for,
    lip_in_bottle_m,
)

TARGET_L = 0.2
N_BASIS = 20


@dataclass(frozen=True)
class PouringConfig:
    """Plain configuration of the pouring scene (metres, litres, seconds, newtons).

    The query rectangle (0.24 m x 0.10 m in front of the left arm) was
    chosen with the arm's kinematics: at its corners the teacher's pour
    poses (lip 5 cm above the rim, tilt 75-110 deg) have IK solutions with
    every joint at least 0.06 rad inside its limits, and the recorded
    demonstrations stay inside them; widening x to 0.35-0.65 m puts joint 1
    on its limit at the (0.35, 0.10) corner, and y below ~0.08 m puts
    joint 7 on its limit at 100 deg. Over this width the joint-space average
    of the corner movements misses the glass centre by 2-3 cm (forward
    kinematics is not linear), which is what generalization must fix.
    """

    x_range_m: tuple[float, float] = (0.38, 0.62)
    y_range_m: tuple[float, float] = (0.10, 0.20)
    volume_range_l: tuple[float, float] = (0.3, 1.0)
    base_position_m: tuple[float, float, float] = (0.0, 0.0, 1.05)
    home_flange_m: tuple[float, float, float] = (0.50, 0.35, 1.04)
    table_top_z_m: float = 0.75
    table_center_xy_m: tuple[float, float] = (0.55, 0.15)
    table_half_xy_m: tuple[float, float] = (0.35, 0.45)
    grasp_height_m: float = 0.10
    lip_above_rim_m: float = 0.05
    lip_behind_centre_m: float = 0.02
    unit_volume_l: float = 0.002
    timestep_s: float = 1.0 / 240.0
    solver_iterations: int = 50
    hand_stiffness_n_m: float = 1500.0
    hand_damping_ns_m: float = 80.0
    hand_rot_stiffness_nm_rad: float = 20.0
    hand_rot_damping_nms_rad: float = 0.6
    hand_tremor_m: float = 0.0003
    null_space_stiffness_nm_rad: float = 5.0
    pre_settle_s: float = 0.5
    ft_average_steps: int = 60
    max_settle_s: float = 4.0
    rest_speed_m_s: float = 0.05
    dmp_dt_s: float = 0.01
    script: PourScript = field(default_factory=PourScript)


@functools.lru_cache(maxsize=8)
def _home_joint_angles(config: PouringConfig) -> tuple[float, ...]:
    from kinpractice.sim import Q_HOME, KinematicChain, pose_matrix

    chain = KinematicChain(base_in_world=pose_matrix(config.base_position_m, (1.0, 0.0, 0.0, 0.0)))
    from kinpractice.tasks.pouring.liquid import BottleShape

    pos, quat = flange_pose_for(0.0, _home_lip(config, BottleShape()), BottleShape(), config.grasp_height_m)
    result = chain.ik(pos, quat, Q_HOME)
    if not result.success:
        raise ValueError(f"the home pose {config.home_flange_m} m is not reachable upright (IK failed)")
    return tuple(float(v) for v in result.q)


def _unload_renderer(client: int) -> None:
    """Unload the TinyRenderer plugin of a fresh pybullet client (nothing can be drawn in it afterwards).

    ``loadPlugin`` of a plugin that is already loaded returns its id; the
    silencing covers a pybullet build without it (warnings on stdout, id -1).
    """
    from kinpractice.sim._silence import c_stdout_silenced, import_pybullet

    pybullet = import_pybullet()
    with c_stdout_silenced():
        plugin = pybullet.loadPlugin("tinyRendererPlugin", physicsClientId=client)
    if plugin >= 0:
        pybullet.unloadPlugin(plugin, physicsClientId=client)


def _home_lip(config: PouringConfig, shape) -> np.ndarray:
    """Lip position with the bottle upright at home: flange position minus grasp height plus the lip offset."""
    from kinpractice.tasks.pouring.teacher import bottle_rotation

    origin = np.asarray(config.home_flange_m) - np.array([0.0, 0.0, config.grasp_height_m])
    return origin + bottle_rotation(0.0) @ lip_in_bottle_m(shape)


class PouringScene:
    """One episode's pybullet world: table, scale with glass at (x, y), arm at home holding the bottle.

    Parameters
    ----------
    config : PouringConfig
    glass_xy_m : (float, float)
    volume_l : float
    seed : int
        Seeds the liquid's release positions across the mouth.
    renderable : bool
        False for a scene no camera will look at (a learner's rollout): the
        client's TinyRenderer plugin is unloaded before any body is created
        and the particles get no visual shape. pybullet converts the shapes
        of every new body for that renderer, which made a particle cost
        0.26 ms of CPU to create instead of 0.02 ms and the scene 55 ms to
        build instead of 40 ms (measured); camera images of such a scene are
        black. The physics does not depend on it (same bits, tested).
    gui : bool or None
        Build the scene in the pybullet GUI (``World(gui=...)``; None: the
        process default, :func:`kinpractice.sim.world.set_default_gui`).
    """

    def __init__(self, config: PouringConfig, glass_xy_m, volume_l: float, seed: int = 0,
                 renderable: bool = True, gui: bool | None = None):
        from kinpractice.sim import Arm, PhysicsSettings, World
        from kinpractice.sim.ft_sensor import WristFTSensor
        from kinpractice.primitives.quaternion import quaternion_from_matrix
        from kinpractice.tasks.pouring.bottle import bottle_com_in_bottle_frame_m, create_bottle
        from kinpractice.tasks.pouring.glass import GlassShape, Scale, ScaleShape, create_glass
        from kinpractice.tasks.pouring.liquid import BottleShape
        from kinpractice.tasks.pouring.scene import PouringPhysics, add_floor_and_table

        self.config = config
        self.glass_xy_m = (float(glass_xy_m[0]), float(glass_xy_m[1]))
        self.volume_l = float(volume_l)
        self.bottle_shape = BottleShape()
        self.glass_shape = GlassShape()
        self.world = World(gui=gui, settings=PhysicsSettings(timestep_s=config.timestep_s,
                                                    solver_iterations=config.solver_iterations), ground=False)
        # A scene shown in the GUI is always drawn, liquid included.
        renderable = renderable or self.world.gui
        try:
            cid = self.world.client_id
            if not renderable:
                _unload_renderer(cid)
            floor, table = add_floor_and_table(cid, config.table_center_xy_m, config.table_half_xy_m,
                                               config.table_top_z_m)
            self.scale = Scale(cid, (*self.glass_xy_m, config.table_top_z_m), ScaleShape())
            self.glass_body = create_glass(cid, self.glass_shape, self.scale.pan_top_xyz_m)
            self.q_home = np.array(_home_joint_angles(config))
            self.arm = Arm(self.world, base_position_m=config.base_position_m, q_init=self.q_home)
            units = round(self.volume_l / config.unit_volume_l)
            self.bottle_body = create_bottle(cid, self.bottle_shape, units * config.unit_volume_l)
            # The body's base frame is its centre of mass (bottle.py); weld that point.
            com_in_flange = bottle_in_flange_position_m(config.grasp_height_m) + BOTTLE_IN_FLANGE_ROTATION @ (
                bottle_com_in_bottle_frame_m(self.bottle_shape, hollow=False))
            self.arm.attach_tool(self.bottle_body, com_in_flange, quaternion_from_matrix(BOTTLE_IN_FLANGE_ROTATION))
            # The compliant mode's payload model: the full bottle as a point mass at its centre of mass.
            self.arm.set_payload(self.bottle_shape.empty_mass_kg + units * config.unit_volume_l, com_in_flange)
            self.physics = PouringPhysics(
                client=cid, bottle_body=self.bottle_body, bottle_shape=self.bottle_shape, volume_l=self.volume_l,
                glass_body=self.glass_body, glass_shape=self.glass_shape, scale=self.scale,
                ground_bodies=(floor, table, self.scale.base, self.scale.pan), unit_volume_l=config.unit_volume_l,
                seed=seed, time_step_s=config.timestep_s, particle_visuals=renderable,
            )
            self.world.add_pre_step(self.physics.pre_step)
            self.world.add_post_step(self.physics.post_step)
            self.ft = WristFTSensor(self.arm)
            self._bottle_in_flange = np.eye(4)
            self._bottle_in_flange[:3, :3] = BOTTLE_IN_FLANGE_ROTATION
            self._bottle_in_flange[:3, 3] = bottle_in_flange_position_m(config.grasp_height_m)
        except BaseException:
            self.world.close()
            raise

    # ------------------------------------------------------------------ geometry
    def home_lip_m(self) -> np.ndarray:
        return _home_lip(self.config, self.bottle_shape)

    def pour_lip_m(self, glass_xy_m) -> np.ndarray:
        """Where the teacher holds the lip while pouring: above the rim, a little towards the bottle's side."""
        rim_z = self.scale.top_z_m + self.glass_shape.bottom_m + self.glass_shape.height_m
        # The bottle pours towards world -y, so "towards the bottle" is +y.
        return np.array([glass_xy_m[0], glass_xy_m[1] + self.config.lip_behind_centre_m,
                         rim_z + self.config.lip_above_rim_m])

    # ------------------------------------------------------------------ health
    def broken_reason(self) -> str | None:
        """Why the episode is broken (NaN state, exploding joints, bottle dropped), or None.

        Reads the joint state and the bottle pose from the simulator; a
        caller that already holds the joint state uses
        :meth:`joint_broken_reason` and :meth:`grasp_broken_reason`.
        """
        q, qd = self.arm.joint_state()
        return self.joint_broken_reason(q, qd) or self.grasp_broken_reason()

    def joint_broken_reason(self, q: np.ndarray, qd: np.ndarray) -> str | None:
        """Why the joint state (q rad, qd rad/s) is broken (non-finite, |qd| above 3x the limit), or None."""
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return "non-finite joint state (the simulation blew up)"
        if np.any(np.abs(qd) > 3.0 * self.arm.velocity_limits):
            j = int(np.argmax(np.abs(qd) / self.arm.velocity_limits))
            return f"exploding joint velocity: {self.arm.joint_names[j]} at {qd[j]:.2f} rad/s"
        return None

    def grasp_broken_reason(self) -> str | None:
        """"bottle dropped" if the bottle is more than 2 cm from where the grasp holds it, or None."""
        origin, _ = self.physics.bottle_frame()
        expected = (self.arm.flange_matrix() @ self._bottle_in_flange)[:3, 3]
        gap = float(np.linalg.norm(origin - expected))
        if not math.isfinite(gap) or gap > 0.02:
            return f"bottle dropped: {gap * 1000:.0f} mm away from the grasp"
        return None

    # ------------------------------------------------------------------ readings
    def settle_and_tare(self) -> None:
        """Hold at home for ``pre_settle_s`` and tare the scale with the empty glass on it."""
        self.arm.hold()
        self.world.step(int(round(self.config.pre_settle_s / self.config.timestep_s)))
        self.scale.tare()

    def static_force_n(self) -> np.ndarray:
        """World-frame wrist force at rest, averaged over ``ft_average_steps`` steps (newtons)."""
        self.arm.hold()
        return self.ft.measure(self.config.ft_average_steps).force_n

    def scale_l(self) -> float:
        """The scale reading as litres of water (1 kg/l)."""
        return self.scale.read_kg()

    def settle_liquid(self) -> float:
        """Hold still until no liquid is in flight and the glass contents are at rest; returns seconds waited."""
        from kinpractice.tasks.pouring import particles as pt

        self.arm.hold()
        dt = self.world.timestep_s
        pool = self.physics.pool
        waited = 0.0
        while waited < self.config.max_settle_s:
            self.world.step(12)
            waited += 12 * dt
            if self.physics.liquid.last_flow_m3_s > 0:
                continue
            # Particles frozen in the glass (static, always in state GLASS) have exactly zero
            # velocity: leaving them out of the maximum changes no decision and saves a read each.
            moving = np.flatnonzero(((pool.state == pt.FLIGHT) | (pool.state == pt.GLASS)) & ~pool.static)
            if len(moving) == 0 or np.max(pool.speeds(moving)) < self.config.rest_speed_m_s:
                if not np.any(pool.state == pt.FLIGHT):
                    break
        return waited

    def truth_l(self) -> dict[str, float]:
        return self.physics.ground_truth().litres()

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> PouringScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: Seconds between two checks that the bottle is still in the grasp during a rollout.
GRASP_CHECK_S = 0.05


class _RolloutMonitor:
    """``on_step_state`` of :meth:`Arm.track` in a rollout: records the tilt, stops a broken rollout.

    Every step: the bottle tilt (radians) is appended to ``tilt``, and the
    joint state that ``track`` just read is checked (non-finite, exploding
    velocity; :meth:`PouringScene.joint_broken_reason`), so those breaks stop
    the rollout at the step they happen. Every ``GRASP_CHECK_S`` seconds (12
    steps at 240 Hz) the bottle is checked against the grasp
    (:meth:`PouringScene.grasp_broken_reason`): it reads the bottle and
    gripper poses and costs about six joint checks, and a dropped bottle
    stays dropped, so a rollout whose bottle slips out is detected at most
    ``GRASP_CHECK_S`` seconds later (it fails with R = 0 either way; only
    the recorded trajectory is up to 11 steps longer and the reported gap
    larger). None of the checks changes the simulation: they only read it.
    """

    def __init__(self, scene: PouringScene):
        self.scene = scene
        self.tilt: list[float] = []
        self.reason: str | None = None
        self._tilt_rad = scene.physics.tilt_rad
        self._velocity_bound = 3.0 * scene.arm.velocity_limits
        self._grasp_every = max(1, int(round(GRASP_CHECK_S / scene.world.timestep_s)))
        self._steps = 0

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray) -> bool:
        self.tilt.append(self._tilt_rad())
        self._steps += 1
        # One cheap test for the common healthy case; NaN fails "<=", so it is caught here too.
        if not (np.isfinite(q).all() and (np.abs(qd) <= self._velocity_bound).all()):
            self.reason = self.scene.joint_broken_reason(q, qd)
        elif self._steps % self._grasp_every == 0:
            self.reason = self.scene.grasp_broken_reason()
        return self.reason is not None


def reward_eq7(glass_l: float, spill_l: float, target_l: float = TARGET_L) -> float:
    """Seed A eq. 7: R = 5 (0.2 - |0.2 - m_g| - m_s) clipped to [0, 1]; m_s below 0 (sensor noise) counts as 0."""
    return float(np.clip(5.0 * (target_l - abs(target_l - glass_l) - max(spill_l, 0.0)), 0.0, 1.0))


@dataclass
class PouringTask:
    """Pour 0.2 l into the glass at (x, y) from a bottle holding v litres (Task protocol; picklable).

    Parameters
    ----------
    config : PouringConfig
    """

    config: PouringConfig = field(default_factory=PouringConfig)
    name: str = "pouring"

    def __post_init__(self) -> None:
        c = self.config
        self.query_space = QuerySpace(
            names=("x", "y", "v"),
            units=("m", "m", "l"),
            low=(c.x_range_m[0], c.y_range_m[0], c.volume_range_l[0]),
            high=(c.x_range_m[1], c.y_range_m[1], c.volume_range_l[1]),
        )

    # ------------------------------------------------------------------ queries
    @property
    def bottle_capacity_l(self) -> float:
        from kinpractice.tasks.pouring.liquid import BottleShape

        return BottleShape().capacity_l

    def corner_queries(self) -> np.ndarray:
        """Seed A's eight demonstrations: the four corners of the rectangle x {0.3, 1.0} l, shape (8, 3)."""
        c = self.config
        return np.array([[x, y, v] for v in c.volume_range_l for x in c.x_range_m for y in c.y_range_m])

    def check_query(self, query) -> np.ndarray:
        """The query as a (3,) array, or ValueError (volume above the bottle's capacity, outside the bounds)."""
        q = np.asarray(query, dtype=float)
        if q.shape == (3,) and np.isfinite(q[2]) and q[2] > self.bottle_capacity_l:
            raise ValueError(
                f"volume v={q[2]:g} l is above the bottle's capacity of {self.bottle_capacity_l:.3f} l"
            )
        return self.query_space.validate(q)

    def home_joint_angles(self) -> np.ndarray:
        """The fixed start and end pose (radians): bottle upright at ``home_flange_m``."""
        return np.array(_home_joint_angles(self.config))

    # ------------------------------------------------------------------ teacher
    def demonstrate(self, query, seed: int = 0):
        """The scripted teacher pours at ``query`` by kinesthetic guiding; returns B's Recording."""
        from kinpractice.tasks.pouring.teacher import guide_pour

        q = self.check_query(query)
        with PouringScene(self.config, q[:2], q[2], seed) as scene:
            scene.settle_and_tare()
            recording = guide_pour(scene, q[2], q[:2], self.config.script, seed)
            scene.settle_liquid()
            recording.info.update({f"{k}_after_demo": v for k, v in scene.truth_l().items()})
            recording.info["scale_l_after_demo"] = scene.scale_l()
        if recording.info.get("broken"):
            raise ValueError(f"the teacher's demonstration at {q.tolist()} broke: {recording.info['broken']}")
        return recording

    # ------------------------------------------------------------------ rollout
    def execute(self, movement, query, seed: int = 0) -> Outcome:
        """Execute a joint-space DMP at ``query`` in a fresh world; never raises for a broken rollout.

        The DMP is rolled out from the home pose (its own ``y0`` is replaced by
        the task's start pose), checked against the joint position and velocity
        limits (a violation is reported as a failure, nothing is executed),
        tracked with the arm's position controller, then the arm holds until
        the liquid is at rest. R uses the scale and the static wrist force
        before and after, both at rest (module docstring).

        A rollout that breaks ends with R = 0 and a reason: a non-finite or
        exploding joint state stops it at the step it appears; a bottle
        slipping out of the grasp is checked every ``GRASP_CHECK_S`` = 50 ms
        and at the end of the movement, so it is detected at most 50 ms
        after it happens (see :class:`_RolloutMonitor`).
        """
        import pybullet

        q = self.check_query(query)
        try:
            return self._execute(movement, q, seed)
        # What a wild movement can make the simulation or the numerics raise is a failed rollout;
        # anything else (TypeError, AttributeError...) is a bug and propagates.
        except (pybullet.error, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            return Outcome(0.0, {}, {}, f"rollout broke: {type(exc).__name__}: {exc}")

    def _execute(self, movement, q: np.ndarray, seed: int) -> Outcome:
        from kinpractice.sim import KinematicChain, urdf
        from kinpractice.sim.arm import joint_limit_violation

        cfg = self.config
        home = self.home_joint_angles()
        if getattr(movement, "dof", 7) != 7:
            return Outcome(0.0, {}, {}, f"the movement has {movement.dof} DoFs; the arm has 7")
        traj = movement.rollout(dt=cfg.dmp_dt_s, duration=movement.tau, y0=home)
        chain = KinematicChain()
        # Tolerance 0: a command at the very limit is accepted, one beyond it is refused.
        reason = joint_limit_violation(
            traj.y, traj.yd, chain.lower, chain.upper, chain.velocity_limits, urdf.ARM_JOINTS, tolerance_rad=0.0
        )
        if reason is not None:
            return Outcome(0.0, {}, {"t": traj.t, "q_des": traj.y}, "joint limits: " + reason)
        # No camera looks at a rollout: build it without the renderer (faster, same physics).
        with PouringScene(cfg, q[:2], q[2], seed, renderable=False) as scene:
            scene.settle_and_tare()
            force_before = scene.static_force_n()
            monitor = _RolloutMonitor(scene)
            result = scene.arm.track(traj.t, traj.y, traj.yd, on_step_state=monitor)
            if monitor.reason is None and not result.stopped_early:
                # The last grasp check may be up to GRASP_CHECK_S old.
                monitor.reason = scene.grasp_broken_reason()
            trajectory = {"t": result.t, "q": result.q, "q_des": result.q_des, "tilt_rad": np.asarray(monitor.tilt)}
            if monitor.reason is not None:
                return Outcome(0.0, {}, trajectory, monitor.reason)
            scene.settle_liquid()
            reason = scene.broken_reason()
            if reason is not None:
                return Outcome(0.0, {}, trajectory, reason)
            force_after = scene.static_force_n()
            glass_l = scene.scale_l()
            truth = scene.truth_l()
        from kinpractice.tasks.pouring.scene import liquid_left_from_forces_l

        poured_l = liquid_left_from_forces_l(force_before, force_after)
        spill_l = poured_l - glass_l
        measurements = {
            "glass_l": glass_l,
            "spill_l": spill_l,
            "poured_l": poured_l,
            "glass_l_true": truth["glass_l"],
            "spill_l_true": truth["spilled_l"],
            "poured_l_true": truth["initial_l"] - truth["bottle_l"],
            "in_flight_l_true": truth["flight_l"],
            "glass_error_l": glass_l - truth["glass_l"],
            "poured_error_l": poured_l - (truth["initial_l"] - truth["bottle_l"]),
            "max_tracking_error_rad": result.max_error_rad,
        }
        for k, v in measurements.items():
            if not math.isfinite(v):
                return Outcome(0.0, measurements, trajectory, f"non-finite reading {k}")
        return Outcome(reward_eq7(glass_l, spill_l), measurements, trajectory, None)


# ---------------------------------------------------------------------- knowledge
def fit_demonstration(recording, n_basis: int = N_BASIS):
    """Joint-space DMP (seed A eqs. 2-5, N = 20 basis functions) fitted to a recording's y, yd, ydd."""
    from kinpractice.primitives import DMP

    return DMP.fit(recording.t, recording.y, n_basis=n_basis, yd=recording.yd, ydd=recording.ydd)


def movement_record(task: PouringTask, query, dmp, recording=None, outcome: Outcome | None = None,
                    seed: int | None = None, source: str = "demonstration"):
    """A knowledge-database :class:`~kinpractice.knowledge.Movement` for a pouring DMP.

    ``parameters`` = ``dmp.to_vector()``; ``layout`` says how to read it back
    (``DMP.from_vector(parameters, y0, n_basis)``); ``trajectory`` is the
    recording (t, y, yd, ydd, tool pose) when given, else the executed one;
    ``reward`` and ``measurements`` come from the replay ``outcome``.
    """
    from kinpractice.knowledge import Movement, dmp_layout

    layout = {**dmp_layout(dmp), "joint_names": list(recording.joint_names) if recording is not None else []}
    if recording is not None:
        trajectory = {"t": recording.t, "y": recording.y, "yd": recording.yd, "ydd": recording.ydd,
                      "tool_pos": recording.tool_pos, "tool_quat": recording.tool_quat}
    elif outcome is not None:
        trajectory = {k: np.asarray(v) for k, v in outcome.trajectory.items()}
    else:
        trajectory = {}
    extra = {}
    if recording is not None:
        extra["teacher"] = {k: (v if isinstance(v, (str, int)) else float(v)) for k, v in recording.info.items()}
    if outcome is not None and outcome.failure:
        extra["failure"] = outcome.failure
    return Movement(
        task=task.name,
        query=np.asarray(query, dtype=float),
        parameters=dmp.to_vector(),
        layout=layout,
        trajectory=trajectory,
        source=source,
        reward=None if outcome is None else float(outcome.reward),
        measurements={} if outcome is None else dict(outcome.measurements),
        seed=seed,
        extra=extra,
    )


# ---------------------------------------------------------------------- command line
def load_queries_file(path, task: PouringTask) -> np.ndarray:
    """Queries from a JSON file holding a list of [x, y, v] (metres, metres, litres); every one validated."""
    return _load_queries(path, task.query_space, check=task.check_query)


def parse_query(text: str, task: PouringTask) -> np.ndarray:
    """``"X,Y,V"`` (metres, metres, litres) -> validated query."""
    parts = str(text).split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ValueError(f"--query must be X,Y,V (three numbers: metres, metres, litres), got {text!r}")
    return task.check_query(values)


def _check_output_path(path, suffix: str | None = None):
    from pathlib import Path

    path = Path(path)
    if suffix is not None and path.suffix.lower() != suffix:
        raise ValueError(f"--out must name a {suffix} file, got {str(path)!r}")
    if path.is_dir():
        raise IsADirectoryError(f"--out {path} is a directory")
    if not path.parent.exists():
        raise FileNotFoundError(f"the directory of --out {path} does not exist")
    return path


def record_demonstrations(task: PouringTask, queries, kb, seed: int = 0, progress: bool = True, log=print):
    """Demonstrate at every query, fit the DMP (N = 20), replay it open loop, add the Movement to ``kb``.

    Returns a list of (movement id, query, Outcome of the replay).
    """
    from kinpractice.progress import Progress

    results = []
    queries = list(queries)
    bar = Progress(len(queries), desc="pouring demonstrations", unit="demo", enabled=progress)
    for k, q in enumerate(queries):
        recording = task.demonstrate(q, seed=seed + k)
        dmp = fit_demonstration(recording)
        outcome = task.execute(dmp, q, seed=seed + k)
        movement_id = kb.add(movement_record(task, q, dmp, recording, outcome, seed=seed + k))
        m = outcome.measurements
        line = (f"demo {movement_id}: q=[{q[0]:.3f}, {q[1]:.3f}, {q[2]:.2f}] R={outcome.reward:.3f}"
                + (f" glass={m['glass_l']:.3f} l (true {m['glass_l_true']:.3f}) poured={m['poured_l']:.3f} l "
                   f"(true {m['poured_l_true']:.3f}) spill={m['spill_l']:.3f} l (true {m['spill_l_true']:.3f})"
                   if m else "") + (f" FAILED: {outcome.failure}" if outcome.failed else ""))
        if log is not None:
            (bar.write if progress else log)(line)
        results.append((movement_id, q, outcome))
        bar.update(1)
    bar.close()
    return results


def _run_record(args) -> int:
    from kinpractice.knowledge import KnowledgeBase

    task = PouringTask()
    queries = task.corner_queries() if args.queries is None else load_queries_file(args.queries, task)
    out = _check_output_path(args.out)
    with KnowledgeBase(out, create=True) as kb:
        results = record_demonstrations(task, queries, kb, seed=args.seed, progress=not args.no_progress)
    rewards = [o.reward for _, _, o in results]
    print(f"recorded {len(results)} pouring demonstrations in {out}; replay R min {min(rewards):.3f}, "
          f"mean {np.mean(rewards):.3f}")
    return 0


def register_record(subparsers) -> str:
    """Add ``record pouring`` (the extension point of :mod:`kinpractice.commands.record`); returns the task name."""
    p = subparsers.add_parser(
        "pouring", help="record pouring demonstrations (default: seed A's eight) into a knowledge database",
        description="The scripted teacher pours 0.2 l at every query by kinesthetic guiding; each demonstration "
                    "is fitted as a DMP (20 basis functions), replayed open loop and stored with its reward.",
    )
    p.add_argument("--out", required=True, help="knowledge database file (SQLite), created if missing")
    p.add_argument("--queries", default=None,
                   help="JSON file with a list of [x, y, v] (m, m, l); default: the four corners x {0.3, 1.0} l")
    p.add_argument("--seed", type=int, default=0, help="seed of the first demonstration (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_run_record)
    return "pouring"


def render_pour(task: PouringTask, query, out, seed: int = 0, fps: float = 10.0, width: int = 640,
                height: int = 480) -> dict:
    """Animated GIF of the teacher's pour at ``query`` (TinyRenderer, camera on the lip and the glass)."""
    from kinpractice.sim.camera import Camera
    from kinpractice.tasks.pouring.render import pour_camera
    from kinpractice.tasks.pouring.teacher import guide_pour

    q = task.check_query(query)
    frames = []
    with PouringScene(task.config, q[:2], q[2], seed) as scene:
        scene.settle_and_tare()
        camera = pour_camera(scene, q[:2], width, height)
        every = max(1, int(round(1.0 / (fps * scene.world.timestep_s))))
        count = {"n": 0}

        def grab() -> None:
            count["n"] += 1
            if count["n"] % every == 0:
                frames.append(camera.frame())

        frames.append(camera.frame())
        scene.world.add_post_step(grab)
        recording = guide_pour(scene, q[2], q[:2], task.config.script, seed)
        scene.settle_liquid()
        scene.world.remove_post_step(grab)
        frames.append(camera.frame())
        glass_l = scene.scale_l()
    Camera.save_gif(frames, out, fps=fps)
    return {"frames": len(frames), "glass_l": glass_l, "duration_s": recording.duration_s}


def _run_render(args) -> int:
    task = PouringTask()
    query = parse_query(args.query, task)
    if not (0 < args.fps <= 50):
        raise ValueError(f"--fps must be in (0, 50], got {args.fps}")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise ValueError(f"--width and --height must be 16..4096 pixels, got {args.width}x{args.height}")
    if args.compare:
        from kinpractice.experiments.before_after import render_before_after

        if len(args.compare) > 2:
            raise ValueError(f"--compare takes one or two databases, got {len(args.compare)}")
        out = _check_output_path(args.out)
        dbs = list(args.compare) + [None] * (2 - len(args.compare))
        info = render_before_after(task, dbs[0], dbs[1], query, out, seed=args.seed, fps=args.fps,
                                   width=2 * args.width, height=args.height)
        print(f"wrote {out}: before practice {info['before']['glass_l']:.3f} l, after practice "
              f"{info['after']['glass_l']:.3f} l in the glass (target {TARGET_L} l)")
        return 0
    out = _check_output_path(args.out, ".gif")
    info = render_pour(task, query, out, seed=args.seed, fps=args.fps, width=args.width, height=args.height)
    print(f"wrote {out}: {info['frames']} frames of a {info['duration_s']:.1f} s pour; "
          f"the scale reads {info['glass_l']:.3f} l")
    return 0


def register_render(subparsers) -> str:
    """Add ``render pouring`` (the extension point of :mod:`kinpractice.commands.render`); returns the task name."""
    p = subparsers.add_parser("pouring", help="animated GIF of the teacher's pour at a query point")
    p.add_argument("--query", required=True, help="X,Y,V: glass position (m, m) and litres in the bottle")
    p.add_argument("--out", required=True, help="output .gif file")
    p.add_argument("--seed", type=int, default=0, help="seed of the teacher (default 0)")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second of the GIF (default 10)")
    p.add_argument("--width", type=int, default=640, help="image width in pixels (default 640; per pour with --compare)")
    p.add_argument("--height", type=int, default=480, help="image height in pixels (default 480)")
    p.add_argument("--compare", nargs="+", metavar="DB", default=None,
                   help="render the generalized pour before and after practice side by side (.gif or .png): one "
                        "database grown by practice (before = its demonstrations only), or DB_BEFORE DB_AFTER")
    p.set_defaults(func=_run_render)
    return "pouring"


__all__ = [
    "N_BASIS",
    "TARGET_L",
    "PouringConfig",
    "PouringScene",
    "PouringTask",
    "fit_demonstration",
    "load_queries_file",
    "movement_record",
    "parse_query",
    "record_demonstrations",
    "register_record",
    "register_render",
    "render_pour",
    "reward_eq7",
]
