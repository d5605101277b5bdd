"""The scene's own URDF files (bottle, glass, kitchen scale, table, spoon, ball, basket).

The files in this folder are written by :mod:`kinpractice.robots.generate`
from the constants the tasks use (``BottleShape``, ``GlassShape``,
``ScaleShape``, ``PouringConfig``, ``SpoonSpec``, ``SceneSpec``); a test
checks that the committed files equal what the generator writes, so they
cannot drift. The Talos arm is not here: :mod:`kinpractice.sim.urdf` cuts it
from ``example-robot-data`` at run time (its meshes may not be copied).

This module only locates files; it imports nothing from the tasks.
"""

from __future__ import annotations

from pathlib import Path

#: Folder holding the committed URDF files (installed as package data).
ROBOTS_DIR = Path(__file__).resolve().parent

#: The committed files, by name (without ``.urdf``).
NAMES = ("bottle", "glass", "scale_base", "scale_pan", "table", "spoon", "ball", "basket")


def urdf_path(name: str) -> Path:
    """Absolute path of the committed URDF ``name`` (one of :data:`NAMES`)."""
    if name not in NAMES:
        raise ValueError(f"no scene URDF named {name!r}; expected one of {', '.join(NAMES)}")
    return ROBOTS_DIR / f"{name}.urdf"


#: ``URDF_USE_INERTIA_FROM_FILE | URDF_USE_IMPLICIT_CYLINDER``: the file's inertia (not one pybullet
#: recomputes from the shapes) and exact cylinders (not meshed ones), as the code-built bodies have.
LOAD_FLAGS = 2 | 128


def load(client: int, name: str, position_m=(0.0, 0.0, 0.0), orientation_xyzw=(0.0, 0.0, 0.0, 1.0), *,
         maximal: bool = False, compound: bool = False) -> int:
    """Load the committed URDF ``name`` into pybullet client ``client``; returns the body id.

    ``position_m`` and ``orientation_xyzw`` place the root link frame
    (metres; pybullet's quaternion order). ``maximal`` loads it as a
    maximal-coordinates rigid body (the glass); ``compound``: the root
    link has several collision shapes (bottle, glass).
    """
    from kinpractice.sim._silence import import_pybullet

    p = import_pybullet()
    extra = {"useMaximalCoordinates": True} if maximal else {}
    body = p.loadURDF(str(urdf_path(name)), basePosition=[float(v) for v in position_m],
                      baseOrientation=[float(v) for v in orientation_xyzw], flags=LOAD_FLAGS,
                      physicsClientId=client, **extra)
    # The URDF loader gives a root link of several shapes (a compound) a 1 mm margin, which widens its
    # bounding box; a compound built with createCollisionShapeArray has none. Without the margin the
    # broadphase sees the same overlaps, and the body collides as the code-built one does.
    if compound:
        p.changeDynamics(body, -1, collisionMargin=0.0, physicsClientId=client)
    return body
