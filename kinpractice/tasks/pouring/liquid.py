"""Reduced model of the liquid inside a tilted bottle (no pybullet here).

The bottle interior is a stack of coaxial cylinders (body, neck) in the bottle
frame: axis +z, bottom of the inside at z = 0, mouth = the top disc of the last
section. For a tilt angle theta (bottle axis from the world vertical) the liquid
is at rest with a horizontal free surface. In the bottle frame the world "up"
direction is u = (-sin theta, 0, cos theta), so the height of a point p is

    eta(p) = -x sin(theta) + z cos(theta),

and the lowest point of the mouth lip is (r_m, 0, z_top): the bottle leans
towards its own +x axis. The volume below a level s,

    V(theta, s) = sum_sections  int_{-r}^{r} 2 sqrt(r^2 - x^2) L(x; theta, s) dx,

with L the length of the section's z range where eta <= s, is tabulated once
per bottle shape; the capacity below the lip is V_cap(theta) = V(theta, eta_lip)
with eta_lip = -r_m sin(theta) + z_top cos(theta).

Outflow (orifice law, Torricelli with a discharge coefficient, integrated over
the wetted part of the mouth so that it starts from zero at the lip):

    Q = C_d(V) int_mouth sqrt(2 g max(0, s - eta(p))) dA,    C_d(V) = C_1 (V / 1 l)^k,

with s the free-surface level for the current volume V. Q = 0 exactly while
V <= V_cap(theta), grows with tilt (V_cap falls) and with fill level (s rises).
The discharge coefficient falls as the bottle empties: C_1 = 0.47 and k = 0.69 are
calibrated on a position-based liquid filling this bottle (body, shoulder, neck) along
the teacher's pours at 0.3, 0.65 and 1.0 l (``scenarios/flow_law_reference.py``), where
one constant C_d cannot fit all three fills (best 0.17 / 0.33 / 0.43). The law is an
empirical fit, not a derivation (likely reasons: the liquid's surface is not flat while it drains, and
the less of it is left, the more of its head is lost turning over the shoulder into the
neck). It stays below a free sharp-edged orifice's 0.6 at every fill. The reference has no
air phase, so a real bottle's glugging is not in it either.

Bookkeeping is in integer units of ``unit_volume_l`` (one particle each): the
bottle holds ``units`` whole units; the outflow integrates into a fractional
accumulator and a particle is released each time it passes one unit, so
``units_in_bottle + units_released == initial units`` exactly, in integers.

Assumptions (stated so they can be checked): rigid bottle; free surface flat
and horizontal at every instant (quasi-static, no sloshing, the bottle's own
acceleration is ignored for the surface); air enters freely; the liquid's centre of mass is kept at the
bottle body's fixed inertial frame (pybullet cannot move a link's centre of
mass at run time), so the static wrist *force* is exact and the torque is not.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

GRAVITY_M_S2 = 9.81
WATER_DENSITY_KG_M3 = 1000.0
M3_PER_L = 1e-3
#: C_1 of the flow law C_d(V) = C_1 (V / 1 l)^k: the discharge coefficient with a litre left in the bottle.
DISCHARGE_COEFFICIENT = 0.47
#: k of the flow law: how fast the discharge coefficient falls as the bottle empties (0: a constant C_d).
DISCHARGE_VOLUME_EXPONENT = 0.69


@dataclass(frozen=True)
class BottleShape:
    """Inside geometry of a bottle: coaxial cylinder sections, metres.

    Attributes
    ----------
    sections : tuple of (z_bottom_m, z_top_m, radius_m)
        Contiguous from z = 0 (inside of the bottom) upwards; the last one is
        the neck and its top disc is the mouth.
    wall_m : float
        Wall thickness, metres (used by the pybullet bodies, not the liquid).
    empty_mass_kg : float
        Mass of the empty bottle, kilograms.
    """

    sections: tuple[tuple[float, float, float], ...] = ((0.0, 0.20, 0.042), (0.20, 0.25, 0.013))
    wall_m: float = 0.003
    empty_mass_kg: float = 0.35

    def __post_init__(self) -> None:
        if not self.sections:
            raise ValueError("BottleShape needs at least one (z_bottom_m, z_top_m, radius_m) section")
        z = 0.0
        for i, sec in enumerate(self.sections):
            if len(sec) != 3:
                raise ValueError(f"section {i} must be (z_bottom_m, z_top_m, radius_m), got {sec}")
            z0, z1, r = (float(v) for v in sec)
            if abs(z0 - z) > 1e-12 or z1 <= z0 or r <= 0:
                raise ValueError(
                    f"sections must be contiguous from z=0 with z_top > z_bottom and radius > 0; "
                    f"section {i} = {sec} (expected z_bottom = {z})"
                )
            z = z1
        if self.wall_m <= 0 or self.empty_mass_kg <= 0:
            raise ValueError(f"wall_m and empty_mass_kg must be > 0, got {self.wall_m}, {self.empty_mass_kg}")

    @property
    def mouth_radius_m(self) -> float:
        return float(self.sections[-1][2])

    @property
    def mouth_z_m(self) -> float:
        """Height of the mouth plane in the bottle frame (inside bottom at 0), metres."""
        return float(self.sections[-1][1])

    @property
    def body_radius_m(self) -> float:
        return float(max(s[2] for s in self.sections))

    @property
    def capacity_l(self) -> float:
        return float(sum(np.pi * r * r * (z1 - z0) for z0, z1, r in self.sections) / M3_PER_L)


def _section_length(x: np.ndarray, s: np.ndarray, sin_t: float, cos_t: float, z0: float, z1: float) -> np.ndarray:
    """Length of [z0, z1] where -x sin + z cos <= s (broadcast over x and s), metres."""
    rhs = s + x * sin_t
    full = z1 - z0
    if abs(cos_t) < 1e-9:
        return np.where(-x * sin_t <= s, full, 0.0) + 0.0 * rhs
    zc = rhs / cos_t
    if cos_t > 0:
        return np.clip(zc - z0, 0.0, full)
    return np.clip(z1 - zc, 0.0, full)


def volume_below_m3(shape: BottleShape, theta: float, levels: np.ndarray, n_quad: int = 256) -> np.ndarray:
    """V(theta, s): liquid volume below the levels s in the tilted bottle, cubic metres.

    Midpoint rule in phi with x = r sin(phi) (the chord weight 2 r^2 cos^2 phi
    makes the integrand smooth at the wall).
    """
    levels = np.atleast_1d(np.asarray(levels, dtype=float))
    phi = (np.arange(n_quad) + 0.5) / n_quad * np.pi - np.pi / 2
    dphi = np.pi / n_quad
    sin_t, cos_t = np.sin(theta), np.cos(theta)
    total = np.zeros_like(levels)
    for z0, z1, r in shape.sections:
        x = r * np.sin(phi)[None, :]
        w = 2.0 * r * r * np.cos(phi) ** 2 * dphi
        length = _section_length(x, levels[:, None], sin_t, cos_t, z0, z1)
        total += length @ w
    return total


def _eta_range(shape: BottleShape, theta: float) -> tuple[float, float]:
    sin_t, cos_t = np.sin(theta), np.cos(theta)
    vals = [
        -x * sin_t + z * cos_t for z0, z1, r in shape.sections for x in (-r, r) for z in (z0, z1)
    ]
    return float(min(vals)), float(max(vals))


@dataclass(frozen=True)
class _Tables:
    thetas: np.ndarray  # (nt,) radians
    levels: np.ndarray  # (nt, ns) metres, increasing per row
    volumes: np.ndarray  # (nt, ns) cubic metres, nondecreasing per row
    capacity: np.ndarray  # (nt,) V_cap cubic metres
    # Python-float copies for the per-step lookups: numpy scalar indexing and
    # arithmetic cost ~10x more per operation; IEEE double arithmetic gives the same bits.
    theta_step: float = field(init=False)
    thetas_list: list = field(init=False)
    capacity_list: list = field(init=False)
    levels_rows: list = field(init=False)
    volumes_rows: list = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta_step", float(self.thetas[1] - self.thetas[0]))
        object.__setattr__(self, "thetas_list", self.thetas.tolist())
        object.__setattr__(self, "capacity_list", self.capacity.tolist())
        object.__setattr__(self, "levels_rows", self.levels.tolist())
        object.__setattr__(self, "volumes_rows", self.volumes.tolist())

    def __deepcopy__(self, memo):
        # Read-only lookup tables: copies of a ReducedLiquid (forward models) share them.
        return self


@lru_cache(maxsize=8)
def _tables(shape: BottleShape, n_theta: int = 361, n_level: int = 161) -> _Tables:
    thetas = np.linspace(0.0, np.pi, n_theta)
    levels = np.empty((n_theta, n_level))
    volumes = np.empty((n_theta, n_level))
    capacity = np.empty(n_theta)
    for i, th in enumerate(thetas):
        lo, hi = _eta_range(shape, th)
        levels[i] = np.linspace(lo, hi, n_level)
        volumes[i] = np.maximum.accumulate(volume_below_m3(shape, th, levels[i]))
        capacity[i] = volume_below_m3(shape, th, [lip_height_m(shape, th)])[0]
    return _Tables(thetas, levels, volumes, capacity)


def lip_height_m(shape: BottleShape, theta: float) -> float:
    """eta of the lowest mouth lip point, metres (bottle frame, inside bottom at the origin)."""
    return float(-shape.mouth_radius_m * np.sin(theta) + shape.mouth_z_m * np.cos(theta))


def _row_blend(tables: _Tables, theta: float) -> tuple[int, float]:
    """Row i of the theta grid below theta and the blend weight a in [0, 1] towards row i + 1."""
    theta = min(max(float(theta), 0.0), np.pi)
    step = tables.theta_step
    thetas = tables.thetas_list
    i = min(int(theta / step), len(thetas) - 2)
    return i, (theta - thetas[i]) / step


def capacity_below_lip_l(shape: BottleShape, theta: float) -> float:
    """V_cap(theta): what the bottle tilted by theta (radians) holds without outflow, litres."""
    return _capacity_l(_tables(shape), theta)


def _capacity_l(t: _Tables, theta: float) -> float:
    i, a = _row_blend(t, theta)
    cap = t.capacity_list
    return ((1 - a) * cap[i] + a * cap[i + 1]) / M3_PER_L


def free_surface_level_m(shape: BottleShape, theta: float, volume_l: float) -> float:
    """Level s (eta of the free surface) for ``volume_l`` litres at tilt theta, metres."""
    return _level_m(_tables(shape), theta, volume_l)


def _level_m(t: _Tables, theta: float, volume_l: float) -> float:
    i, a = _row_blend(t, theta)
    v = volume_l * M3_PER_L
    s0 = _interp(v, t.volumes_rows[i], t.levels_rows[i])
    s1 = _interp(v, t.volumes_rows[i + 1], t.levels_rows[i + 1])
    return float((1 - a) * s0 + a * s1)


def _interp(x: float, xp: list, fp: list) -> float:
    """``numpy.interp(x, xp, fp)`` for one float and nondecreasing Python lists, to the bit.

    The same cases in the same order as numpy's compiled loop (nan, below,
    above or at the last knot, on a knot, else the slope form with its nan
    fallbacks), without the array conversions that made it the costliest
    call of a flowing step.
    """
    if x != x:
        return x
    j = bisect_right(xp, x) - 1
    if j < 0:
        return fp[0]
    if j >= len(xp) - 1:
        return fp[-1]
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    y = slope * (x - xp[j]) + fp[j]
    if y != y:
        y = slope * (x - xp[j + 1]) + fp[j + 1]
        if y != y and fp[j] == fp[j + 1]:
            y = fp[j]
    return y


_MOUTH_QUAD = 48
_MOUTH_PHI = (np.arange(_MOUTH_QUAD) + 0.5) / _MOUTH_QUAD * np.pi - np.pi / 2


@lru_cache(maxsize=8)
def _mouth_quadrature(radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Abscissae x (m) across a mouth of radius r and their chord weights 2 r^2 cos^2(phi) dphi (m^2), read-only."""
    x = radius_m * np.sin(_MOUTH_PHI)
    chord_dx = 2.0 * radius_m * radius_m * np.cos(_MOUTH_PHI) ** 2 * (np.pi / _MOUTH_QUAD)
    x.setflags(write=False)
    chord_dx.setflags(write=False)
    return x, chord_dx


def discharge_coefficient_at(volume_l: float, discharge_coefficient: float = DISCHARGE_COEFFICIENT,
                             volume_exponent: float = DISCHARGE_VOLUME_EXPONENT) -> float:
    """C_d(V) = C_1 (V / 1 l)^k, at most 1, for ``volume_l`` litres left in the bottle."""
    if volume_l <= 0.0:
        return 0.0
    return min(1.0, discharge_coefficient * volume_l**volume_exponent)


def mouth_outflow(shape: BottleShape, theta: float, level_m: float, discharge_coefficient: float):
    """Orifice outflow through the wetted mouth.

    Q = C_d int_mouth sqrt(2 g max(0, s - eta(p))) dA  (Torricelli with discharge
    coefficient, integrated over the mouth disc), for the C_d of this instant
    (:func:`discharge_coefficient_at`).

    Returns
    -------
    flow_m3_s : float
        Q, cubic metres per second.
    x_m : ndarray
        Quadrature abscissae across the mouth (bottle-frame x), metres.
    weights : ndarray
        Each abscissa's share of Q (sums to 1 when Q > 0), for placing particles.
    speed_m_s : float
        Mean speed through the wetted mouth, Q / A_wet, metres per second.
    """
    x, chord_dx = _mouth_quadrature(shape.mouth_radius_m)
    depth = level_m - (-x * np.sin(theta) + shape.mouth_z_m * np.cos(theta))
    wet = depth > 0.0
    flux = chord_dx * np.sqrt(2.0 * GRAVITY_M_S2 * np.where(wet, depth, 0.0))
    total = flux.sum()
    q = float(discharge_coefficient * total)
    if q <= 0.0:
        return 0.0, x, np.zeros_like(x), 0.0
    # Continuity across the wetted mouth: mean through-velocity Q / A_wet.
    return q, x, flux / total, q / float(chord_dx[wet].sum())


@dataclass
class ReducedLiquid:
    """Liquid in the bottle as a fill level; releases integer units through the mouth.

    Parameters
    ----------
    shape : BottleShape
    volume_l : float
        Initial volume, litres; quantized to whole units (``initial_units``).
    unit_volume_l : float
        Volume of one particle, litres (the resolution of poured volume).
    discharge_coefficient : float
        C_1 of the flow law, C_d with a litre left (see the module docstring).
    discharge_volume_exponent : float
        k of the flow law; 0 gives a constant C_d.
    """

    shape: BottleShape
    volume_l: float
    unit_volume_l: float = 0.002
    discharge_coefficient: float = DISCHARGE_COEFFICIENT
    discharge_volume_exponent: float = DISCHARGE_VOLUME_EXPONENT
    initial_units: int = field(init=False)
    units: int = field(init=False)
    drained_m3: float = field(init=False, default=0.0)
    last_flow_m3_s: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        if not (0.0 < self.unit_volume_l <= 0.01):
            raise ValueError(f"unit_volume_l must be in (0, 0.01] litres, got {self.unit_volume_l}")
        if not (0.0 <= self.volume_l <= self.shape.capacity_l):
            raise ValueError(
                f"volume_l must be in [0, {self.shape.capacity_l:.3f}] litres (bottle capacity), got {self.volume_l}"
            )
        if not (0.0 < self.discharge_coefficient <= 1.0):
            raise ValueError(f"discharge_coefficient must be in (0, 1], got {self.discharge_coefficient}")
        if not (0.0 <= self.discharge_volume_exponent <= 3.0):
            raise ValueError(f"discharge_volume_exponent must be in [0, 3], got {self.discharge_volume_exponent}")
        self.initial_units = int(round(self.volume_l / self.unit_volume_l))
        self.units = self.initial_units
        # Looked up once: hashing the shape for the table cache on every step costs more than the lookup.
        self._tables = _tables(self.shape)

    @property
    def unit_volume_m3(self) -> float:
        return self.unit_volume_l * M3_PER_L

    @property
    def liquid_volume_l(self) -> float:
        """Bookkept liquid in the bottle (whole units), litres."""
        return self.units * self.unit_volume_l

    @property
    def continuous_volume_l(self) -> float:
        """Liquid the free surface is computed from (units minus the drained fraction), litres."""
        return self.units * self.unit_volume_l - self.drained_m3 / M3_PER_L

    def step(self, theta: float, dt: float):
        """Advance the outflow by ``dt`` seconds at tilt ``theta`` radians.

        Returns
        -------
        n_release : int
            Units to release as particles this step (already removed from ``units``).
        outflow : tuple
            ``mouth_outflow`` result for placing and launching them.
        """
        if dt <= 0:
            raise ValueError(f"dt must be > 0 seconds, got {dt}")
        v = self.continuous_volume_l
        cap = _capacity_l(self._tables, theta)
        if self.units == 0 or v <= cap:
            self.last_flow_m3_s = 0.0
            return 0, None
        level = _level_m(self._tables, theta, v)
        cd = discharge_coefficient_at(v, self.discharge_coefficient, self.discharge_volume_exponent)
        out = mouth_outflow(self.shape, theta, level, cd)
        self.last_flow_m3_s = out[0]
        # Never drain more in one step than what stands above the lip.
        above_lip_m3 = (v - cap) * M3_PER_L
        self.drained_m3 += min(out[0] * dt, above_lip_m3)
        n = min(int(self.drained_m3 // self.unit_volume_m3), self.units)
        self.drained_m3 -= n * self.unit_volume_m3
        self.units -= n
        return n, out
