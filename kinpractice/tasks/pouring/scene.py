"""The pouring physics: liquid in the bottle, particles, glass on the scale, ground truth.

:class:`PouringPhysics` works with any bottle body, however it is held (the
Talos gripper, or the :class:`KinematicHolder` stand-in used by the physics
tests). Call :meth:`PouringPhysics.pre_step` before and
:meth:`PouringPhysics.post_step` after every ``p.stepSimulation`` (or
:meth:`PouringPhysics.step` to do all three).

Two modes share everything outside the bottle:

- ``"reduced"`` (default): :class:`~kinpractice.tasks.pouring.liquid.ReducedLiquid`
  drains through the mouth, releases one particle per unit volume at the
  wetted part of the mouth with the mean through-velocity Q / A_wet plus the
  mouth's own velocity, and lowers the bottle body's mass (so a wrist F/T
  sensor feels it).
- ``"particles"``: the all-particle reference; a hollow bottle filled with
  particles, the liquid leaves by physics alone.

Ground truth: every unit of liquid is in exactly one class (bottle, flight,
glass, spilled; see :mod:`~kinpractice.tasks.pouring.particles`), counted in
integers, so ``bottle + flight + glass + spilled == initial`` at every step.
The sensors (scale constraint force, wrist force) never read these counts.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from kinpractice.sim._silence import import_pybullet

from kinpractice.primitives.quaternion import quaternion_from_matrix, wxyz_from_matrices, xyzw_from_wxyz
from kinpractice.tasks.pouring import particles as pt
from kinpractice.tasks.pouring.bottle import bottle_com_in_bottle_frame_m, create_bottle, set_bottle_mass
from kinpractice.tasks.pouring.glass import GlassShape, Scale, ScaleShape, create_glass, glass_contents_mask
from kinpractice.tasks.pouring.liquid import (
    DISCHARGE_COEFFICIENT,
    DISCHARGE_VOLUME_EXPONENT,
    GRAVITY_M_S2,
    M3_PER_L,
    WATER_DENSITY_KG_M3,
    BottleShape,
    ReducedLiquid,
)

p = import_pybullet()

DEFAULT_TIME_STEP_S = 1.0 / 240.0

#: Particle states the classification reads back from the simulator (indexed by state).
_LIVE_STATE = np.zeros(len(pt.STATE_NAMES), dtype=bool)
_LIVE_STATE[[pt.BOTTLE, pt.FLIGHT, pt.GLASS]] = True
_GLASS_MOVED_RAD = math.radians(3.0)


def configure_client(client: int, time_step_s: float = DEFAULT_TIME_STEP_S, solver_iterations: int = 10) -> None:
    """Gravity, time step, solver iterations and a small contact breaking threshold.

    contactBreakingThreshold = 2 mm (default 2 cm) keeps far fewer stale
    contact points between the many small spheres, several times faster; it
    persists across connections, so every client sets it explicitly. Ten
    solver iterations suffice: settled particles are frozen (see
    :class:`PouringPhysics`), and the scale and F/T readings are time averages
    that do not depend on how well one step converges (measured: 20 iterations
    are 1.6x slower and change the scale reading by < 0.01 g).
    """
    from kinpractice.sim.world import PhysicsSettings, apply_settings

    apply_settings(client, PhysicsSettings(
        timestep_s=time_step_s, solver_iterations=solver_iterations, gravity_m_s2=(0.0, 0.0, -GRAVITY_M_S2)
    ))


def add_table(client: int, table_center_xy=(0.6, 0.0), table_half_xy=(0.5, 0.6), table_top_z_m: float = 0.75,
              *, urdf: bool | None = None) -> int:
    """A static table box standing on z = 0; returns its body id.

    ``urdf``: load ``kinpractice/robots/table.urdf`` (the same body, tested);
    None: when the size is the pouring task's, which the file holds.
    """
    half = [table_half_xy[0], table_half_xy[1], 0.5 * table_top_z_m]
    from kinpractice.robots.generate import table_size

    same_size = (tuple(float(v) for v in table_half_xy), float(table_top_z_m)) == table_size()
    if urdf is None:
        urdf = same_size
    if urdf:
        if not same_size:
            raise ValueError(f"table.urdf holds the table of size {table_size()}, not {table_half_xy}, {table_top_z_m}")
        from kinpractice.robots import load

        return load(client, "table", [table_center_xy[0], table_center_xy[1], 0.5 * table_top_z_m])
    table = p.createMultiBody(
        0.0,
        p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client),
        p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.45, 0.3, 1], physicsClientId=client),
        [table_center_xy[0], table_center_xy[1], 0.5 * table_top_z_m],
        physicsClientId=client,
    )
    p.changeDynamics(table, -1, lateralFriction=0.8, restitution=0.0, physicsClientId=client)
    return table


def add_floor(client: int) -> int:
    """A static plane at z = 0; returns its body id (the sim ``World`` has its own: ``world.ground_id``)."""
    floor = p.createMultiBody(0.0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client), physicsClientId=client)
    p.changeDynamics(floor, -1, lateralFriction=0.8, restitution=0.0, physicsClientId=client)
    return floor


def add_floor_and_table(client: int, table_center_xy=(0.6, 0.0), table_half_xy=(0.5, 0.6), table_top_z_m: float = 0.75):
    """:func:`add_floor` and :func:`add_table`; returns (floor_id, table_id)."""
    return add_floor(client), add_table(client, table_center_xy, table_half_xy, table_top_z_m)


def liquid_left_from_forces_l(force_before_N, force_after_N) -> float:
    """Litres that left the bottle from the static wrist force before and after the pour (structured-exploration paper, sec. IV).

    m = (F_before - F_after) . (-g_hat) / g, with world-frame force vectors
    (the load the sensor carries, pointing down), water 1 kg/l.
    """
    fb, fa = np.asarray(force_before_N, dtype=float), np.asarray(force_after_N, dtype=float)
    if fb.shape != (3,) or fa.shape != (3,):
        raise ValueError(f"forces must be 3-vectors in the world frame (N), got shapes {fb.shape}, {fa.shape}")
    down = np.array([0.0, 0.0, -1.0])
    return float(np.dot(fb - fa, down) / GRAVITY_M_S2 / (WATER_DENSITY_KG_M3 * M3_PER_L))


class KinematicHolder:
    """Stand-in for the gripper: a fixed constraint from the world to the bottle, pose driven each step.

    The constraint force is the static load the holder carries (as a wrist
    F/T sensor would read it), filtered over ``filter_steps`` samples.
    """

    def __init__(self, client: int, body: int, filter_steps: int = 60, max_force_N: float = 2000.0):
        self.client, self.body = client, body
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client)
        self.constraint = p.createConstraint(
            body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos, childFrameOrientation=orn, physicsClientId=client
        )
        p.changeConstraint(self.constraint, maxForce=max_force_N, physicsClientId=client)
        self.max_force_N = max_force_N
        self._samples: deque[np.ndarray] = deque(maxlen=filter_steps)

    def set_com_pose(self, position_m, rotation) -> None:
        """Drive the bottle's centre of mass to ``position_m`` (m) with body rotation matrix ``rotation``."""
        p.changeConstraint(
            self.constraint, jointChildPivot=list(position_m),
            jointChildFrameOrientation=_pybullet_quat_from_matrix(np.asarray(rotation, dtype=float)),
            maxForce=self.max_force_N, physicsClientId=self.client,
        )

    def sample(self) -> None:
        f = np.asarray(p.getConstraintState(self.constraint, physicsClientId=self.client)[:3], dtype=float)
        # The constraint pushes the bottle up; the load it carries is the opposite.
        self._samples.append(-f)

    def load_force_N(self) -> np.ndarray:
        """Filtered world-frame load on the holder, newtons."""
        if not self._samples:
            raise ValueError("KinematicHolder has no samples yet: call sample() after stepping")
        return np.mean(self._samples, axis=0)


@dataclass
class GroundTruth:
    """Simulator bookkeeping of the liquid, integer units of ``unit_volume_l`` litres."""

    unit_volume_l: float
    initial: int
    bottle: int
    flight: int
    glass: int
    spilled: int

    def litres(self) -> dict[str, float]:
        u = self.unit_volume_l
        return {
            "initial_l": self.initial * u, "bottle_l": self.bottle * u, "flight_l": self.flight * u,
            "glass_l": self.glass * u, "spilled_l": self.spilled * u,
        }

    @property
    def left_bottle(self) -> int:
        return self.initial - self.bottle


class PouringPhysics:
    """Liquid, particles, glass and scale for one episode (build a fresh world per episode).

    Parameters
    ----------
    client : int
        pybullet client (already configured with :func:`configure_client`).
    bottle_body : int
        The bottle, made with :func:`create_bottle` (``hollow=True`` for mode "particles"),
        held by anything (a gripper weld, a :class:`KinematicHolder`).
    bottle_shape : BottleShape
    volume_l : float
        Initial liquid, litres (quantized to whole units).
    glass_body : int
    glass_shape : GlassShape
    scale : Scale
    ground_bodies : sequence of int
        Bodies whose touch outside the glass means "spilled" (floor, table, scale parts).
    mode : "reduced" or "particles"
    unit_volume_l : float
        Litres per particle (2 ml default: the poured-volume resolution).
    seed : int
        Seeds the release positions across the mouth.
    time_step_s : float
    pool_capacity : int or None
        Most particles the pool may create (default: all the liquid, so any
        pour fits; they are created in chunks as needed).
    rest_spill_s : float
        A particle at rest (< 2 cm/s) outside the glass for this long is spilled.
    particle_friction : float or None
        Lateral friction of the particles (default 0.1 reduced, 0 all-particle).
    freeze_settled : bool
        Particles at rest in the glass (slower than ``settle_speed_m_s`` for
        ``settle_time_s``; 5 cm/s for 0.08 s: a bounce's apex is that slow for
        only ~10 ms) become static and asleep, and their mass moves into the
        glass body: the scale reading stays physical (the pan carries the
        heavier glass), and a heap of 200 static asleep spheres costs 0.05 ms
        per step against 5.6 ms dynamic (measured). The glass
        contents then no longer flow: if the glass is moved (more than 3 mm or
        3 degrees from where it stood at the first freeze) every frozen
        particle becomes dynamic again.
    particle_visuals : bool
        Draw the particles (False: invisible to cameras, cheaper to create).
    discharge_coefficient, discharge_volume_exponent : float
        C_1 and k of the reduced model's flow law C_d(V) = C_1 (V / 1 l)^k (mode "reduced" only;
        :mod:`~kinpractice.tasks.pouring.liquid`).
    fill_jitter_m, fill_settle_s : float
        How the all-particle bottle is filled (mode "particles"; see :meth:`_fill_bottle`).
    classify_every : int
        Classify the particles every this many steps (4: 60 Hz at 240 Hz
        stepping). The classes always partition the units, so the
        bookkeeping is exact at every step; :meth:`ground_truth` classifies
        afresh before it answers.
    """

    def __init__(
        self,
        client: int,
        bottle_body: int,
        bottle_shape: BottleShape,
        volume_l: float,
        glass_body: int,
        glass_shape: GlassShape,
        scale: Scale,
        ground_bodies,
        *,
        mode: str = "reduced",
        unit_volume_l: float = 0.002,
        seed: int = 0,
        time_step_s: float = DEFAULT_TIME_STEP_S,
        pool_capacity: int | None = None,
        rest_spill_s: float = 1.0,
        particle_friction: float | None = None,
        freeze_settled: bool = True,
        classify_every: int = 4,
        settle_speed_m_s: float = 0.05,
        settle_time_s: float = 0.08,
        particle_visuals: bool = True,
        discharge_coefficient: float = DISCHARGE_COEFFICIENT,
        discharge_volume_exponent: float = DISCHARGE_VOLUME_EXPONENT,
        fill_jitter_m: float = 0.0,
        fill_settle_s: float = 0.3,
    ):
        if mode not in ("reduced", "particles"):
            raise ValueError(f"mode must be 'reduced' or 'particles', got {mode!r}")
        self.client, self.mode = client, mode
        self.bottle_body, self.bottle_shape = bottle_body, bottle_shape
        self.glass_body, self.glass_shape, self.scale = glass_body, glass_shape, scale
        self.ground_bodies = tuple(int(b) for b in ground_bodies)
        self.time_step_s, self.rest_spill_s = float(time_step_s), float(rest_spill_s)
        self.rng = np.random.default_rng(seed)
        self.time_s = 0.0
        self.n_steps = 0
        self.unit_volume_l = unit_volume_l
        if fill_jitter_m < 0 or fill_settle_s <= 0:
            raise ValueError(f"need fill_jitter_m >= 0 and fill_settle_s > 0, got {fill_jitter_m}, {fill_settle_s}")
        self.fill_jitter_m, self.fill_settle_s = float(fill_jitter_m), float(fill_settle_s)
        self.liquid = (ReducedLiquid(bottle_shape, volume_l, unit_volume_l, discharge_coefficient,
                                     discharge_volume_exponent)
                       if mode == "reduced" else None)
        initial = self.liquid.initial_units if self.liquid else int(round(volume_l / unit_volume_l))
        self.initial_units = initial
        capacity = initial if pool_capacity is None else int(pool_capacity)
        if capacity < (0 if mode == "reduced" else initial):
            raise ValueError(f"pool_capacity {capacity} is below the {initial} particles the all-particle bottle needs")
        friction = particle_friction if particle_friction is not None else (0.1 if mode == "reduced" else 0.0)
        self.pool = pt.ParticlePool(
            client, capacity, unit_volume_l, separation_s=0.08 if mode == "reduced" else 0.0, friction=friction,
            visuals=particle_visuals,
        )
        if classify_every < 1:
            raise ValueError(f"classify_every must be >= 1, got {classify_every}")
        self.classify_every = int(classify_every)
        self._classified_at_step = -1
        self.freeze_settled = bool(freeze_settled)
        if settle_speed_m_s <= 0 or settle_time_s < 0:
            raise ValueError(f"need settle_speed_m_s > 0 and settle_time_s >= 0, got {settle_speed_m_s}, {settle_time_s}")
        self.settle_speed_m_s, self.settle_time_s = float(settle_speed_m_s), float(settle_time_s)
        self.glass_empty_mass_kg = p.getDynamicsInfo(glass_body, -1, physicsClientId=client)[0]
        self._glass_rest_pose = None
        #: Spilled units that landed on the scale's pan (frozen with no mass: the scale does not feel them).
        self.spilled_on_pan_units = 0
        self.bottle_com_local_m = bottle_com_in_bottle_frame_m(bottle_shape, hollow=(mode == "particles"))
        if mode == "reduced":
            self.pool.ignore_collisions_with(bottle_body, -1)
            self._set_bottle_mass()
        else:
            self._fill_bottle()

    # ------------------------------------------------------------------ geometry
    def bottle_frame(self):
        """Bottle frame (origin: inside-bottom centre) in the world: position (3,), rotation (3, 3)."""
        return self._frame_from_pose(*p.getBasePositionAndOrientation(self.bottle_body, physicsClientId=self.client))

    def _frame_from_pose(self, pos, orn):
        """Bottle frame from the body's pybullet base pose (centre of mass, quaternion (x, y, z, w))."""
        rot = np.asarray(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.asarray(pos) - rot @ self.bottle_com_local_m, rot

    def bottle_velocity(self, point_m: np.ndarray) -> np.ndarray:
        """World velocity of a point rigidly attached to the bottle, metres per second."""
        lin, ang = p.getBaseVelocity(self.bottle_body, physicsClientId=self.client)
        com = p.getBasePositionAndOrientation(self.bottle_body, physicsClientId=self.client)[0]
        return np.asarray(lin) + np.cross(ang, np.asarray(point_m) - np.asarray(com))

    def tilt_rad(self) -> float:
        """Angle of the bottle axis from the world vertical, radians: arccos(R_zz), R_zz = 1 - 2 (x^2 + y^2)."""
        return _tilt_from_quat_xyzw(p.getBasePositionAndOrientation(self.bottle_body, physicsClientId=self.client)[1])

    def _inside_bottle(self, positions: np.ndarray) -> np.ndarray:
        origin, rot = self.bottle_frame()
        local = (positions - origin) @ rot
        radial = np.hypot(local[:, 0], local[:, 1])
        inside = np.zeros(len(positions), dtype=bool)
        for z0, z1, r in self.bottle_shape.sections:
            inside |= (local[:, 2] >= z0 - 0.002) & (local[:, 2] <= z1) & (radial <= r)
        return inside

    # ------------------------------------------------------------------ setup
    def _set_bottle_mass(self) -> None:
        liquid_kg = self.liquid.units * self.unit_volume_l * M3_PER_L * WATER_DENSITY_KG_M3
        set_bottle_mass(self.client, self.bottle_body, self.bottle_shape, self.bottle_shape.empty_mass_kg + liquid_kg)

    def _grid_points(self, z_from: float, n: int) -> list:
        """Up to ``n`` points of a square grid inside the bottle from height ``z_from`` up (bottle frame), metres."""
        r_c = self.pool.radius_m
        spacing = 2.02 * r_c
        points = []
        for z0, z1, r in self.bottle_shape.sections:
            reach = r - r_c - 0.0005
            grid = np.arange(-reach, reach + 1e-9, spacing)
            layer = [(x, y) for x in grid for y in grid if x * x + y * y <= reach * reach] or [(0.0, 0.0)]
            z = z0 + r_c + 0.0005
            while z < z_from:
                z += spacing
            while z <= z1 - r_c and len(points) < n:
                points += [(x, y, z) for x, y in layer]
                z += spacing
        return points[:n]

    def _fill_bottle(self) -> None:
        """Stack the particles on a square grid inside the bottle, bottom up (the body section first).

        A square grid packs spheres at 0.52, looser than the settled heap (0.6): when the liquid
        does not fit the grid at once (a nearly full bottle), the placed particles are let fall
        for ``fill_settle_s`` (the bottle held where it is), and the next grid starts above the
        heap; ``fill_jitter_m`` moves every grid point sideways by up to that much (seeded), so
        that the reference's seed changes its initial heap.
        """
        r_c = self.pool.radius_m
        origin, rot = self.bottle_frame()
        placed, z_from, rounds = 0, 0.0, 0
        while placed < self.initial_units:
            points = self._grid_points(z_from, self.initial_units - placed)
            if not points or rounds > 12:
                raise ValueError(
                    f"{self.initial_units} particles of radius {r_c * 1000:.1f} mm do not fit the bottle "
                    f"({placed} placed); use a larger bottle or less liquid"
                )
            jitter = self.fill_jitter_m
            for q in points:
                q = np.asarray(q, dtype=float)
                if jitter > 0:
                    q[:2] += self.rng.uniform(-jitter, jitter, 2)
                self.pool.release(origin + rot @ q, [0, 0, 0], 0.0, state=pt.BOTTLE, fresh=False)
            placed += len(points)
            rounds += 1
            if placed < self.initial_units:
                for _ in range(int(round(self.fill_settle_s / self.time_step_s))):
                    p.stepSimulation(physicsClientId=self.client)
                local = (self.pool.positions(np.arange(self.pool.n_released)) - origin) @ rot
                z_from = float(local[:, 2].max()) + 2.02 * r_c

    # ------------------------------------------------------------------ stepping
    def pre_step(self) -> None:
        """Release particles for this step's outflow and update the bottle mass (reduced mode)."""
        if self.liquid is None:
            return
        # One read of the bottle pose serves the tilt, the mouth frame and the velocity transfer.
        com, orn = p.getBasePositionAndOrientation(self.bottle_body, physicsClientId=self.client)
        n, out = self.liquid.step(_tilt_from_quat_xyzw(orn), self.time_step_s)
        if n == 0:
            return
        _, x_q, weights, speed = out
        origin, rot = self._frame_from_pose(com, orn)
        # The bottle is not moved while its particles are placed: one velocity read for the whole batch.
        lin, ang = p.getBaseVelocity(self.bottle_body, physicsClientId=self.client)
        lin, com = np.asarray(lin), np.asarray(com)
        up_b = rot.T @ np.array([0.0, 0.0, 1.0])
        horiz = np.hypot(up_b[0], up_b[1])
        d = -up_b[:2] / horiz if horiz > 1e-9 else np.array([1.0, 0.0])
        perp = np.array([-d[1], d[0]])
        r_m, z_m = self.bottle_shape.mouth_radius_m, self.bottle_shape.mouth_z_m
        axis_w = rot[:, 2]
        for _ in range(n):
            k = int(self.rng.choice(len(x_q), p=weights))
            x = x_q[k]
            half_chord = np.sqrt(max(r_m * r_m - x * x, 0.0))
            y = self.rng.uniform(-0.7, 0.7) * half_chord
            local = np.array([d[0] * x + perp[0] * y, d[1] * x + perp[1] * y, z_m + self.pool.radius_m + 0.001])
            world = origin + rot @ local
            # Rigid-body velocity of the release point (as bottle_velocity computes it).
            vel = axis_w * speed + (lin + np.cross(ang, world - com))
            self.pool.release(world, vel, self.time_s)
        self._set_bottle_mass()

    def post_step(self) -> None:
        """Advance time, classify particles, sample the scale (call right after stepSimulation)."""
        self.time_s += self.time_step_s
        self.n_steps += 1
        self.pool.mature_due(self.time_s)
        if self.n_steps % self.classify_every == 0:
            self._classify()
        self.scale.sample()

    def step(self) -> None:
        self.pre_step()
        p.stepSimulation(physicsClientId=self.client)
        self.post_step()

    def _classify(self) -> None:
        self._classified_at_step = self.n_steps
        pool = self.pool
        glass_pose = None
        if self._glass_rest_pose is not None:
            glass_pose = p.getBasePositionAndOrientation(self.glass_body, physicsClientId=self.client)
            if self._glass_moved(*glass_pose):
                self._unfreeze_all()
        # Particles are released in index order: only the first n_released ever left PARKED.
        n = pool.n_released
        live = np.flatnonzero(_LIVE_STATE[pool.state[:n]] & ~pool.static[:n])
        if len(live) == 0:
            return
        if glass_pose is None:
            glass_pose = p.getBasePositionAndOrientation(self.glass_body, physicsClientId=self.client)
        gpos, gorn = glass_pose
        grot = np.asarray(p.getMatrixFromQuaternion(gorn), dtype=float).reshape(3, 3)
        pos = pool.positions(live)
        in_glass = glass_contents_mask(pos, gpos, grot, self.glass_shape)
        new = np.where(in_glass, np.int8(pt.GLASS), np.int8(pt.FLIGHT))
        if self.mode == "particles":
            new[self._inside_bottle(pos) & ~in_glass] = pt.BOTTLE
        pool.state[live] = new
        if self.mode == "particles":
            is_moving = new != pt.BOTTLE
            moving = live[is_moving]
            if len(moving) == 0:
                return
            glass_moving = in_glass[is_moving]
            moving_pos = pos[is_moving]
        else:
            # Reduced mode has no particle in the bottle: every live particle is moving.
            moving, glass_moving, moving_pos = live, in_glass, pos
        resting = pool.speeds(moving) < np.where(glass_moving, self.settle_speed_m_s, 0.02)
        # Rest clocks: reset while moving, started when a particle first comes to rest.
        since = pool.rest_since_s[moving]
        since[~resting] = np.inf
        since[resting & (since == np.inf)] = self.time_s
        pool.rest_since_s[moving] = since
        rest_time = self.time_s - since
        if self.freeze_settled:
            for i in moving[glass_moving & (rest_time >= self.settle_time_s)].tolist():
                self._freeze_in_glass(i, gpos, gorn)
        is_flying = ~glass_moving
        if not is_flying.any():
            return
        flying = moving[is_flying]
        flying_pos = moving_pos[is_flying]
        touched = set()
        on_pan = set()
        index_of, pan = pool.index_of, self.scale.pan
        for g in self.ground_bodies:
            for c in p.getContactPoints(bodyA=g, physicsClientId=self.client):
                i = index_of(c[2])
                if i is not None:
                    touched.add(i)
                    if g == pan:
                        on_pan.add(i)
        spill = (rest_time[is_flying] >= self.rest_spill_s) | (flying_pos[:, 2] < -0.5)
        if touched:
            spill |= np.fromiter((i in touched for i in flying.tolist()), dtype=bool, count=len(flying))
        for i, at in zip(flying[spill].tolist(), flying_pos[spill]):
            pool.spill(i)
            if i in on_pan or self._rests_on_pan(at):
                self.spilled_on_pan_units += 1

    def _rests_on_pan(self, position_m) -> bool:
        """True for a point within a particle diameter above the pan's top, inside its radius."""
        cx, cy, top = self.scale.pan_top_xyz_m
        radial = np.hypot(position_m[0] - cx, position_m[1] - cy)
        height = position_m[2] - top
        return bool(radial <= self.scale.shape.pan_radius_m and -0.001 <= height <= 2.0 * self.pool.radius_m + 0.001)

    def _glass_moved(self, gpos, gorn) -> bool:
        # Python floats: this runs at every classification once liquid is frozen in the glass.
        pos0, orn0 = self._glass_rest_pose
        shift = math.sqrt(sum((a - b) * (a - b) for a, b in zip(gpos, pos0)))
        dot = abs(sum(a * b for a, b in zip(gorn, orn0)))
        angle = 2.0 * math.acos(min(1.0, dot))
        return shift > 0.003 or angle > _GLASS_MOVED_RAD

    def _set_glass_mass(self) -> None:
        n = int(np.count_nonzero(self.pool.static))
        p.changeDynamics(
            self.glass_body, -1, mass=self.glass_empty_mass_kg + n * self.pool.mass_kg, physicsClientId=self.client
        )

    def _freeze_in_glass(self, i: int, gpos, gorn) -> None:
        if self._glass_rest_pose is None:
            self._glass_rest_pose = (tuple(gpos), tuple(gorn))
        self.pool.set_static(i, True, self.glass_body)
        self._set_glass_mass()

    def _unfreeze_all(self) -> None:
        for i in np.flatnonzero(self.pool.static):
            self.pool.set_static(int(i), False, self.glass_body)
            self.pool.rest_since_s[i] = np.inf
        self._set_glass_mass()
        self._glass_rest_pose = None

    # ------------------------------------------------------------------ readings
    def ground_truth(self) -> GroundTruth:
        """Integer bookkeeping of every unit of liquid (the truth the sensors are tested against)."""
        if self._classified_at_step != self.n_steps:
            self._classify()
        c = self.pool.counts()
        bottle = self.liquid.units if self.liquid is not None else c["bottle"]
        return GroundTruth(self.unit_volume_l, self.initial_units, bottle, c["flight"], c["glass"], c["spilled"])

    def simulator_liquid_mass_kg(self) -> float:
        """Liquid mass from pybullet's own body masses.

        Bottle mass over empty + glass mass over empty (frozen particles) +
        every released particle's mass (frozen ones have mass 0) + the spilled
        particles, which are massless bodies (:meth:`ParticlePool.spill`) and
        count by the bookkeeping, one unit each.
        """
        mass = p.getDynamicsInfo(self.glass_body, -1, physicsClientId=self.client)[0] - self.glass_empty_mass_kg
        if self.liquid is not None:
            mass += p.getDynamicsInfo(self.bottle_body, -1, physicsClientId=self.client)[0]
            mass -= self.bottle_shape.empty_mass_kg
        for i in range(self.pool.n_released):
            mass += p.getDynamicsInfo(int(self.pool.ids[i]), -1, physicsClientId=self.client)[0]
        return mass + int(np.count_nonzero(self.pool.state == pt.SPILLED)) * self.pool.mass_kg


@dataclass
class StandScene:
    """A pouring scene whose bottle is held by a :class:`KinematicHolder` (no arm)."""

    client: int
    physics: PouringPhysics
    holder: KinematicHolder
    glass_xy: tuple[float, float]
    table_top_z_m: float

    def set_bottle_pose(self, origin_m, rotation: np.ndarray) -> None:
        """Drive the bottle frame (inside-bottom centre) to ``origin_m`` with rotation matrix ``rotation``."""
        rot = np.asarray(rotation, dtype=float)
        com = np.asarray(origin_m) + rot @ self.physics.bottle_com_local_m
        self.holder.set_com_pose(com, rot)

    def step(self) -> None:
        self.physics.step()
        self.holder.sample()

    def settle(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.physics.time_step_s))):
            self.step()


def _tilt_from_quat_xyzw(orn) -> float:
    """Angle of a body's z axis from the world vertical, radians: arccos(R_zz), R_zz = 1 - 2 (x^2 + y^2)."""
    x, y = orn[0], orn[1]
    return float(np.arccos(min(1.0, max(-1.0, 1.0 - 2.0 * (x * x + y * y)))))


def _pybullet_quat_from_matrix(rot: np.ndarray) -> list[float]:
    """Rotation matrix -> quaternion in pybullet's (x, y, z, w) order, for the pybullet call only.

    The rotation kernel (Shepperd's method, no scipy: once per physics step).
    """
    return xyzw_from_wxyz(wxyz_from_matrices(rot)).tolist()


def tilt_rotation(theta_rad: float) -> np.ndarray:
    """Rotation about world +y by theta: the bottle axis leans towards +x (its mouth over +x)."""
    c, s = np.cos(theta_rad), np.sin(theta_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def build_stand_scene(
    client: int,
    volume_l: float,
    glass_xy=(0.6, 0.0),
    *,
    mode: str = "reduced",
    bottle_shape: BottleShape = BottleShape(),
    glass_shape: GlassShape = GlassShape(),
    unit_volume_l: float = 0.002,
    seed: int = 0,
    time_step_s: float = DEFAULT_TIME_STEP_S,
    solver_iterations: int = 10,
    table_top_z_m: float = 0.75,
    bottle_origin_m=None,
    bottle_rotation=None,
    settle_s: float = 0.5,
    **physics_options,
) -> StandScene:
    """Fresh world (resetSimulation): floor, table, scale with a glass, a held bottle, settled and tared.

    The bottle frame (inside-bottom centre) starts at ``bottle_origin_m``
    (default: 12 cm behind the glass in -x, 2 cm above the rim) with rotation
    matrix ``bottle_rotation`` (default upright); the scene is stepped for
    ``settle_s`` seconds and the scale tared. ``physics_options`` go to
    :class:`PouringPhysics` (e.g. ``particle_friction``, ``classify_every``).
    """
    p.resetSimulation(physicsClientId=client)
    configure_client(client, time_step_s, solver_iterations)
    floor, table = add_floor_and_table(client, table_top_z_m=table_top_z_m)
    scale = Scale(client, (glass_xy[0], glass_xy[1], table_top_z_m), ScaleShape())
    glass = create_glass(client, glass_shape, scale.pan_top_xyz_m)
    rim_z = scale.top_z_m + glass_shape.bottom_m + glass_shape.height_m
    if bottle_origin_m is None:
        bottle_origin_m = (glass_xy[0] - 0.12, glass_xy[1], rim_z + 0.02)
    rot = np.eye(3) if bottle_rotation is None else np.asarray(bottle_rotation, dtype=float)
    if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6):
        raise ValueError(f"bottle_rotation must be a 3x3 rotation matrix, got {rot.tolist()}")
    liquid_kg = 0.0 if mode == "particles" else round(volume_l / unit_volume_l) * unit_volume_l
    hollow = mode == "particles"
    com = np.asarray(bottle_origin_m) + rot @ bottle_com_in_bottle_frame_m(bottle_shape, hollow)
    body = create_bottle(
        client, bottle_shape, liquid_kg, position_m=com, quat_wxyz=quaternion_from_matrix(rot), hollow=hollow
    )
    holder = KinematicHolder(client, body)
    physics = PouringPhysics(
        client, body, bottle_shape, volume_l, glass, glass_shape, scale,
        (floor, table, scale.base, scale.pan), mode=mode, unit_volume_l=unit_volume_l, seed=seed,
        time_step_s=time_step_s, **physics_options,
    )
    scene = StandScene(client, physics, holder, tuple(glass_xy), table_top_z_m)
    scene.set_bottle_pose(bottle_origin_m, rot)
    scene.settle(settle_s)
    scale.tare()
    return scene


def mouth_pivot_pose(mouth_m, theta_rad: float, shape: BottleShape):
    """Bottle frame (origin, rotation) with the mouth centre at ``mouth_m``, tilted by theta towards +x.

    The kinematic pouring profile of the tests and benchmark: the bottle
    turns about its mouth, as a person pours.
    """
    rot = tilt_rotation(theta_rad)
    return np.asarray(mouth_m, dtype=float) - rot @ np.array([0.0, 0.0, shape.mouth_z_m]), rot
