"""A pool of liquid particles: real pybullet sphere bodies, created once per world.

Every particle carries one unit of volume (``unit_volume_l``) and the mass of
that much water. Its collision radius is the *packing radius*
r_c = (phi * 3 dV / (4 pi))^(1/3), smaller than the volume-equivalent radius,
so that particles at random packing fraction phi (0.6) fill the volume of the
water they stand for.

States (the ground-truth bookkeeping sums them, one integer count each):
PARKED (not yet used: asleep far away, colliding with nothing), BOTTLE
(all-particle mode: inside the bottle), FLIGHT, GLASS (centre inside the
glass's inner cylinder), SPILLED (touched the table, floor or scale outside the
glass, stuck at rest outside the glass, or fell out of the scene). Spilled
particles are frozen where they are (asleep, no collisions, massless): they
stay counted and drawn but cost nothing. Particles that came to rest in the glass may be
made static (:meth:`ParticlePool.set_static`) with their mass moved into the
glass body, so the scale still carries them (see ``PouringPhysics``).

Collision groups: a freshly released particle collides with the world but not
with other particles for ``separation_s`` seconds, so a stream released
at one mouth does not blow itself apart; then it collides with everything.
pybullet's default groups are 1 (dynamic) and 2 (static).
"""

from __future__ import annotations

import numpy as np
from kinpractice.sim._silence import import_pybullet

from kinpractice.tasks.pouring.liquid import M3_PER_L, WATER_DENSITY_KG_M3

p = import_pybullet()

PARKED, BOTTLE, FLIGHT, GLASS, SPILLED = 0, 1, 2, 3, 4
STATE_NAMES = ("parked", "bottle", "flight", "glass", "spilled")

_WORLD = 1 | 2
_FRESH = 64
_MATURE = 128
PARTICLE_RGBA = (0.2, 0.45, 0.95, 1.0)
GROW_CHUNK = 32


def packing_radius_m(unit_volume_l: float, packing_fraction: float = 0.6) -> float:
    """r_c = (phi 3 dV / (4 pi))^(1/3), metres: spheres at packing fraction phi fill dV each."""
    if not (0.0 < packing_fraction <= 0.74):
        raise ValueError(f"packing_fraction must be in (0, 0.74], got {packing_fraction}")
    return float((packing_fraction * 3.0 * unit_volume_l * M3_PER_L / (4.0 * np.pi)) ** (1.0 / 3.0))


class ParticlePool:
    """``capacity`` sphere bodies, reused (pybullet's removeBody does not free shapes).

    Parameters
    ----------
    client : int
    capacity : int
        Most particle bodies this pool may hold (they are created in chunks of
        32 as the liquid needs them).
    unit_volume_l : float
        Water volume per particle, litres; mass = dV * 1000 kg/m^3.
    packing_fraction : float
        phi for the collision radius (see module docstring).
    separation_s : float
        How long a released particle ignores other particles, seconds.
    friction : float
        Lateral friction; low, water has none, but zero lets spheres roll forever.
    visuals : bool
        Give the spheres a visual shape (for cameras); without, a body costs
        half as much to create (0.4 instead of 0.8 ms).
    """

    def __init__(
        self,
        client: int,
        capacity: int,
        unit_volume_l: float,
        *,
        packing_fraction: float = 0.6,
        separation_s: float = 0.08,
        friction: float = 0.1,
        restitution: float = 0.0,
        park_origin_m=(0.0, 0.0, -50.0),
        visuals: bool = True,
    ):
        if capacity < 0:
            raise ValueError(f"capacity must be >= 0, got {capacity}")
        self.client = client
        self.capacity = int(capacity)
        self.unit_volume_l = float(unit_volume_l)
        self.radius_m = packing_radius_m(unit_volume_l, packing_fraction)
        self.mass_kg = unit_volume_l * M3_PER_L * WATER_DENSITY_KG_M3
        self.separation_s = float(separation_s)
        self.state = np.zeros(self.capacity, dtype=np.int8)
        self.released_at_s = np.full(self.capacity, np.inf)
        self.fresh = np.zeros(self.capacity, dtype=bool)
        self.rest_since_s = np.full(self.capacity, np.inf)
        self.static = np.zeros(self.capacity, dtype=bool)
        self._next = 0
        self._oldest_fresh = 0
        self._friction, self._restitution = float(friction), float(restitution)
        self._park = np.asarray(park_origin_m, dtype=float)
        self._ignored: list[tuple[int, int]] = []
        self._col = p.createCollisionShape(p.GEOM_SPHERE, radius=self.radius_m, physicsClientId=client)
        self._vis = (
            p.createVisualShape(p.GEOM_SPHERE, radius=self.radius_m, rgbaColor=PARTICLE_RGBA, physicsClientId=client)
            if visuals
            else -1
        )
        self.ids = np.zeros(0, dtype=int)
        self._index: dict[int, int] = {}

    # ------------------------------------------------------------------ creation
    def _grow(self, n_needed: int) -> None:
        """Create bodies (in chunks) until ``n_needed`` exist.

        Bodies are created when first needed, not all at scene build: creating a
        body costs ~2 ms and grows with the number already there, and a typical
        pour uses a fraction of the liquid. Bodies are never removed (pybullet's
        removeBody does not free their shapes); the world is rebuilt per episode.
        """
        n_have = len(self.ids)
        if n_needed <= n_have:
            return
        n_new = min(self.capacity, max(n_needed, n_have + GROW_CHUNK)) - n_have
        positions = [
            (self._park + [0.05 * ((n_have + k) % 64), 0.05 * ((n_have + k) // 64), 0.0]).tolist() for k in range(n_new)
        ]
        created = p.createMultiBody(
            self.mass_kg, self._col, self._vis, positions[0], useMaximalCoordinates=True,
            batchPositions=positions, physicsClientId=self.client,
        )
        created = [created] if isinstance(created, int) else list(created)
        for b in created:
            p.changeDynamics(
                b, -1, lateralFriction=self._friction, restitution=self._restitution, rollingFriction=0.0,
                spinningFriction=0.0, linearDamping=0.0, angularDamping=0.0, physicsClientId=self.client,
            )
            for body, link in self._ignored:
                p.setCollisionFilterPair(b, body, -1, link, 0, physicsClientId=self.client)
        self._index.update({int(b): n_have + k for k, b in enumerate(created)})
        self.ids = np.concatenate([self.ids, np.asarray(created, dtype=int)])
        for i in range(n_have, len(self.ids)):
            self._freeze(i)

    # ------------------------------------------------------------------ state changes
    def _freeze(self, i: int) -> None:
        b = int(self.ids[i])
        p.setCollisionFilterGroupMask(b, -1, 0, 0, physicsClientId=self.client)
        p.resetBaseVelocity(b, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        p.changeDynamics(b, -1, activationState=p.ACTIVATION_STATE_SLEEP, physicsClientId=self.client)

    def _mature(self, i: int) -> None:
        p.setCollisionFilterGroupMask(int(self.ids[i]), -1, _MATURE, _WORLD | _MATURE, physicsClientId=self.client)
        self.fresh[i] = False

    def index_of(self, body: int) -> int | None:
        return self._index.get(int(body))

    def ignore_collisions_with(self, body: int, link: int = -1) -> None:
        """No particle (existing or created later) collides with (body, link): the reduced bottle they come out of."""
        self._ignored.append((int(body), int(link)))
        for b in self.ids:
            p.setCollisionFilterPair(int(b), body, -1, link, 0, physicsClientId=self.client)

    def release(self, position_m, velocity_m_s, time_s: float, *, state: int = FLIGHT, fresh: bool = True) -> int:
        """Take the next parked particle, place it at ``position_m`` with ``velocity_m_s``; returns its index."""
        if self._next >= self.capacity:
            raise ValueError(f"particle pool exhausted ({self.capacity} particles): build the scene with a larger pool")
        i = self._next
        self._grow(i + 1)
        self._next += 1
        b = int(self.ids[i])
        p.resetBasePositionAndOrientation(b, list(position_m), [0, 0, 0, 1], physicsClientId=self.client)
        p.resetBaseVelocity(b, list(velocity_m_s), [0, 0, 0], physicsClientId=self.client)
        if fresh and self.separation_s > 0:
            p.setCollisionFilterGroupMask(b, -1, _FRESH, _WORLD, physicsClientId=self.client)
            self.fresh[i] = True
        else:
            self._mature(i)
        # Never asleep while dynamic: pybullet's islands do not wake rigid bodies resting on a moving multibody
        # (the bottle, the glass on the pan), so a sleeping particle would hang in the air.
        p.changeDynamics(b, -1, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=self.client)
        self.state[i] = state
        self.released_at_s[i] = time_s
        return i

    def spill(self, i: int) -> None:
        """Classify particle ``i`` as spilled for good, freeze it in place and make it massless.

        Bullet integrates every body that has a mass at every step, asleep and
        colliding with nothing or not (about 900 instructions each, callgrind):
        a pour that spills 300 particles made each step 30 % dearer. A spilled
        particle's mass is the bookkeeping's (``spilled`` units).
        """
        self.state[i] = SPILLED
        self._freeze(i)
        p.changeDynamics(int(self.ids[i]), -1, mass=0.0, physicsClientId=self.client)

    def set_static(self, i: int, static: bool, ignore_body: int) -> None:
        """Make particle ``i`` static (mass 0) or dynamic again; a static one ignores ``ignore_body``.

        Static particles still collide with the other particles (so a pile
        builds up), but not with ``ignore_body`` (the glass, which must rest on
        the pan only).
        """
        b = int(self.ids[i])
        p.resetBaseVelocity(b, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        p.changeDynamics(b, -1, mass=0.0 if static else self.mass_kg, physicsClientId=self.client)
        p.setCollisionFilterPair(b, ignore_body, -1, -1, 0 if static else 1, physicsClientId=self.client)
        if static:
            # Asleep and never woken: Bullet then skips static-static pairs (100x cheaper than an awake pile).
            p.changeDynamics(
                b, -1, activationState=p.ACTIVATION_STATE_SLEEP | p.ACTIVATION_STATE_DISABLE_WAKEUP,
                physicsClientId=self.client,
            )
        else:
            p.changeDynamics(b, -1, activationState=p.ACTIVATION_STATE_ENABLE_WAKEUP, physicsClientId=self.client)
            p.changeDynamics(b, -1, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=self.client)
        self.static[i] = static

    def mature_due(self, time_s: float) -> None:
        """Let particles released at least ``separation_s`` ago collide with the other particles."""
        # Released in index order, so the fresh ones are a contiguous run ending at _next.
        while self._oldest_fresh < self._next and (
            not self.fresh[self._oldest_fresh] or time_s - self.released_at_s[self._oldest_fresh] >= self.separation_s
        ):
            if self.fresh[self._oldest_fresh]:
                self._mature(self._oldest_fresh)
            self._oldest_fresh += 1

    # ------------------------------------------------------------------ queries
    def positions(self, indices: np.ndarray) -> np.ndarray:
        """World positions of the given particles, metres, shape (n, 3)."""
        get, c = p.getBasePositionAndOrientation, self.client
        bodies = self.ids[np.asarray(indices, dtype=int)].tolist()
        return np.array([get(b, physicsClientId=c)[0] for b in bodies], dtype=float).reshape(-1, 3)

    def speeds(self, indices: np.ndarray) -> np.ndarray:
        """Linear speeds of the given particles, metres per second, shape (n,)."""
        get, c = p.getBaseVelocity, self.client
        bodies = self.ids[np.asarray(indices, dtype=int)].tolist()
        v = np.array([get(b, physicsClientId=c)[0] for b in bodies], dtype=float).reshape(-1, 3)
        return np.sqrt(np.einsum("ij,ij->i", v, v))

    def counts(self) -> dict[str, int]:
        """Particles per state, integers (sum == capacity)."""
        c = np.bincount(self.state, minlength=len(STATE_NAMES))
        return {name: int(c[k]) for k, name in enumerate(STATE_NAMES)}

    @property
    def n_released(self) -> int:
        return self._next
