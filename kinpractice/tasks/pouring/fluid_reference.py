"""An all-particle *liquid* in the task's bottle: position-based fluids, for checking the flow law.

Why not pybullet spheres: a heap of rigid spheres is a granular medium. It carries no
pressure sideways and holds a slope, so it does not climb from the bottle's body through
the shoulder into the neck the way water does: driven along the teacher's own 0.3 l pour
the all-particle pybullet bottle (the hollow compound of :func:`create_bottle`, 2 ml and
0.5 ml spheres) released 2-3 ml where the orifice law releases 0.2 l (measured,
``scenarios/flow_law_reference.py``). A liquid needs a pressure that keeps its density,
which is what position-based fluids (Macklin and Mueller 2013, "Position Based Fluids")
enforce: every particle carries a density constraint ``C_i = rho_i / rho_0 - 1`` solved by
a few Jacobi iterations per step, so the liquid levels out and pushes through any opening.

Here (numpy + a k-d tree, no pybullet):

- particles on a cubic lattice of spacing ``d0`` fill the bottle's inside (:class:`BottleShape`:
  the body, the shoulder where a section narrows, the neck up to the mouth), one particle
  per ``volume / N``; poly6 density and spiky gradient kernels with support ``h = 2 d0``;
- the constraint is one-sided (``C_i = max(0, ...)``): no tension at the free surface (water's
  surface tension is negligible at a 26 mm mouth, and a two-sided constraint clumps the surface);
- the walls: a hard projection keeps every particle ``wall_margin * d0`` inside the bottle's
  inside (the union of the coaxial cylinders: nearest point of the union = nearest of the
  per-cylinder projections), and each wall plane near a particle adds the density of a
  continuum of liquid beyond it, so particles at a wall see a full neighbourhood (without
  it the liquid packs denser at every wall and stands lower than water would);
- the bottle moves along a :class:`~kinpractice.tasks.pouring.flow_reference.BottlePath`
  (the pose after every physics step; substeps interpolate it); the walls are projected in
  the bottle's frame of the end of each substep, so they carry the liquid with them;
- a particle whose centre passes the mouth plane has left the bottle (counted, as the
  pybullet bookkeeping counts one), and is dropped from the solve ``h`` later.

Units: metres, seconds, litres.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from kinpractice.tasks.pouring.liquid import GRAVITY_M_S2, M3_PER_L, BottleShape


@dataclass(frozen=True)
class FluidSettings:
    """Resolution and solver of the position-based liquid.

    Attributes
    ----------
    spacing_m : float
        d0, the initial lattice spacing; one particle stands for ``volume / N`` (about d0^3).
    support_ratio : float
        h / d0 (kernel support radius over spacing).
    substeps : int
        Solver steps per path step (the path is at the physics rate, 240 Hz).
    iterations : int
        Jacobi iterations of the density constraints per substep.
    relaxation : float
        epsilon in lambda = -C / (sum |grad C|^2 + epsilon), as a fraction of an interior particle's
        sum |grad C|^2 (constraint force mixing: softer, steadier).
    viscosity : float
        XSPH velocity smoothing (0 = none).
    wall_margin : float
        Hard wall distance, in d0.
    """

    spacing_m: float = 0.005
    support_ratio: float = 2.0
    substeps: int = 1
    iterations: int = 4
    relaxation: float = 1e-2
    viscosity: float = 0.02
    wall_margin: float = 0.25

    def __post_init__(self) -> None:
        if not (0.001 <= self.spacing_m <= 0.02):
            raise ValueError(f"spacing_m must be in [0.001, 0.02] m, got {self.spacing_m}")
        if not (1.2 <= self.support_ratio <= 4.0):
            raise ValueError(f"support_ratio must be in [1.2, 4], got {self.support_ratio}")
        if self.substeps < 1 or self.iterations < 1:
            raise ValueError(f"substeps and iterations must be >= 1, got {self.substeps}, {self.iterations}")
        if self.relaxation <= 0 or self.viscosity < 0 or not (0.0 < self.wall_margin < 0.5):
            raise ValueError("need relaxation > 0, viscosity >= 0 and wall_margin in (0, 0.5)")


def _poly6(r2: np.ndarray, h: float) -> np.ndarray:
    return (315.0 / (64.0 * np.pi * h**9)) * np.clip(h * h - r2, 0.0, None) ** 3


def _spiky_grad_scale(r: np.ndarray, h: float) -> np.ndarray:
    """|grad W_spiky| / r, so that grad W = scale * (x_i - x_j) (pointing from j to i is negative)."""
    return -(45.0 / (np.pi * h**6)) * np.clip(h - r, 0.0, None) ** 2 / np.maximum(r, 1e-12)


def _scatter(i: np.ndarray, j: np.ndarray, pair: np.ndarray, n: int) -> np.ndarray:
    """sum over pairs of +pair at i and -pair at j, (n, 3) (bincount: ~10x faster than np.add.at)."""
    return np.column_stack([np.bincount(i, pair[:, c], n) - np.bincount(j, pair[:, c], n) for c in range(3)])


def _wall_tables(h: float, n_per_m3: float, n: int = 257):
    """Density of a continuum (``n_per_m3`` particles) beyond a plane at distance d, and its d-derivative.

    poly6 integrated over the half-space beyond the plane: the disc at distance s from the
    particle holds 2 pi K (h^2 - s^2)^4 / 8 of the kernel (K = 315 / (64 pi h^9)).
    """
    s = np.linspace(0.0, h, n)
    k = 315.0 / (64.0 * np.pi * h**9)
    disc = 2.0 * np.pi * k * (h * h - s * s) ** 4 / 8.0
    # F(d) = int_d^h disc(s) ds (cumulative from the far end, trapezoid).
    seg = 0.5 * (disc[1:] + disc[:-1]) * np.diff(s)
    tail = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    return s, n_per_m3 * tail, -n_per_m3 * disc


class BottleFluid:
    """The liquid of one bottle as position-based fluid particles (see the module docstring).

    Parameters
    ----------
    shape : BottleShape
    volume_l : float
    origin_m, rotation : the bottle frame in the world at the start (upright or not).
    settings : FluidSettings
    seed : int
        Jitters the lattice by up to 2 % of d0 (the reference's own spread over seeds).
    """

    def __init__(self, shape: BottleShape, volume_l: float, origin_m, rotation, settings: FluidSettings = FluidSettings(),
                 seed: int = 0):
        if not (0.0 < volume_l < shape.capacity_l):
            raise ValueError(f"volume_l must be in (0, {shape.capacity_l:.3f}) litres, got {volume_l}")
        self.shape, self.settings = shape, settings
        d0 = settings.spacing_m
        self.h = settings.support_ratio * d0
        self.margin = settings.wall_margin * d0
        self.volume_l = float(volume_l)
        rng = np.random.default_rng(seed)
        local = self._lattice(volume_l)
        local[:, :2] += rng.uniform(-0.02 * d0, 0.02 * d0, (len(local), 2))
        self.n = len(local)
        self.unit_l = self.volume_l / self.n
        origin, rot = np.asarray(origin_m, dtype=float), np.asarray(rotation, dtype=float)
        self.x = origin + local @ rot.T
        self.v = np.zeros_like(self.x)
        self.active = np.ones(self.n, dtype=bool)  # still in the solve
        self.left = np.zeros(self.n, dtype=bool)  # centre has passed the mouth plane
        # Rest density: an interior particle of the same lattice (mass 1 per particle).
        g = np.arange(-3, 4) * d0
        lat = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        self.rho0 = float(_poly6((lat**2).sum(1), self.h).sum())
        r = np.sqrt((lat**2).sum(1))
        g2 = (_spiky_grad_scale(r, self.h) * r) ** 2
        # The constraint's stiffness scale: sum |grad C|^2 of an interior particle.
        self._eps = settings.relaxation * float(g2.sum()) / self.rho0**2
        # The continuum beyond a wall has the rest density (the kernel integrates to 1).
        self._wall_s, self._wall_rho, self._wall_drho = _wall_tables(self.h, self.rho0)
        self.cpu_s = 0.0

    # ------------------------------------------------------------------ geometry
    def _lattice(self, volume_l: float) -> np.ndarray:
        """``round(volume / d0^3)`` points of a cubic lattice filling the upright bottle bottom-up.

        The lattice keeps half a spacing from every wall; a nearly full bottle does not hold
        that many points at spacing d0, so the spacing shrinks (1 % at a time) until it does:
        the liquid starts slightly compressed and expands to its rest density while it settles.
        """
        d0 = self.settings.spacing_m
        n = int(round(volume_l * M3_PER_L / d0**3))
        d = d0
        for _ in range(30):
            pts = self._lattice_points(d)
            if len(pts) >= n:
                return pts[np.lexsort((pts[:, 1], pts[:, 0], pts[:, 2]))][:n].copy()
            d *= 0.99
        raise ValueError(f"{volume_l} l needs {n} particles of {d0} m, the bottle does not hold them")

    def _lattice_points(self, d: float) -> np.ndarray:
        pts = []
        for z0, z1, r in self.shape.sections:
            reach = r - 0.5 * d
            g = np.arange(-reach, reach + 1e-12, d)
            g = g - 0.5 * (g[0] + g[-1])
            xy = [(a, b) for a in g for b in g if a * a + b * b <= reach * reach]
            z = z0 + 0.5 * d
            while z < z1:
                pts.extend((a, b, z) for a, b in xy)
                z += d
        return np.asarray(pts)

    def _sections_with_bounds(self):
        """Per section (z_lo, z_hi, r): the convex cylinder the particle centres may occupy."""
        secs = self.shape.sections
        m = self.margin
        out = []
        for i, (z0, z1, r) in enumerate(secs):
            lo = z0 + m if i == 0 else (z0 + m if secs[i - 1][2] < r else z0 - m)
            if i == len(secs) - 1:
                hi = np.inf
            else:
                hi = z1 - m if secs[i + 1][2] < r else z1 + m
            out.append((lo, hi, r - m))
        return out

    def _project(self, local: np.ndarray) -> np.ndarray:
        """Nearest point of the bottle's inside (shrunk by the wall margin) for each row, bottle frame."""
        best, best_d2 = None, None
        for lo, hi, rr in self._sections_with_bounds():
            z = np.clip(local[:, 2], lo, hi)
            rad = np.hypot(local[:, 0], local[:, 1])
            scale = np.where(rad > rr, rr / np.maximum(rad, 1e-12), 1.0)
            cand = np.column_stack([local[:, 0] * scale, local[:, 1] * scale, z])
            d2 = ((cand - local) ** 2).sum(1)
            if best is None:
                best, best_d2 = cand, d2
            else:
                take = d2 < best_d2
                best[take], best_d2[take] = cand[take], d2[take]
        return best

    def _walls(self, local: np.ndarray):
        """Distances (k, m) and inward unit normals (k, m, 3) of up to k wall planes near each particle, bottle frame."""
        secs = self.shape.sections
        rad = np.hypot(local[:, 0], local[:, 1])
        radial = np.column_stack([local[:, 0], local[:, 1], np.zeros(len(local))]) / np.maximum(rad, 1e-12)[:, None]
        z = local[:, 2]
        dists, normals = [], []
        far = np.full(len(local), np.inf)
        up = np.tile([0.0, 0.0, 1.0], (len(local), 1))
        # Bottom of the first section.
        dists.append(z - secs[0][0])
        normals.append(up)
        # Side wall of the section each particle is in (by height), and the shoulder ceiling above it.
        side = far.copy()
        ceiling = far.copy()
        for i, (z0, z1, r) in enumerate(secs):
            inside = (z >= (z0 if i else -np.inf)) & (z < (z1 if i + 1 < len(secs) else np.inf))
            side[inside] = r - rad[inside]
            if i + 1 < len(secs) and secs[i + 1][2] < r:
                under = inside & (rad > secs[i + 1][2])
                ceiling[under] = z1 - z[under]
        dists += [side, ceiling]
        normals += [-radial, -up]
        return np.stack(dists), np.stack(normals)

    # ------------------------------------------------------------------ stepping
    def poured_l(self) -> float:
        return float(np.count_nonzero(self.left)) * self.unit_l

    def step(self, origin_m, rotation, dt: float) -> None:
        """One substep of length ``dt`` ending with the bottle frame at (origin, rotation)."""
        from scipy.spatial import cKDTree

        c0 = time.process_time()
        s = self.settings
        h = self.h
        act = np.flatnonzero(self.active)
        if len(act) == 0:
            return
        origin, rot = np.asarray(origin_m, dtype=float), np.asarray(rotation, dtype=float)
        x0 = self.x[act]
        v = self.v[act] + np.array([0.0, 0.0, -GRAVITY_M_S2]) * dt
        xp = x0 + v * dt
        inside = ~self.left[act]

        def constrain(xp_):
            loc = (xp_[inside] - origin) @ rot
            xp_[inside] = origin + self._project(loc) @ rot.T
            return loc

        constrain(xp)
        pairs = cKDTree(xp).query_pairs(h, output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
        n = len(act)
        w0 = float(_poly6(np.zeros(1), h)[0])
        for _ in range(s.iterations):
            d = xp[i] - xp[j]
            r2 = (d * d).sum(1)
            w = _poly6(r2, h)
            rho = w0 + np.bincount(i, w, n) + np.bincount(j, w, n)
            grad = _spiky_grad_scale(np.sqrt(r2), h)[:, None] * d  # grad_i W_ij
            gsum = _scatter(i, j, grad, n)
            g2 = (grad * grad).sum(1)
            g2sum = np.bincount(i, g2, n) + np.bincount(j, g2, n)
            # Walls: a continuum of liquid beyond each wall plane near the particle.
            loc = (xp - origin) @ rot
            wd, wn = self._walls(loc)
            wall_rho = np.zeros(n)
            wall_grad = np.zeros((n, 3))
            for dist, nrm in zip(wd, wn):
                near = inside & (dist < h)
                if not near.any():
                    continue
                dd = np.clip(dist[near], 0.0, h)
                wall_rho[near] += np.interp(dd, self._wall_s, self._wall_rho)
                # d(rho)/d(x_i) = rho'(dist) * n (n: direction of growing distance, into the liquid).
                wall_grad[near] += np.interp(dd, self._wall_s, self._wall_drho)[:, None] * (nrm[near] @ rot.T)
            rho += wall_rho
            constraint = np.maximum(rho / self.rho0 - 1.0, 0.0)
            gsum_total = gsum + wall_grad
            denom = ((gsum_total * gsum_total).sum(1) + g2sum) / self.rho0**2
            lam = -constraint / (denom + self._eps)
            pair = (lam[i] + lam[j])[:, None] * grad
            dx = _scatter(i, j, pair, n) + lam[:, None] * wall_grad
            xp += dx / self.rho0
            constrain(xp)
        v = (xp - x0) / dt
        if s.viscosity > 0 and len(i):
            d = xp[i] - xp[j]
            w = _poly6((d * d).sum(1), h)
            dv = (v[j] - v[i]) * w[:, None]
            v = v + s.viscosity * _scatter(i, j, dv, n) / self.rho0
        self.x[act], self.v[act] = xp, v
        # Leaving: the centre past the mouth plane (for good); dropped from the solve h beyond it.
        zl = ((xp - origin) @ rot)[:, 2]
        mouth = self.shape.mouth_z_m
        newly = inside & (zl > mouth)
        self.left[act[newly]] = True
        done = self.left[act] & (zl > mouth + h)
        self.active[act[done]] = False
        self.cpu_s += time.process_time() - c0


def fluid_bottle_pour(path, settings: FluidSettings = FluidSettings(), seed: int = 0, *,
                      shape: BottleShape = BottleShape(), settle_s: float = 0.5, sample_every: int = 4,
                      end_s: float | None = None) -> dict:
    """The position-based liquid in the task's bottle driven along ``path``; poured volume against time.

    Settled for ``settle_s`` at the path's first pose, then moved to the path's pose after every
    step (``settings.substeps`` substeps each, the pose interpolated). Returns the same keys as
    :func:`~kinpractice.tasks.pouring.flow_reference.particle_bottle_pour` (``tilt_every_step_rad``
    is the path's own tilt after each step: the bottle follows the path exactly).
    """
    from scipy.spatial.transform import Rotation, Slerp

    dt = path.time_step_s
    fluid = BottleFluid(shape, path.volume_l, path.origin_m[0], path.rotation[0], settings, seed)
    sub = settings.substeps
    for _ in range(int(round(settle_s / dt)) * sub):
        fluid.step(path.origin_m[0], path.rotation[0], dt / sub)
    lost = fluid.poured_l()
    n = len(path.time_s) if end_s is None else int(np.searchsorted(path.time_s, end_s)) + 1
    rots = Rotation.from_matrix(np.concatenate([path.rotation[:1], path.rotation[:n]]))
    slerp = Slerp(np.arange(n + 1), rots)
    origins = np.concatenate([path.origin_m[:1], path.origin_m[:n]])
    tilt = np.arccos(np.clip(path.rotation[:n, 2, 2], -1.0, 1.0))
    times, poured, tilts, sample_step = [], [], [], []
    for k in range(n):
        for m in range(1, sub + 1):
            a = m / sub
            o = (1 - a) * origins[k] + a * origins[k + 1]
            r = slerp([k + a]).as_matrix()[0]
            fluid.step(o, r, dt / sub)
        if (k + 1) % sample_every == 0 or k == n - 1:
            times.append(float(path.time_s[k]))
            sample_step.append(k)
            poured.append(fluid.poured_l())
            tilts.append(float(tilt[k]))
    return {
        "time_s": times, "sample_step": sample_step, "poured_l": poured, "tilt_rad": tilts,
        "tilt_every_step_rad": tilt.tolist(), "initial_tilt_rad": float(np.arccos(np.clip(path.rotation[0, 2, 2], -1, 1))),
        "time_step_s": dt, "particles": fluid.n, "unit_volume_l": fluid.unit_l, "seed": seed,
        "lost_while_settling_l": lost, "cpu_s": fluid.cpu_s,
        "settings": {k: getattr(settings, k) for k in settings.__dataclass_fields__},
    }


def orifice_discharge_coefficient(hole_radius_m: float = 0.013, settings: FluidSettings = FluidSettings(),
                                  jar_radius_m: float = 0.04, volume_l: float = 0.4, plate_m: float = 0.002,
                                  window_l=(0.05, 0.25)) -> dict:
    """The liquid's own C_d: a jar with a round hole in a thin plate, held upside down (Torricelli's set-up).

    The jar (``jar_radius_m``, 10 cm tall) ends in a ``plate_m`` thick plate with a hole of
    ``hole_radius_m`` (a :class:`BottleShape` whose last section is that short "neck"); the
    liquid starts at rest in the inverted jar. C_d = Q / (A sqrt(2 g h)) with Q the mean
    outflow while ``window_l`` litres have left and h the mean head above the hole over that
    window. A sharp-edged orifice has C_d ~ 0.61 in water (textbook value, vena contracta).
    """
    shape = BottleShape(sections=((0.0, 0.10, jar_radius_m), (0.10, 0.10 + plate_m, hole_radius_m)),
                        empty_mass_kg=0.2)
    rot = np.diag([-1.0, 1.0, -1.0])  # upside down (a half turn about y)
    fluid = BottleFluid(shape, volume_l, np.zeros(3), rot, settings)
    dt = 1.0 / 240.0
    t, out = [], []
    while fluid.poured_l() < window_l[1] and len(t) < 240 * 5:
        fluid.step(np.zeros(3), rot, dt)
        t.append(len(t) * dt + dt)
        out.append(fluid.poured_l())
    t, out = np.asarray(t), np.asarray(out)
    i0, i1 = int(np.searchsorted(out, window_l[0])), int(np.searchsorted(out, window_l[1]))
    if i1 >= len(out) or i1 <= i0:
        raise ValueError(f"the jar did not release {window_l[1]} l within {t[-1]:.1f} s")
    q = (out[i1] - out[i0]) / (t[i1] - t[i0]) * M3_PER_L
    left_m3 = (volume_l - 0.5 * (out[i0] + out[i1])) * M3_PER_L
    head = left_m3 / (np.pi * jar_radius_m**2) + plate_m
    area = np.pi * hole_radius_m**2
    return {"discharge_coefficient": float(q / (area * np.sqrt(2.0 * GRAVITY_M_S2 * head))), "flow_m3_s": float(q),
            "head_m": float(head), "particles": fluid.n, "hole_radius_m": hole_radius_m,
            "spacing_m": settings.spacing_m}
