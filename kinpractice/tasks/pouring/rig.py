"""The pouring rig: one episode's pybullet world with the arm holding the bottle over a glass on a scale.

:class:`PouringScene` builds the table, the kitchen scale with the glass at
(x, y), and the Talos left arm at its home pose holding the bottle; it reads
the sensors through a :class:`~kinpractice.tasks.pouring.sensors.SensorModel`
and reports the simulator's bookkeeping beside them.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from kinpractice.tasks.pouring.config import PouringConfig
from kinpractice.tasks.pouring.teacher import (
    BOTTLE_IN_FLANGE_ROTATION,
    bottle_in_flange_position_m,
    flange_pose_for,
    lip_in_bottle_m,
)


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


def _never_collide_with_floor(client: int, floor: int, arm_body: int) -> None:
    """Drop the floor plane's collision pairs with every link of the arm.

    The floor's bounding box is infinite, so Bullet kept a pair for each of
    the arm's 17 links and tested its convex hull against the plane at every
    step: about 6 % of a rollout's stepping (callgrind), for contacts that
    cannot occur (the shoulder is at 1.05 m; over random joint angles within
    the limits no link's box comes below 0.5 m; ``tests/test_pouring_speed.py``).
    """
    from kinpractice.sim._silence import import_pybullet

    pybullet = import_pybullet()
    for link in range(-1, pybullet.getNumJoints(arm_body, physicsClientId=client)):
        pybullet.setCollisionFilterPair(floor, arm_body, -1, link, 0, physicsClientId=client)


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
        Seeds the liquid's release positions across the mouth and, through
        their own streams, the sensor noise and the trial's variation.
    sensors : SensorModel, optional
        Noise, resolution and settling of the scale and the wrist F/T, and
        the trial-to-trial variation of the glass position, the liquid and
        the grasp (:mod:`~kinpractice.tasks.pouring.sensors`); None or an
        ideal model reads the simulator as it is.
    renderable : bool
        False for a scene no camera will look at (a learner's rollout): the
        client's TinyRenderer plugin is unloaded before any body is created,
        and the particles and the arm get no visual shape. pybullet converts the shapes
        of every new body for that renderer, which made a particle cost
        0.26 ms of CPU to create instead of 0.02 ms and the scene 55 ms to
        build instead of 40 ms (measured); camera images of such a scene are
        black. The physics does not depend on it (same bits, tested).
    gui : bool or None
        Build the scene in the pybullet GUI (``World(gui=...)``; None: the
        process default, :func:`kinpractice.sim.world.set_default_gui`).
    """

    def __init__(self, config: PouringConfig, glass_xy_m, volume_l: float, seed: int = 0,
                 renderable: bool = True, sensors=None, gui: bool | None = None):
        from kinpractice.sim import Arm, PhysicsSettings, World
        from kinpractice.sim.ft_sensor import WristFTSensor
        from kinpractice.primitives.quaternion import quaternion_from_matrix
        from kinpractice.tasks.pouring.bottle import bottle_com_in_bottle_frame_m, create_bottle
        from kinpractice.tasks.pouring.glass import GlassShape, Scale, ScaleShape, create_glass
        from kinpractice.tasks.pouring.liquid import BottleShape
        from kinpractice.tasks.pouring.scene import PouringPhysics, add_floor_and_table
        from kinpractice.tasks.pouring.sensors import ScaleDisplay, SensorModel, TrialVariation, WristForceReader

        self.config = config
        self.sensors = SensorModel.ideal() if sensors is None else sensors
        self.variation = TrialVariation.draw(self.sensors, seed)
        v = self.variation
        #: The query's glass position; the glass itself stands at ``glass_xy_m`` (trial variation).
        self.query_xy_m = (float(glass_xy_m[0]), float(glass_xy_m[1]))
        self.glass_xy_m = (self.query_xy_m[0] + v.glass_offset_m[0], self.query_xy_m[1] + v.glass_offset_m[1])
        # The bottle cannot hold more than its capacity, whatever the trial adds.
        self.volume_l = min(float(volume_l) + v.volume_offset_l, BottleShape().capacity_l)
        self.bottle_shape = BottleShape()
        self.glass_shape = GlassShape()
        # A scene no camera looks at recycles the client of the last such scene (World(recycle=...)).
        self.world = World(gui=gui, settings=PhysicsSettings(timestep_s=config.timestep_s,
                                                    solver_iterations=config.solver_iterations), ground=False,
                           recycle=not renderable)
        # A scene shown in the GUI is always drawn, liquid included.
        renderable = renderable or self.world.gui
        try:
            cid = self.world.client_id
            if not renderable and not self.world.recycled:
                # A recycled client comes from a scene like this one: its renderer is gone already.
                _unload_renderer(cid)
            floor, table = add_floor_and_table(cid, config.table_center_xy_m, config.table_half_xy_m,
                                               config.table_top_z_m)
            self.scale = Scale(cid, (*self.glass_xy_m, config.table_top_z_m), ScaleShape())
            self.glass_body = create_glass(cid, self.glass_shape, self.scale.pan_top_xyz_m)
            self.q_home = np.array(_home_joint_angles(config))
            self.arm = Arm(self.world, base_position_m=config.base_position_m, q_init=self.q_home, visuals=renderable)
            _never_collide_with_floor(cid, floor, self.arm.body_id)
            units = round(self.volume_l / config.unit_volume_l)
            self.bottle_body = create_bottle(cid, self.bottle_shape, units * config.unit_volume_l)
            # The body's base frame is its centre of mass (bottle.py); weld that point.
            bottle_rot = BOTTLE_IN_FLANGE_ROTATION if v.grasp_rotation is None else (
                v.grasp_rotation @ BOTTLE_IN_FLANGE_ROTATION)
            bottle_pos = bottle_in_flange_position_m(config.grasp_height_m)
            if not v.is_none:
                bottle_pos = bottle_pos + np.asarray(v.grasp_offset_m)
            com_in_flange = bottle_pos + bottle_rot @ bottle_com_in_bottle_frame_m(self.bottle_shape, hollow=False)
            self.arm.attach_tool(self.bottle_body, com_in_flange, quaternion_from_matrix(bottle_rot))
            # The compliant mode's payload model: the full bottle as a point mass at its centre of mass.
            self.arm.set_payload(self.bottle_shape.empty_mass_kg + units * config.unit_volume_l, com_in_flange)
            self.physics = PouringPhysics(
                client=cid, bottle_body=self.bottle_body, bottle_shape=self.bottle_shape, volume_l=self.volume_l,
                glass_body=self.glass_body, glass_shape=self.glass_shape, scale=self.scale,
                ground_bodies=(floor, table, self.scale.base, self.scale.pan), unit_volume_l=config.unit_volume_l,
                seed=seed, time_step_s=config.timestep_s, particle_visuals=renderable,
                discharge_coefficient=config.discharge_coefficient,
                discharge_volume_exponent=config.discharge_volume_exponent,
            )
            self.world.add_pre_step(self.physics.pre_step)
            self.world.add_post_step(self.physics.post_step)
            self.ft = WristFTSensor(self.arm)
            self._bottle_in_flange = np.eye(4)
            self._bottle_in_flange[:3, :3] = bottle_rot
            self._bottle_in_flange[:3, 3] = bottle_pos
            self.display: ScaleDisplay | None = None
            self.force_reader: WristForceReader | None = None
            if not self.sensors.is_ideal:
                physics = self.physics
                self.display = ScaleDisplay(
                    self.sensors, self.scale, config.timestep_s, seed,
                    extra_load_kg=lambda: physics.spilled_on_pan_units * physics.pool.mass_kg)
                self.world.add_post_step(self.display.sample)
                self.force_reader = WristForceReader(self.sensors, self.ft, lambda: physics.time_s, seed)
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
        if self.display is not None:
            self.display.tare()
        else:
            self.scale.tare()

    def static_force_n(self) -> np.ndarray:
        """World-frame wrist force at rest, averaged over ``ft_average_steps`` steps (newtons)."""
        self.arm.hold()
        if self.force_reader is not None:
            return self.force_reader.measure_force_n(self.config.ft_average_steps)
        return self.ft.measure(self.config.ft_average_steps).force_n

    def scale_l(self) -> float:
        """The scale reading as litres of water (1 kg/l): the display's, quantized, when the sensors are noisy."""
        return self.display.read_kg() if self.display is not None else self.scale.read_kg()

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
        """The simulator's bookkeeping, litres (``ground_truth().litres()``), plus the spill lying on the pan."""
        out = self.physics.ground_truth().litres()
        out["spilled_on_pan_l"] = self.physics.spilled_on_pan_units * self.physics.unit_volume_l
        return out

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> PouringScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

