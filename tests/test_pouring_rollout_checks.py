"""The per-step work of a pouring rollout: health checks, the joint state handed to them, the liquid lookups.

:class:`~kinpractice.tasks.pouring.task._RolloutMonitor` replaces a full
``broken_reason()`` after every physics step: the joint state comes from
``Arm.track(on_step_state=...)`` (no second read), the grasp is checked
every 50 ms. The liquid model's per-step lookups use Python floats and cached
quadrature; they must give the same bits as the numpy expressions they
replace (a last-bit change would move a particle and the whole rollout after it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kinpractice.sim import Q_HOME, Arm, World
from kinpractice.tasks.pouring import liquid as lq
from kinpractice.tasks.pouring.task import GRASP_CHECK_S, PouringScene, PouringTask, _RolloutMonitor


def test_track_hands_on_step_state_the_rows_it_records():
    with World() as world:
        arm = Arm(world, base_position_m=(0.0, 0.0, 1.0))
        t = np.linspace(0.0, 0.25, 26)
        q = Q_HOME + np.outer(t / t[-1], [0.1, -0.1, 0.05, 0.1, 0.0, 0.1, -0.1])
        seen = []

        def on_step_state(t_s, q_now, qd_now):
            seen.append((t_s, q_now.copy(), qd_now.copy()))
            return len(seen) == 40

        result = arm.track(t, q, on_step_state=on_step_state)
    # Stopped by the callback at its 40th step (60 steps were planned): exactly 40 rows recorded.
    assert result.stopped_early and len(result.t) == 40 == len(seen)
    # The callback sees the very arrays the result holds (same read, bit for bit).
    np.testing.assert_array_equal(np.array([s[0] for s in seen]), result.t)
    np.testing.assert_array_equal(np.array([s[1] for s in seen]), result.q)
    np.testing.assert_array_equal(np.array([s[2] for s in seen]), result.qd)


@pytest.fixture(scope="module")
def scene():
    task = PouringTask()
    with PouringScene(task.config, (0.5, 0.15), 0.5, seed=0, renderable=False) as sc:
        sc.settle_and_tare()
        yield sc


def test_monitor_stops_at_the_step_a_joint_state_breaks(scene):
    q, qd = scene.arm.joint_state()
    monitor = _RolloutMonitor(scene)
    assert monitor(0.0, q, qd) is False and monitor.reason is None
    fast = qd.copy()
    fast[3] = 3.01 * scene.arm.velocity_limits[3]
    assert monitor(0.0, q, fast) is True
    assert monitor.reason == scene.joint_broken_reason(q, fast)
    assert monitor.reason.startswith("exploding joint velocity: arm_left_4_joint")
    for bad_q, bad_qd in ((np.where(np.arange(7) == 2, np.nan, q), qd), (q, np.where(np.arange(7) == 0, np.inf, qd))):
        m = _RolloutMonitor(scene)
        assert m(0.0, bad_q, bad_qd) is True
        assert m.reason == "non-finite joint state (the simulation blew up)"
    # A velocity at exactly 3x the limit is allowed, as in broken_reason (strict ">").
    edge = 3.0 * scene.arm.velocity_limits
    assert _RolloutMonitor(scene)(0.0, q, edge) is False
    # One tilt sample per call, the bottle upright at home (the teacher's grasp holds it within 1 deg).
    assert len(monitor.tilt) == 2 and monitor.tilt[0] < math.radians(1.0)


def test_monitor_detects_a_dropped_bottle_within_the_grasp_check_interval(scene):
    c = scene.world.client
    every = round(GRASP_CHECK_S / scene.world.timestep_s)
    assert every == 12  # 50 ms at 240 Hz
    q, qd = scene.arm.joint_state()
    pos, orn = c.getBasePositionAndOrientation(scene.bottle_body)
    try:
        # The bottle 5 cm away from the grasp, as if it had slipped out (read state only: no stepping).
        c.resetBasePositionAndOrientation(scene.bottle_body, [pos[0] + 0.05, pos[1], pos[2]], orn)
        assert scene.broken_reason().startswith("bottle dropped: 50 mm")
        monitor = _RolloutMonitor(scene)
        flags = [monitor(0.0, q, qd) for _ in range(every)]
    finally:
        c.resetBasePositionAndOrientation(scene.bottle_body, pos, orn)
    # Seen at the 12th step, not before: at most GRASP_CHECK_S after it happened.
    assert flags == [False] * (every - 1) + [True]
    assert monitor.reason.startswith("bottle dropped: 50 mm")
    assert scene.broken_reason() is None


def _capacity_numpy(t, theta):
    """The lookup as it was written with numpy scalars (before the per-step Python-float version)."""
    theta = min(max(float(theta), 0.0), np.pi)
    step = t.thetas[1] - t.thetas[0]
    i = min(int(theta / step), len(t.thetas) - 2)
    a = (theta - t.thetas[i]) / step
    return float(((1 - a) * t.capacity[i] + a * t.capacity[i + 1]) / lq.M3_PER_L), i, a


def test_liquid_lookups_give_the_same_bits_as_the_numpy_expressions():
    shape = lq.BottleShape()
    tables = lq._tables(shape)
    rng = np.random.default_rng(3)
    thetas = np.concatenate([rng.uniform(0.0, np.pi, 2000), tables.thetas[:5], [np.pi, 0.0, -0.1, 4.0]])
    for theta in thetas:
        expected, i, a = _capacity_numpy(tables, theta)
        # Exact equality: IEEE double arithmetic is the same in numpy scalars and Python floats.
        assert lq._capacity_l(tables, theta) == expected
        assert lq._row_blend(tables, theta) == (i, a)
    r = shape.mouth_radius_m
    for theta, level in zip(rng.uniform(1.2, 2.6, 300), rng.uniform(0.0, 0.2, 300)):
        x = r * np.sin(lq._MOUTH_PHI)
        chord_dx = 2.0 * r * r * np.cos(lq._MOUTH_PHI) ** 2 * (np.pi / lq._MOUTH_QUAD)
        depth = level - (-x * np.sin(theta) + shape.mouth_z_m * np.cos(theta))
        wet = depth > 0.0
        flux = chord_dx * np.sqrt(2.0 * lq.GRAVITY_M_S2 * np.where(wet, depth, 0.0))
        q, xs, weights, speed = lq.mouth_outflow(shape, theta, level, 0.4)
        assert q == float(0.4 * flux.sum())
        np.testing.assert_array_equal(xs, x)
        if q > 0:
            np.testing.assert_array_equal(weights, flux / flux.sum())
            assert speed == q / float(chord_dx[wet].sum())
    # The cached quadrature is shared: nobody may write into it.
    with pytest.raises(ValueError):
        lq.mouth_outflow(shape, 2.0, 0.2, 0.4)[1][0] = 0.0


def test_unloading_the_renderer_stays_inside_its_own_client():
    from kinpractice.sim.camera import Camera

    task = PouringTask()
    with PouringScene(task.config, (0.5, 0.15), 0.5, seed=0) as drawn:
        camera = Camera(drawn.world, eye_m=(1.2, -0.3, 1.3), target_m=(0.5, 0.15, 0.9), width=48, height=36)
        before = np.asarray(camera.frame())
        with PouringScene(task.config, (0.5, 0.15), 0.5, seed=0, renderable=False) as hidden:
            blind = Camera(hidden.world, eye_m=(1.2, -0.3, 1.3), target_m=(0.5, 0.15, 0.9), width=48, height=36)
            # Documented: nothing is drawn in a scene built with renderable=False.
            assert not np.asarray(blind.frame()).any()
            during = np.asarray(camera.frame())
        after = np.asarray(camera.frame())
    # The other client still renders, pixel for pixel the same picture (TinyRenderer is deterministic).
    assert before.std() > 10.0
    np.testing.assert_array_equal(during, before)
    np.testing.assert_array_equal(after, before)
