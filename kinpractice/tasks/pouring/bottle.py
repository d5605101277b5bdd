"""Bottle bodies in pybullet: the reduced-model bottle and the hollow all-particle bottle.

The bottle frame has its origin at the centre of the inside of the bottom and
+z along the axis towards the mouth, as in
:class:`~kinpractice.tasks.pouring.liquid.BottleShape`. The pybullet body's
base frame is the bottle frame shifted along +z to the centre of mass
(:func:`bottle_com_in_bottle_frame_m`), with the same axes.
"""

from __future__ import annotations

import numpy as np
from kinpractice.sim._silence import import_pybullet

from kinpractice.primitives.quaternion import xyzw_from_wxyz
from kinpractice.tasks.pouring.liquid import BottleShape

p = import_pybullet()

BOTTLE_RGBA = (0.35, 0.75, 0.45, 0.55)


def cylinder_inertia_diagonal(mass_kg: float, radius_m: float, height_m: float) -> tuple[float, float, float]:
    """Solid cylinder about its centre, axis z: (m(3r^2+h^2)/12, same, m r^2/2), kg m^2."""
    ixx = mass_kg * (3.0 * radius_m**2 + height_m**2) / 12.0
    return (ixx, ixx, 0.5 * mass_kg * radius_m**2)


def bottle_com_in_bottle_frame_m(shape: BottleShape, hollow: bool = False) -> np.ndarray:
    """Where the pybullet body's base frame (= its centre of mass) sits in the bottle frame, metres.

    Reduced bottle: the middle of the body section, whatever the fill
    (pybullet cannot move a body's centre of mass at run time). Hollow
    bottle: the bottle frame origin itself (its own mass hardly matters, the
    liquid is the particles).
    """
    if hollow:
        return np.zeros(3)
    z0, z1, _ = shape.sections[0]
    return np.array([0.0, 0.0, 0.5 * (z0 + z1)])


def bottle_inertia_diagonal(shape: BottleShape, total_mass_kg: float) -> tuple[float, float, float]:
    """Inertia of bottle + liquid as a solid cylinder of the outer body size, kg m^2."""
    return cylinder_inertia_diagonal(total_mass_kg, shape.body_radius_m + shape.wall_m, shape.mouth_z_m)


def _ring_of_boxes(radius_in: float, radius_out: float, z0: float, z1: float, n: int):
    """Boxes (half extents, positions, orientations (w, x, y, z)) tiling an annulus prism without gaps.

    Each box spans radially [radius_in, radius_out] and is as wide as the
    circumscribed polygon side at radius_out, so the hole left inside is the
    regular n-gon circumscribed about radius_in.
    """
    half_w = radius_out * np.tan(np.pi / n) + 1e-4
    half = [0.5 * (radius_out - radius_in), half_w, 0.5 * (z1 - z0)]
    rc = 0.5 * (radius_in + radius_out)
    out = []
    for k in range(n):
        a = 2.0 * np.pi * k / n
        quat_wxyz = (np.cos(0.5 * a), 0.0, 0.0, np.sin(0.5 * a))  # rotation by a about z
        out.append((half, [rc * np.cos(a), rc * np.sin(a), 0.5 * (z0 + z1)], quat_wxyz))
    return out


MAX_SHAPES_PER_ARRAY = 16  # pybullet silently truncates shape arrays beyond 16 children


def compound_body(client: int, shapes, mass_kg: float, position_m, quat_wxyz, rgba, *, maximal: bool = False) -> int:
    """One rigid body from primitive shapes; more than 16 shapes become links on fixed joints.

    Parameters
    ----------
    shapes : list of (geom_type, radius_m, length_m, half_extents_m, position_m, quat_wxyz)
        In the body frame, which is also the centre-of-mass frame (no
        inertial offset: pybullet reports and resets base poses at the centre
        of mass, and user constraints attach there, so keeping them equal
        removes a whole class of frame mistakes).
    mass_kg : float
        Total mass; links beyond the base carry 1 g each (the base the rest).

    maximal : bool
        A maximal-coordinates rigid body (at most 16 shapes): its contacts with
        the particles go through Bullet's rigid-body solver, much cheaper than
        the multibody one; but pybullet cannot attach user constraints to it.
    """
    chunks = [shapes[i : i + MAX_SHAPES_PER_ARRAY] for i in range(0, len(shapes), MAX_SHAPES_PER_ARRAY)]
    cols, viss = [], []
    for chunk in chunks:
        kwargs = dict(
            shapeTypes=[s[0] for s in chunk],
            radii=[float(s[1]) for s in chunk],
            lengths=[float(s[2]) for s in chunk],
            halfExtents=[[float(v) for v in s[3]] for s in chunk],
            physicsClientId=client,
        )
        pos = [[float(v) for v in s[4]] for s in chunk]
        orn = [xyzw_from_wxyz(s[5]).tolist() for s in chunk]
        cols.append(p.createCollisionShapeArray(collisionFramePositions=pos, collisionFrameOrientations=orn, **kwargs))
        viss.append(
            p.createVisualShapeArray(
                visualFramePositions=pos, visualFrameOrientations=orn, rgbaColors=[list(rgba)] * len(chunk), **kwargs
            )
        )
    n_links = len(chunks) - 1
    link_mass = 1e-3
    if maximal and n_links:
        raise ValueError(f"a maximal-coordinates body holds at most {MAX_SHAPES_PER_ARRAY} shapes, got {len(shapes)}")
    extra = {"useMaximalCoordinates": True} if maximal else {}
    return p.createMultiBody(
        **extra,
        baseMass=mass_kg - n_links * link_mass,
        baseCollisionShapeIndex=cols[0],
        baseVisualShapeIndex=viss[0],
        basePosition=list(position_m),
        baseOrientation=xyzw_from_wxyz(quat_wxyz).tolist(),
        linkMasses=[link_mass] * n_links,
        linkCollisionShapeIndices=cols[1:],
        linkVisualShapeIndices=viss[1:],
        linkPositions=[[0, 0, 0]] * n_links,
        linkOrientations=[[0, 0, 0, 1]] * n_links,
        linkInertialFramePositions=[[0, 0, 0]] * n_links,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * n_links,
        linkParentIndices=[0] * n_links,
        linkJointTypes=[p.JOINT_FIXED] * n_links,
        linkJointAxis=[[0, 0, 1]] * n_links,
        physicsClientId=client,
    )


def box_shape(half, pos, orn):
    return (p.GEOM_BOX, 0.0, 0.0, half, pos, orn)


def cylinder_shape(radius, z0, z1):
    return (p.GEOM_CYLINDER, radius, z1 - z0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.5 * (z0 + z1)), (1.0, 0.0, 0.0, 0.0))


def create_bottle(
    client: int,
    shape: BottleShape,
    liquid_mass_kg: float,
    position_m=(0.0, 0.0, 1.0),
    quat_wxyz=(1.0, 0.0, 0.0, 0.0),
    *,
    hollow: bool = False,
    wall_segments: int = 12,
    urdf: bool | None = None,
) -> int:
    """Create the bottle as one rigid body; returns its pybullet body id.

    Parameters
    ----------
    client : int
        pybullet physics client id.
    shape : BottleShape
    liquid_mass_kg : float
        Liquid carried in the body's own mass (reduced model); 0 for the
        all-particle bottle, whose liquid is the particles inside it.
    position_m, quat_wxyz
        Pose of the body's base frame = its centre of mass, which sits at
        :func:`bottle_com_in_bottle_frame_m` in the bottle frame.
    hollow : bool
        False: collision shape = solid cylinders of the outer profile (the
        particles are filtered out from colliding with it, they come out of
        it). True: a real container made of boxes (walls, bottom, shoulders)
        with an open mouth, for the all-particle reference; its links are
        fixed to the base, and its centre of mass is at the bottle frame origin.
    urdf : bool or None
        Load the reduced bottle from ``kinpractice/robots/bottle.urdf`` (the
        same body, tested) instead of building it; None: when ``shape`` is
        the default one the file was written for. The hollow bottle is always
        built here (its links on fixed joints have no counterpart in the file).
    """
    if liquid_mass_kg < 0:
        raise ValueError(f"liquid_mass_kg must be >= 0, got {liquid_mass_kg}")
    if urdf is None:
        urdf = not hollow and shape == BottleShape()
    if urdf:
        if hollow or shape != BottleShape():
            raise ValueError("bottle.urdf holds the reduced bottle of the default BottleShape only")
        from kinpractice.robots import load

        total = shape.empty_mass_kg + liquid_mass_kg
        body = load(client, "bottle", position_m, xyzw_from_wxyz(quat_wxyz).tolist(), compound=True)
        set_bottle_mass(client, body, shape, total)
        return body
    w = shape.wall_m
    shapes = []
    if hollow:
        shapes.append(cylinder_shape(shape.sections[0][2] + w, -w, 0.0))  # bottom plate
        for i, (z0, z1, r) in enumerate(shape.sections):
            shapes += [box_shape(*b) for b in _ring_of_boxes(r, r + w, z0, z1, wall_segments)]
            if i + 1 < len(shape.sections) and shape.sections[i + 1][2] < r:
                # shoulder: annulus closing this section down to the next radius
                shapes += [box_shape(*b) for b in _ring_of_boxes(shape.sections[i + 1][2], r + w, z1, z1 + w, wall_segments)]
    else:
        shapes.append(cylinder_shape(shape.sections[0][2] + w, -w, shape.sections[0][1]))
        shapes += [cylinder_shape(r + w, z0, z1) for z0, z1, r in shape.sections[1:]]
    com = bottle_com_in_bottle_frame_m(shape, hollow)
    shapes = [(s[0], s[1], s[2], s[3], tuple(np.asarray(s[4]) - com), s[5]) for s in shapes]
    total = shape.empty_mass_kg + liquid_mass_kg
    body = compound_body(client, shapes, total, position_m, quat_wxyz, BOTTLE_RGBA)
    if not hollow:
        set_bottle_mass(client, body, shape, total)
    for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
        p.changeDynamics(body, link, lateralFriction=0.8, restitution=0.0, physicsClientId=client)
    return body


def set_bottle_mass(client: int, body: int, shape: BottleShape, total_mass_kg: float) -> None:
    """Set the bottle body's mass and inertia (so the wrist F/T feels the liquid that is left)."""
    p.changeDynamics(
        body, -1, mass=total_mass_kg, localInertiaDiagonal=bottle_inertia_diagonal(shape, total_mass_kg),
        physicsClientId=client,
    )
