"""Glass and kitchen scale bodies, and the scale reading.

The scale is a static base on the table and a dynamic pan held to the base by
a fixed user constraint; the scale reads the vertical constraint force (what
the constraint must push up to hold the pan and whatever rests on it), low-pass
filtered as a real scale does, tared with the empty glass.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from kinpractice.sim._silence import import_pybullet

from kinpractice.tasks.pouring.bottle import _ring_of_boxes, box_shape, compound_body, cylinder_shape
from kinpractice.tasks.pouring.liquid import GRAVITY_M_S2

p = import_pybullet()

GLASS_RGBA = (0.75, 0.85, 0.95, 0.45)


@dataclass(frozen=True)
class GlassShape:
    """Drinking glass, metres and kilograms: inner radius, inner height above the bottom, wall, bottom, mass."""

    inner_radius_m: float = 0.035
    height_m: float = 0.12
    wall_m: float = 0.003
    bottom_m: float = 0.006
    mass_kg: float = 0.2
    wall_segments: int = 15  # + the bottom = 16 shapes, pybullet's limit for one compound

    def __post_init__(self) -> None:
        if min(self.inner_radius_m, self.height_m, self.wall_m, self.bottom_m, self.mass_kg) <= 0:
            raise ValueError(f"GlassShape sizes and mass must be > 0, got {self}")
        if self.wall_segments < 8:
            raise ValueError(f"wall_segments must be >= 8, got {self.wall_segments}")

    @property
    def outer_radius_m(self) -> float:
        return self.inner_radius_m + self.wall_m


def create_glass(client: int, shape: GlassShape, bottom_xyz_m, *, urdf: bool | None = None) -> int:
    """Glass as one compound rigid body standing with its outer bottom at ``bottom_xyz_m``.

    Body frame: origin at the outer bottom centre, +z up, which is also the
    centre of mass (pybullet reports base poses at the centre of mass); the
    inside floor is at z = bottom_m and the rim at z = bottom_m + height_m.
    ``urdf``: load ``kinpractice/robots/glass.urdf`` instead (default
    GlassShape only). Off by default: URDF states a wall box's rotation as a
    yaw, and pybullet's reader makes and normalises a quaternion from it
    that is 1-2 ulp off the one built here for 4 of the 15 boxes, which moves
    a pour's readings (the demonstration's replay: max tracking error by
    3e-7 rad, reward by 2e-15); the tasks' results are kept bit for bit.
    """
    if urdf:
        if shape != GlassShape():
            raise ValueError("glass.urdf holds the default GlassShape only")
        from kinpractice.robots import load

        return load(client, "glass", bottom_xyz_m, maximal=True, compound=True)
    z1 = shape.bottom_m + shape.height_m
    shapes = [cylinder_shape(shape.outer_radius_m, 0.0, shape.bottom_m)]
    shapes += [box_shape(*b) for b in _ring_of_boxes(shape.inner_radius_m, shape.outer_radius_m, shape.bottom_m, z1, shape.wall_segments)]
    body = compound_body(client, shapes, shape.mass_kg, bottom_xyz_m, (1.0, 0.0, 0.0, 0.0), GLASS_RGBA, maximal=True)
    p.changeDynamics(body, -1, lateralFriction=0.9, restitution=0.0, physicsClientId=client)
    return body


def glass_contents_mask(positions_m: np.ndarray, glass_pos_m, glass_rotation, shape: GlassShape) -> np.ndarray:
    """True for points inside the glass's inner cylinder, shape (n,).

    ``glass_pos_m`` and ``glass_rotation`` (3x3) are the glass body frame in the world.

    The top is open: a point above the rim is not in the glass.
    """
    if len(positions_m) == 0:
        return np.zeros(0, dtype=bool)
    rot = np.asarray(glass_rotation, dtype=float).reshape(3, 3)
    local = (np.asarray(positions_m) - np.asarray(glass_pos_m)) @ rot
    radial = np.hypot(local[:, 0], local[:, 1])
    return (radial < shape.inner_radius_m) & (local[:, 2] > 0.0) & (local[:, 2] < shape.bottom_m + shape.height_m)


@dataclass(frozen=True)
class ScaleShape:
    """Kitchen scale: square base and round pan, metres and kilograms.

    The pan is no wider than the glass's foot (38 mm): the scale weighs whatever
    rests on its pan, so with a wider pan liquid poured beside the glass onto the
    pan reads as glass content, and practice learned to pour there (R from the
    sensors 0.95-0.995 with an empty glass). Liquid beside a glass this pan holds
    falls on the base or the table and is spill, as the reward needs.
    """

    base_half_m: float = 0.08
    base_height_m: float = 0.02
    pan_radius_m: float = 0.038
    pan_height_m: float = 0.008
    pan_mass_kg: float = 0.3


class Scale:
    """A scale standing on the table; reads the pan's fixed-constraint vertical force.

    Parameters
    ----------
    client : int
    top_of_table_xyz_m : sequence of 3 floats
        Where the base's underside touches the table, metres.
    shape : ScaleShape
    filter_steps : int
        Readings are the mean over the last ``filter_steps`` sampled steps
        (a real scale's low-pass; contact forces of particles jitter per step).
    """

    def __init__(self, client: int, top_of_table_xyz_m, shape: ScaleShape = ScaleShape(), filter_steps: int = 60,
                 *, urdf: bool | None = None):
        if filter_steps < 1:
            raise ValueError(f"filter_steps must be >= 1, got {filter_steps}")
        self.client = client
        self.shape = shape
        x, y, z = (float(v) for v in top_of_table_xyz_m)
        # A 2 mm air gap between base and pan: only the constraint carries the pan.
        self._pan_centre = [x, y, z + shape.base_height_m + 0.002 + 0.5 * shape.pan_height_m]
        if urdf is None:
            urdf = shape == ScaleShape()
        if urdf:
            # kinpractice/robots/scale_{base,pan}.urdf: the same bodies as below (tested).
            if shape != ScaleShape():
                raise ValueError("scale_base.urdf and scale_pan.urdf hold the default ScaleShape only")
            from kinpractice.robots import load

            self.base = load(client, "scale_base", [x, y, z + 0.5 * shape.base_height_m])
            self.pan = load(client, "scale_pan", self._pan_centre)
        else:
            self._build_bodies(x, y, z)
        self.constraint = p.createConstraint(
            self.pan, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], self._pan_centre, physicsClientId=client
        )
        p.changeConstraint(self.constraint, maxForce=5000.0, physicsClientId=client)
        p.setCollisionFilterPair(self.pan, self.base, -1, -1, 0, physicsClientId=client)
        self._samples: deque[float] = deque(maxlen=filter_steps)
        self.tare_kg = 0.0

    def _build_bodies(self, x: float, y: float, z: float) -> None:
        client, shape = self.client, self.shape
        base_col = p.createCollisionShape(
            p.GEOM_BOX, halfExtents=[shape.base_half_m, shape.base_half_m, 0.5 * shape.base_height_m], physicsClientId=client
        )
        base_vis = p.createVisualShape(
            p.GEOM_BOX,
            halfExtents=[shape.base_half_m, shape.base_half_m, 0.5 * shape.base_height_m],
            rgbaColor=[0.2, 0.2, 0.22, 1],
            physicsClientId=client,
        )
        self.base = p.createMultiBody(0.0, base_col, base_vis, [x, y, z + 0.5 * shape.base_height_m], physicsClientId=client)
        pan_col = p.createCollisionShape(
            p.GEOM_CYLINDER, radius=shape.pan_radius_m, height=shape.pan_height_m, physicsClientId=client
        )
        pan_vis = p.createVisualShape(
            p.GEOM_CYLINDER, radius=shape.pan_radius_m, length=shape.pan_height_m, rgbaColor=[0.8, 0.8, 0.82, 1],
            physicsClientId=client,
        )
        self.pan = p.createMultiBody(shape.pan_mass_kg, pan_col, pan_vis, self._pan_centre, physicsClientId=client)
        p.changeDynamics(self.pan, -1, lateralFriction=0.9, restitution=0.0, physicsClientId=client)

    @property
    def top_z_m(self) -> float:
        """Height of the pan's top surface (where the glass stands), metres."""
        return self._pan_centre[2] + 0.5 * self.shape.pan_height_m

    @property
    def pan_top_xyz_m(self) -> tuple[float, float, float]:
        return (self._pan_centre[0], self._pan_centre[1], self.top_z_m)

    def sample(self) -> None:
        """Record the vertical force of this step (call once after every stepSimulation)."""
        fz = p.getConstraintState(self.constraint, physicsClientId=self.client)[2]
        self._samples.append(float(fz))

    def gross_kg(self) -> float:
        """Filtered mass on the pan, pan excluded, kilograms: mean(F_z)/g - pan mass."""
        if not self._samples:
            raise ValueError("Scale has no samples yet: call sample() after stepping the simulation")
        return float(np.mean(self._samples)) / GRAVITY_M_S2 - self.shape.pan_mass_kg

    def tare(self) -> None:
        """Zero the reading with what is on the pan now (the empty glass)."""
        self.tare_kg = self.gross_kg()

    def read_kg(self) -> float:
        """Tared, filtered reading, kilograms."""
        return self.gross_kg() - self.tare_kg
