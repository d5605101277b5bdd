"""What the rollout's speed-ups rest on: contacts that cannot happen, lookups that give numpy's bits.

The pouring rollout drops the floor's collision pairs with the arm's links
(:func:`kinpractice.tasks.pouring.rig._never_collide_with_floor`) and
interpolates the liquid's level table with Python floats
(:func:`kinpractice.tasks.pouring.liquid._interp`), and a rollout's scene
takes the emptied client of the last one (``World(recycle=True)``); each is
only right if the statement tested here holds.
"""

from __future__ import annotations

import os

import numpy as np

from kinpractice.sim import Arm, World
from kinpractice.tasks.pouring import liquid as lq
from kinpractice.tasks.pouring.config import PouringConfig


def test_no_arm_link_can_come_near_the_floor():
    config = PouringConfig()
    rng = np.random.default_rng(0)
    with World(ground=False) as world:
        arm = Arm(world, base_position_m=config.base_position_m, visuals=False)
        c = world.client
        links = range(-1, c.getNumJoints(arm.body_id))
        lowest = np.inf
        # Random joint angles over the whole URDF box, plus its corners' worst case per joint (limits).
        samples = [rng.uniform(arm.lower, arm.upper) for _ in range(400)]
        samples += [np.where(rng.random(7) < 0.5, arm.lower, arm.upper) for _ in range(100)]
        for q in samples:
            for j, a in zip(arm.joint_indices, q):
                c.resetJointState(arm.body_id, j, float(a))
            lowest = min(lowest, min(c.getAABB(arm.body_id, link)[0][2] for link in links))
    # The shoulder is at 1.05 m and the arm reaches about 0.55 m down: the floor (z = 0) is out of reach
    # with a wide margin (the table top, 0.75 m, is the lowest thing it can touch).
    assert lowest > 0.3, f"an arm link came down to z = {lowest:.3f} m"


def test_level_interpolation_gives_numpy_interp_bits():
    tables = lq._tables(lq.BottleShape())
    rng = np.random.default_rng(1)
    for i in rng.integers(0, len(tables.thetas), 200):
        xp, fp = tables.volumes[i], tables.levels[i]
        xs = np.concatenate([rng.uniform(-1e-5, 1.05 * xp[-1], 100), xp[:10], xp[-3:], [-1.0, 1.0, np.nan]])
        for x in xs:
            expected = np.interp(x, xp, fp)
            got = lq._interp(float(x), tables.volumes_rows[i], tables.levels_rows[i])
            assert got == expected or (np.isnan(got) and np.isnan(expected))
    # Knots that repeat (a flat stretch of the table) and values on and between them.
    xp, fp = [0.0, 0.0, 1.0, 1.0, 2.0], [5.0, 6.0, 7.0, 8.0, 9.0]
    for x in (-0.5, 0.0, 0.25, 1.0, 1.5, 2.0, 3.0):
        assert lq._interp(x, xp, fp) == np.interp(x, xp, fp)


def test_a_rollout_scene_on_a_recycled_client_has_the_same_physics():
    from kinpractice.sim import world as world_module
    from kinpractice.tasks.pouring.rig import PouringScene
    from kinpractice.tasks.pouring.task import PouringTask

    task = PouringTask()
    # The first scene connects a new client, the second gets it back emptied.
    world_module._RECYCLED.pop(os.getpid(), None)
    home = task.home_joint_angles()
    t = np.linspace(0.0, 0.5, 51)
    q = home + np.outer(t / t[-1], [0.05, -0.05, 0.05, 0.1, 0.0, 0.1, -0.1])
    runs = []
    for _ in range(2):
        with PouringScene(task.config, (0.5, 0.15), 0.5, seed=1, renderable=False, sensors=task.sensor_model) as sc:
            runs.append(sc.world.recycled)
            sc.settle_and_tare()
            result = sc.arm.track(t, q)
            pose = sc.world.client.getBasePositionAndOrientation(sc.bottle_body)
            runs.append((result.q, result.qd, [*pose[0], *pose[1]], sc.scale_l(), sc.static_force_n()))
    fresh_flag, fresh, recycled_flag, recycled = runs
    assert not fresh_flag and recycled_flag
    for a, b in zip(fresh, recycled):
        np.testing.assert_array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
