"""The scene's URDF files: they equal what the generator writes, load in pybullet and yourdfpy,
and their bodies carry the masses, inertias, shapes and friction of the bodies the code builds.

Exact equality (not a tolerance) for the dynamics numbers: the files are
written with ``repr`` floats, so a loaded body must hold the very doubles of
the code-built one; anything else would change the tasks' bit-for-bit results.
"""

from __future__ import annotations

import numpy as np
import pytest

from kinpractice.robots import NAMES, ROBOTS_DIR, urdf_path
from kinpractice.robots.generate import LOAD_FLAGS, scene_urdfs
from kinpractice.sim._silence import import_pybullet

p = import_pybullet()


@pytest.fixture(scope="module")
def generated():
    return scene_urdfs()


@pytest.fixture
def client():
    cid = p.connect(p.DIRECT)
    yield cid
    p.disconnect(cid)


def test_committed_files_equal_the_generator_output(generated):
    assert sorted(generated) == sorted(NAMES)
    on_disk = sorted(f.stem for f in ROBOTS_DIR.glob("*.urdf"))
    assert on_disk == sorted(NAMES), "a URDF in the folder is not written by the generator, or one is missing"
    for name, text in generated.items():
        assert urdf_path(name).read_text(encoding="utf-8") == text, (
            f"{name}.urdf differs from what the code's constants give: run python scenarios/write_scene_urdfs.py")


def test_unknown_name_is_refused():
    with pytest.raises(ValueError, match="no scene URDF named 'cup'"):
        urdf_path("cup")


@pytest.mark.parametrize("name", NAMES)
def test_loads_in_pybullet_and_yourdfpy(name, client):
    import yourdfpy

    body = p.loadURDF(str(urdf_path(name)), flags=LOAD_FLAGS, physicsClientId=client)
    assert body >= 0
    robot = yourdfpy.URDF.load(str(urdf_path(name)), build_scene_graph=True, load_meshes=False)
    links = [link.name for link in robot.robot.links]
    assert len(links) == 1 + p.getNumJoints(body, physicsClientId=client)
    # Same total mass in both readers (pybullet's per link, yourdfpy's from the <inertial> elements).
    mass_pb = sum(p.getDynamicsInfo(body, j, physicsClientId=client)[0]
                  for j in range(-1, p.getNumJoints(body, physicsClientId=client)))
    mass_yd = sum(link.inertial.mass for link in robot.robot.links if link.inertial is not None)
    assert mass_pb == pytest.approx(mass_yd, rel=0, abs=1e-15)
    # Every collision element became a pybullet collision shape.
    n_collisions = sum(len(link.collisions) for link in robot.robot.links)
    n_pb = sum(len(p.getCollisionShapeData(body, j, physicsClientId=client))
               for j in range(-1, p.getNumJoints(body, physicsClientId=client)))
    assert n_pb == n_collisions


def _dynamics(body, link, client):
    info = p.getDynamicsInfo(body, link, physicsClientId=client)
    # mass, lateral friction, local inertia diagonal, restitution, rolling, spinning friction
    return (info[0], info[1], tuple(info[2]), info[5], info[6], info[7])


def _aabb(body, link, client):
    return np.array(p.getAABB(body, link, physicsClientId=client))


def _same_body(code_body, urdf_body, client, links=(-1,)):
    for link in links:
        assert _dynamics(urdf_body, link, client) == _dynamics(code_body, link, client), f"link {link}"
        np.testing.assert_array_equal(_aabb(urdf_body, link, client), _aabb(code_body, link, client))


def test_pouring_bodies_match_the_code_built_ones(client):
    from kinpractice.tasks.pouring.bottle import create_bottle
    from kinpractice.tasks.pouring.glass import GlassShape, Scale, ScaleShape, create_glass
    from kinpractice.tasks.pouring.liquid import BottleShape
    from kinpractice.tasks.pouring.scene import add_table

    code = {
        "bottle": create_bottle(client, BottleShape(), 0.4, position_m=(0.0, 0.0, 1.0), urdf=False),
        "glass": create_glass(client, GlassShape(), (0.3, 0.0, 0.8)),
        "table": add_table(client, (0.55, 0.15), (0.35, 0.45), 0.75, urdf=False),
    }
    scale = Scale(client, (0.6, 0.0, 0.75), ScaleShape(), urdf=False)
    code["scale_base"], code["scale_pan"] = scale.base, scale.pan
    loaded = {
        "bottle": create_bottle(client, BottleShape(), 0.4, position_m=(0.0, 0.0, 1.0), urdf=True),
        "glass": create_glass(client, GlassShape(), (0.3, 0.0, 0.8), urdf=True),
        "table": add_table(client, (0.55, 0.15), (0.35, 0.45), 0.75, urdf=True),
    }
    scale2 = Scale(client, (0.6, 0.0, 0.75), ScaleShape(), urdf=True)
    loaded["scale_base"], loaded["scale_pan"] = scale2.base, scale2.pan
    # The bodies overlap: only each one's own properties are compared.
    for name in code:
        _same_body(code[name], loaded[name], client)
        if name == "glass":  # a maximal-coordinates body: pybullet reports no shape data for it
            continue
        shapes_code = p.getCollisionShapeData(code[name], -1, physicsClientId=client)
        shapes_urdf = p.getCollisionShapeData(loaded[name], -1, physicsClientId=client)
        assert [s[2:] for s in shapes_urdf] == [s[2:] for s in shapes_code], name


def test_glass_shapes_match_up_to_the_readers_rounding(client):
    """URDF states a wall box's rotation as a yaw: 1-2 ulp of quaternion differ (why the task builds the glass)."""
    from kinpractice.robots.generate import _glass_shapes
    from kinpractice.tasks.pouring.bottle import compound_body
    from kinpractice.tasks.pouring.glass import GLASS_RGBA, GlassShape

    code = compound_body(client, _glass_shapes(GlassShape()), 0.2, (0, 0, 0), (1, 0, 0, 0), GLASS_RGBA)
    loaded = p.loadURDF(str(urdf_path("glass")), flags=LOAD_FLAGS, physicsClientId=client)
    a = p.getCollisionShapeData(code, -1, physicsClientId=client)
    b = p.getCollisionShapeData(loaded, -1, physicsClientId=client)
    assert len(a) == len(b) == 16
    for x, y in zip(a, b):
        assert x[2:5] == y[2:5]  # type, size, mesh: exact
        np.testing.assert_array_equal(x[5], y[5])  # position: exact
        np.testing.assert_allclose(x[6], y[6], rtol=0, atol=4.5e-16)  # quaternion: 2 ulp of 0.5..1


def test_throwing_bodies_match_the_code_built_spoon_and_ball(client):
    from kinpractice.tasks.throwing.scene import SceneSpec
    from kinpractice.tasks.throwing.spoon import CUP_LINK, HANDLE_LINK, Spoon

    from kinpractice.sim._silence import import_pybullet
    from pybullet_utils import bullet_client

    sc = SceneSpec()
    bc = bullet_client.BulletClient(connection_mode=import_pybullet().DIRECT)
    try:
        spoon = Spoon(bc, sc.spoon, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0), sc.timestep_s)
        loaded = bc.loadURDF(str(urdf_path("spoon")), flags=LOAD_FLAGS)
        for code_link, urdf_link in ((HANDLE_LINK, -1), (CUP_LINK, 0)):
            a = bc.getDynamicsInfo(spoon.body_id, code_link)
            b = bc.getDynamicsInfo(loaded, urdf_link)
            assert (a[0], tuple(a[2]), a[1]) == (b[0], tuple(b[2]), b[1]), f"spoon link {code_link}"
            np.testing.assert_array_equal(a[3], b[3])  # inertial frame position in the link frame
        info = bc.getJointInfo(loaded, 0)
        assert info[2] == bc.JOINT_REVOLUTE and tuple(info[13]) == (0.0, 1.0, 0.0)
        # Hinge position in the handle's centre-of-mass frame (pybullet's convention), as in the code's spoon.
        assert tuple(info[14]) == tuple(bc.getJointInfo(spoon.body_id, CUP_LINK)[14])
        assert tuple(info[14]) == (0.5 * sc.spoon.handle_length_m, 0.0, 0.0)
        ball = bc.loadURDF(str(urdf_path("ball")), flags=LOAD_FLAGS)
        info = bc.getDynamicsInfo(ball, -1)
        assert info[0] == sc.ball_mass_kg and info[1] == sc.ball_friction
        # A solid sphere: I = 2/5 m r^2 (pybullet's rule; float rounding only).
        assert info[2] == pytest.approx([0.4 * sc.ball_mass_kg * sc.ball_radius_m**2] * 3, rel=1e-12)
        assert bc.getCollisionShapeData(ball, -1)[0][3][0] == sc.ball_radius_m
    finally:
        bc.disconnect()


def test_the_pouring_scene_is_built_from_the_files():
    from kinpractice.tasks.pouring.task import PouringScene, PouringTask

    task = PouringTask()
    with PouringScene(task.config, (0.5, 0.15), 0.5, seed=0, renderable=False) as scene:
        cid = scene.world.client_id
        names = {p.getBodyInfo(b, physicsClientId=cid)[1].decode() for b in range(p.getNumBodies(physicsClientId=cid))}
        assert {"kinpractice_bottle", "kinpractice_scale_base", "kinpractice_scale_pan", "kinpractice_table"} <= names
        # The glass stays code-built (see create_glass): a pybullet-made body has no URDF robot name.
        assert "kinpractice_glass" not in names
        assert p.getBodyInfo(scene.bottle_body, physicsClientId=cid)[1] == b"kinpractice_bottle"
