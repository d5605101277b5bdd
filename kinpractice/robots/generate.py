"""Write the scene's URDF files from the constants the tasks use.

Run ``python scenarios/write_scene_urdfs.py`` after changing a shape constant
(``BottleShape``, ``GlassShape``, ``ScaleShape``, ``PouringConfig``'s table,
``SpoonSpec``, ``SceneSpec``); ``tests/test_robots_urdf.py`` fails while the
committed files differ from what this writes.

Every number is written with ``repr`` (the shortest decimal that reads back
as the same double), so a body loaded from the file has the very masses,
inertias, sizes and offsets of the body the code would build. Where the code
lets pybullet derive an inertia from the collision shapes (glass, scale pan,
ball), the generator builds the code's body in a DIRECT client and writes the
inertia pybullet derived (the glass's is that of the bounding box of its
compound, pybullet's rule), so loading the file gives the same dynamics.

Load the files with :data:`LOAD_FLAGS` (implicit cylinders instead of
meshed ones, inertia from the file instead of recomputed).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import escape

from kinpractice.robots import LOAD_FLAGS, NAMES, ROBOTS_DIR  # noqa: F401  (LOAD_FLAGS: re-exported)


def _f(x: float) -> str:
    return repr(float(x))


def _v(values) -> str:
    return " ".join(_f(v) for v in values)


@dataclass(frozen=True)
class Geom:
    """One primitive shape of a link, in the link frame (metres, yaw about z in radians).

    ``kind`` is "box" (``size`` = half extents), "cylinder" (``size`` =
    (radius, length), axis z) or "sphere" (``size`` = (radius,)).
    """

    kind: str
    size: tuple
    xyz: tuple = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0

    def xml(self) -> str:
        if self.kind == "box":
            g = f'<box size="{_v(2.0 * h for h in self.size)}"/>'
        elif self.kind == "cylinder":
            g = f'<cylinder radius="{_f(self.size[0])}" length="{_f(self.size[1])}"/>'
        elif self.kind == "sphere":
            g = f'<sphere radius="{_f(self.size[0])}"/>'
        else:
            raise ValueError(f"unknown geometry kind {self.kind!r}; expected box, cylinder or sphere")
        return f'<origin xyz="{_v(self.xyz)}" rpy="0.0 0.0 {_f(self.yaw_rad)}"/><geometry>{g}</geometry>'


@dataclass(frozen=True)
class Link:
    """A URDF link: mass (kg), principal inertia (kg m^2) at ``com_xyz`` (m), shapes, colour, contact."""

    name: str
    mass_kg: float
    inertia_diag: tuple
    com_xyz: tuple = (0.0, 0.0, 0.0)
    collisions: tuple = ()
    visuals: tuple | None = None  # None: the collision shapes
    rgba: tuple = (0.7, 0.7, 0.7, 1.0)
    contact: dict = field(default_factory=dict)  # pybullet's <contact>: lateral_friction, restitution, ...

    def xml(self) -> str:
        ixx, iyy, izz = self.inertia_diag
        lines = [f'  <link name="{self.name}">']
        lines.append(
            f'    <inertial><origin xyz="{_v(self.com_xyz)}" rpy="0.0 0.0 0.0"/><mass value="{_f(self.mass_kg)}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0.0" ixz="0.0" iyy="{_f(iyy)}" iyz="0.0" izz="{_f(izz)}"/></inertial>'
        )
        if self.contact:
            inner = "".join(f'<{k} value="{_f(v)}"/>' for k, v in self.contact.items())
            lines.append(f"    <contact>{inner}</contact>")
        material = f'<material name="{self.name}_colour"><color rgba="{_v(self.rgba)}"/></material>'
        for g in self.visuals if self.visuals is not None else self.collisions:
            lines.append(f"    <visual>{g.xml()}{material}</visual>")
        for g in self.collisions:
            lines.append(f"    <collision>{g.xml()}</collision>")
        lines.append("  </link>")
        return "\n".join(lines)


@dataclass(frozen=True)
class Joint:
    """A URDF joint from ``parent`` to ``child`` at ``xyz`` (m); ``limits`` (lower, upper rad, effort N m, velocity rad/s)."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple
    axis: tuple = (0.0, 0.0, 1.0)
    limits: tuple | None = None

    def xml(self) -> str:
        s = (f'  <joint name="{self.name}" type="{self.kind}"><parent link="{self.parent}"/>'
             f'<child link="{self.child}"/><origin xyz="{_v(self.xyz)}" rpy="0.0 0.0 0.0"/>')
        if self.kind != "fixed":
            s += f'<axis xyz="{_v(self.axis)}"/>'
        if self.limits is not None:
            lo, hi, effort, vel = self.limits
            s += f'<limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}" velocity="{_f(vel)}"/>'
        return s + "</joint>"


def urdf_text(name: str, comment: str, links, joints=()) -> str:
    """The URDF document of one robot: a comment (what it is, units, provenance), links and joints."""
    body = "\n".join([link.xml() for link in links] + [joint.xml() for joint in joints])
    return (
        '<?xml version="1.0"?>\n'
        f"<!-- {escape(comment.strip())}\n"
        "     Written by kinpractice.robots.generate from the code's constants: do not edit by hand. -->\n"
        f'<robot name="{name}">\n{body}\n</robot>\n'
    )


def _shape_geoms(shapes, offset=(0.0, 0.0, 0.0)) -> tuple:
    """Geoms from the pouring bodies' shape tuples (geom_type, radius, length, half, pos, quat_wxyz)."""
    from kinpractice.sim._silence import import_pybullet

    p = import_pybullet()
    out = []
    for kind, radius, length, half, pos, quat in shapes:
        w, x, y, z = (float(q) for q in quat)
        if abs(x) > 0 or abs(y) > 0:
            raise ValueError(f"only rotations about z can be written, got quaternion {quat}")
        yaw = _yaw_of(w, z)
        xyz = tuple(float(a) - float(b) for a, b in zip(pos, offset))
        if kind == p.GEOM_BOX:
            out.append(Geom("box", tuple(float(h) for h in half), xyz, yaw))
        elif kind == p.GEOM_CYLINDER:
            out.append(Geom("cylinder", (float(radius), float(length)), xyz, yaw))
        else:
            raise ValueError(f"unsupported pybullet geometry type {kind}")
    return tuple(out)


def _urdf_quaternion(yaw_rad: float) -> tuple[float, float]:
    """(w, z) of the rotation pybullet's URDF reader makes from ``rpy="0 0 yaw"``: libm cos and sin of
    yaw / 2, then normalised by multiplying with 1 / length (Bullet's UrdfParser and btQuaternion)."""
    psi = yaw_rad / 2.0
    c, s = math.cos(psi), math.sin(psi)
    inv = 1.0 / math.sqrt(0.0 * 0.0 + 0.0 * 0.0 + s * s + c * c)
    return c * inv, s * inv


def _yaw_of(w: float, z: float) -> float:
    """A yaw (rad) from which pybullet's URDF reader makes the very doubles (w, z) of a rotation about z.

    ``2 atan2(z, w)`` read back gives a quaternion an ulp or two off (the
    reader's cos, sin and normalisation round): the nearest doubles around
    it are tried until one gives back (w, z) exactly; the first guess if
    none does (then the body differs from the code's by those ulps).
    """
    yaw = 2.0 * math.atan2(z, w)
    candidates, up, down = [yaw], yaw, yaw
    for _ in range(256):
        up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
        candidates += [up, down]
    for a in candidates:
        if _urdf_quaternion(a) == (w, z):
            return a
    return yaw


def _derived_inertia(build) -> tuple[float, float, float]:
    """The local inertia diagonal pybullet derives for the body ``build(client)`` returns (kg m^2)."""
    from kinpractice.sim._silence import import_pybullet

    p = import_pybullet()
    client = p.connect(p.DIRECT)
    try:
        body = build(client)
        return tuple(float(v) for v in p.getDynamicsInfo(body, -1, physicsClientId=client)[2])
    finally:
        p.disconnect(client)


# ---------------------------------------------------------------------- pouring
def bottle_urdf(shape=None) -> str:
    """The reduced-model bottle (solid body and neck cylinders), empty; frame = centre of mass."""
    from kinpractice.tasks.pouring.bottle import (
        BOTTLE_RGBA, bottle_com_in_bottle_frame_m, bottle_inertia_diagonal, cylinder_shape,
    )
    from kinpractice.tasks.pouring.liquid import BottleShape

    shape = BottleShape() if shape is None else shape
    w = shape.wall_m
    shapes = [cylinder_shape(shape.sections[0][2] + w, -w, shape.sections[0][1])]
    shapes += [cylinder_shape(r + w, z0, z1) for z0, z1, r in shape.sections[1:]]
    com = tuple(float(v) for v in bottle_com_in_bottle_frame_m(shape))
    mass = shape.empty_mass_kg
    link = Link("bottle", mass, bottle_inertia_diagonal(shape, mass), collisions=_shape_geoms(shapes, com),
                rgba=BOTTLE_RGBA, contact={"lateral_friction": 0.8, "restitution": 0.0})
    sections = ", ".join(f"z {z0:g}-{z1:g} m radius {r * 1000:g} mm" for z0, z1, r in shape.sections)
    comment = (
        f"The pouring bottle (reduced liquid model): inside sections {sections} (the last is the neck, "
        f"its top the mouth), wall {w * 1000:g} mm; collision = solid cylinders of the outer profile. "
        f"Empty mass {mass:g} kg; the task sets mass and inertia (solid cylinder, radius "
        f"{shape.body_radius_m + w:g} m, height {shape.mouth_z_m:g} m) to bottle + liquid at run time. "
        f"Link frame = centre of mass, {com[2]:g} m above the inside of the bottom, +z towards the mouth."
    )
    return urdf_text("kinpractice_bottle", comment, [link])


def _glass_shapes(shape):
    from kinpractice.tasks.pouring.bottle import _ring_of_boxes, box_shape, cylinder_shape

    z1 = shape.bottom_m + shape.height_m
    shapes = [cylinder_shape(shape.outer_radius_m, 0.0, shape.bottom_m)]
    shapes += [box_shape(*b) for b in _ring_of_boxes(shape.inner_radius_m, shape.outer_radius_m, shape.bottom_m, z1,
                                                      shape.wall_segments)]
    return shapes


def glass_urdf(shape=None) -> str:
    """The drinking glass: a bottom disc and a ring of wall boxes; frame at the outer bottom centre."""
    from kinpractice.tasks.pouring.glass import GLASS_RGBA, GlassShape, create_glass

    shape = GlassShape() if shape is None else shape
    inertia = _derived_inertia(lambda c: create_glass(c, shape, (0.0, 0.0, 0.0), urdf=False))
    link = Link("glass", shape.mass_kg, inertia, collisions=_shape_geoms(_glass_shapes(shape)), rgba=GLASS_RGBA,
                contact={"lateral_friction": 0.9, "restitution": 0.0})
    comment = (
        f"The drinking glass on the scale: inner radius {shape.inner_radius_m:g} m, inner height {shape.height_m:g} m, "
        f"wall {shape.wall_m * 1000:g} mm ({shape.wall_segments} boxes), bottom {shape.bottom_m * 1000:g} mm, "
        f"mass {shape.mass_kg:g} kg. Inertia as pybullet derives it for the compound (its bounding box). "
        "Link frame at the outer bottom centre, +z up. Load with useMaximalCoordinates=True as the task does."
    )
    return urdf_text("kinpractice_glass", comment, [link])


def scale_base_urdf(shape=None) -> str:
    """The kitchen scale's static base (a box); frame at its centre."""
    from kinpractice.tasks.pouring.glass import ScaleShape

    shape = ScaleShape() if shape is None else shape
    half = (shape.base_half_m, shape.base_half_m, 0.5 * shape.base_height_m)
    link = Link("scale_base", 0.0, (0.0, 0.0, 0.0), collisions=(Geom("box", half),), rgba=(0.2, 0.2, 0.22, 1.0))
    comment = (
        f"The kitchen scale's base: {2 * shape.base_half_m:g} x {2 * shape.base_half_m:g} x {shape.base_height_m:g} m, "
        "static (mass 0). Link frame at its centre. The pan (scale_pan.urdf) floats 2 mm above it, held by a "
        "fixed constraint whose vertical force is the scale's reading."
    )
    return urdf_text("kinpractice_scale_base", comment, [link])


def scale_pan_urdf(shape=None) -> str:
    """The kitchen scale's pan (a cylinder); frame at its centre."""
    from kinpractice.sim._silence import import_pybullet
    from kinpractice.tasks.pouring.glass import ScaleShape

    p = import_pybullet()
    shape = ScaleShape() if shape is None else shape

    def build(c):
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=shape.pan_radius_m, height=shape.pan_height_m,
                                     physicsClientId=c)
        return p.createMultiBody(shape.pan_mass_kg, col, -1, [0, 0, 0], physicsClientId=c)

    link = Link("scale_pan", shape.pan_mass_kg, _derived_inertia(build),
                collisions=(Geom("cylinder", (shape.pan_radius_m, shape.pan_height_m)),),
                rgba=(0.8, 0.8, 0.82, 1.0), contact={"lateral_friction": 0.9, "restitution": 0.0})
    comment = (
        f"The kitchen scale's pan: radius {shape.pan_radius_m:g} m, height {shape.pan_height_m:g} m, "
        f"mass {shape.pan_mass_kg:g} kg (inertia as pybullet derives it for the cylinder). Link frame at its centre."
    )
    return urdf_text("kinpractice_scale_pan", comment, [link])


def table_size() -> tuple[tuple[float, float], float]:
    """The pouring task's table: half extents (x, y) and the height of its top, metres."""
    from kinpractice.tasks.pouring.config import PouringConfig

    cfg = PouringConfig()
    return (float(cfg.table_half_xy_m[0]), float(cfg.table_half_xy_m[1])), float(cfg.table_top_z_m)


def table_urdf() -> str:
    """The pouring table: a static box standing on z = 0; frame at its centre."""
    (hx, hy), top = table_size()
    link = Link("table", 0.0, (0.0, 0.0, 0.0), collisions=(Geom("box", (hx, hy, 0.5 * top)),),
                rgba=(0.6, 0.45, 0.3, 1.0), contact={"lateral_friction": 0.8, "restitution": 0.0})
    comment = (
        f"The pouring table: {2 * hx:g} x {2 * hy:g} m, top at {top:g} m, static (mass 0). "
        f"Link frame at the box centre (place it at z = {0.5 * top:g} m to stand on the floor)."
    )
    return urdf_text("kinpractice_table", comment, [link])


# ---------------------------------------------------------------------- throwing
def _cup_boxes(spec):
    """The cup's plate and four lips: (half extents, centre) in the hinge frame, as the spoon builds them."""
    hx, hy, hz = spec.cup_half_extents_m
    lip_h, lip_t = 0.5 * spec.lip_height_m, 0.002
    z_lip = hz + lip_h
    half = [(hx, hy, hz), (lip_t, hy, lip_h), (lip_t, hy, lip_h), (hx, lip_t, lip_h), (hx, lip_t, lip_h)]
    pos = [(hx, 0.0, 0.0), (lip_t, 0.0, z_lip), (2 * hx - lip_t, 0.0, z_lip), (hx, hy - lip_t, z_lip),
           (hx, -(hy - lip_t), z_lip)]
    return [Geom("box", tuple(float(v) for v in h), tuple(float(v) for v in x)) for h, x in zip(half, pos)]


def spoon_urdf(spec=None) -> str:
    """The elastic spoon: handle (root link, frame at the grip point) and cup on the revolute hinge."""
    from kinpractice.tasks.throwing.spoon import SpoonSpec

    s = SpoonSpec() if spec is None else spec
    l, m = s.handle_length_m, s.handle_mass_kg
    half_len = 0.5 * l
    handle_inertia = (m * (0.02**2 + 0.01**2) / 12, m * (l**2 + 0.01**2) / 12, m * (l**2 + 0.02**2) / 12)
    handle = Link("handle", m, handle_inertia, com_xyz=(half_len, 0.0, 0.0),
                  collisions=(Geom("box", (half_len, 0.01, 0.005), (half_len, 0.0, 0.0)),),
                  rgba=(0.55, 0.35, 0.2, 1.0), contact={"lateral_friction": 0.6})
    cup = Link("cup", s.cup_mass_kg, tuple(float(v) for v in s.cup_inertia_diag),
               com_xyz=tuple(float(v) for v in s.cup_com_m), collisions=tuple(_cup_boxes(s)),
               rgba=(0.75, 0.75, 0.8, 1.0),
               contact={"lateral_friction": 0.6, "restitution": 0.0, "rolling_friction": 0.0})
    # "continuous": a revolute joint without limits, as the code builds it (pybullet would enforce URDF limits).
    hinge = Joint("hinge", "continuous" if s.elastic else "fixed", "handle", "cup", (l, 0.0, 0.0), (0.0, 1.0, 0.0))
    comment = (
        f"The elastic throwing spoon: handle {l:g} m, {m:g} kg (a 2 x 1 cm bar); cup plate "
        f"{2 * s.cup_half_extents_m[0]:g} x {2 * s.cup_half_extents_m[1]:g} m with {s.lip_height_m * 1000:g} mm lips, "
        f"{s.cup_mass_kg:g} kg, on a revolute (continuous) hinge about the handle's y axis at the handle's end. "
        f"The hinge is passive in pybullet (disable its velocity motor: VELOCITY_CONTROL, force=0); the spoon's "
        f"elasticity is a torsional spring-damper applied as joint torque every step by the code "
        f"(kinpractice.tasks.throwing.spoon): tau = -k (phi - phi_0) - c dphi with k = {s.stiffness_nm_per_rad:g} N m/rad, "
        f"c = {s.damping_nms_per_rad:g} N m s/rad, phi_0 = {s.rest_angle_rad:g} rad (hinge inertia "
        f"{s.hinge_inertia_kg_m2:.3g} kg m^2, sqrt(k/I) = {s.natural_frequency_rad_s():.3g} rad/s). "
        "Root frame = the spoon frame S: origin at the grip point, handle along +x, cup opening towards +z."
    )
    return urdf_text("kinpractice_spoon", comment, [handle, cup], [hinge])


def ball_urdf(scene=None) -> str:
    """The thrown ball: a sphere; frame at its centre."""
    from kinpractice.sim._silence import import_pybullet
    from kinpractice.tasks.throwing.scene import SceneSpec

    p = import_pybullet()
    sc = SceneSpec() if scene is None else scene
    r = sc.ball_radius_m

    def build(c):
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=r, physicsClientId=c)
        return p.createMultiBody(sc.ball_mass_kg, col, -1, [0, 0, 0], physicsClientId=c)

    link = Link("ball", sc.ball_mass_kg, _derived_inertia(build), collisions=(Geom("sphere", (r,)),),
                rgba=(0.9, 0.2, 0.1, 1.0),
                contact={"lateral_friction": sc.ball_friction, "restitution": 0.0, "rolling_friction": 0.0,
                         "spinning_friction": 0.0})
    comment = (
        f"The thrown ball: radius {r:g} m, mass {sc.ball_mass_kg:g} kg, friction {sc.ball_friction:g}, no restitution. "
        "The task also sets linear and angular damping to 0 (URDF cannot say it): the flight is drag-free."
    )
    return urdf_text("kinpractice_ball", comment, [link])


def basket_geoms(basket, segments: int = 16) -> tuple:
    """Wall boxes on a ring and the bottom disc of a basket, frame at the floor centre (metres)."""
    r_mid = 0.5 * (basket.inner_radius_m + basket.outer_radius_m)
    half_w = r_mid * math.tan(math.pi / segments) + 0.5 * basket.wall_thickness_m
    walls = tuple(
        Geom("box", (0.5 * basket.wall_thickness_m, half_w, 0.5 * basket.height_m),
             (r_mid * math.cos(2 * math.pi * k / segments), r_mid * math.sin(2 * math.pi * k / segments),
              0.5 * basket.height_m), 2 * math.pi * k / segments)
        for k in range(segments)
    )
    bottom = Geom("cylinder", (basket.outer_radius_m, basket.bottom_thickness_m),
                  (0.0, 0.0, 0.5 * basket.bottom_thickness_m))
    return walls + (bottom,)


def basket_urdf(scene=None) -> str:
    """The target basket: an open cylinder of wall boxes on a bottom disc, static; frame at the floor centre."""
    from kinpractice.tasks.throwing.scene import SceneSpec

    sc = SceneSpec() if scene is None else scene
    basket = sc.basket_at((0.0, 0.0))
    link = Link("basket", 0.0, (0.0, 0.0, 0.0), collisions=basket_geoms(basket), rgba=(0.3, 0.55, 0.3, 1.0))
    comment = (
        f"The throwing target: an open basket, inner radius {basket.inner_radius_m:g} m, wall "
        f"{basket.wall_thickness_m * 1000:g} mm (16 boxes), height {basket.height_m:g} m, bottom "
        f"{basket.bottom_thickness_m * 1000:g} mm; static. Link frame at the centre of its underside on the floor. "
        "The task measures landings on its exact surfaces (kinpractice.tasks.throwing.flight); this body is drawn."
    )
    return urdf_text("kinpractice_basket", comment, [link])


WRITERS = {
    "bottle": bottle_urdf, "glass": glass_urdf, "scale_base": scale_base_urdf, "scale_pan": scale_pan_urdf,
    "table": table_urdf, "spoon": spoon_urdf, "ball": ball_urdf, "basket": basket_urdf,
}
assert tuple(WRITERS) == NAMES


def scene_urdfs() -> dict[str, str]:
    """Every scene URDF's text from the code's default constants, by name."""
    return {name: write() for name, write in WRITERS.items()}


def write_all(directory: Path = ROBOTS_DIR) -> list[Path]:
    """Write every scene URDF into ``directory`` (atomically, one file at a time); returns the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in scene_urdfs().items():
        path = directory / f"{name}.urdf"
        tmp = directory / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
        paths.append(path)
    return paths
