"""PouringTask: teacher demonstration, DMP replay, sensors vs ground truth, determinism, bad input.

pybullet DIRECT mode. One demonstration (the cheapest corner, v = 0.3 l) is
recorded once per session and shared; the full set of eight is in
``scenarios/record_pouring_demos.py``.
"""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from kinpractice.cli import main
from kinpractice.primitives import DMP
from kinpractice.tasks.pouring.records import fit_demonstration, movement_record
from kinpractice.tasks.pouring.task import PouringTask, reward_eq7

QUERY = np.array([0.38, 0.14, 0.3])


@pytest.fixture(scope="module")
def task():
    return PouringTask()


@pytest.fixture(scope="module")
def demo(task):
    recording = task.demonstrate(QUERY, seed=0)
    dmp = fit_demonstration(recording)
    first = task.execute(dmp, QUERY, seed=0)
    return recording, dmp, first


def test_query_space_and_corners(task):
    qs = task.query_space
    assert qs.names == ("x", "y", "v") and qs.units == ("m", "m", "l")
    assert qs.low[2] == 0.3 and qs.high[2] == 1.0
    corners = task.corner_queries()
    assert corners.shape == (8, 3)
    assert {tuple(c[:2]) for c in corners} == {(x, y) for x in task.config.x_range_m for y in task.config.y_range_m}
    assert sorted(set(corners[:, 2])) == [0.3, 1.0]
    # Plain configuration only: a learner may ship the task to worker processes.
    clone = pickle.loads(pickle.dumps(task))
    assert clone.query_space == task.query_space and clone.config == task.config


def test_reward_eq7():
    # R = 5 (0.2 - |0.2 - m_g| - m_s), exact arithmetic up to float rounding.
    assert reward_eq7(0.2, 0.0) == pytest.approx(1.0)
    assert reward_eq7(0.18, 0.01) == pytest.approx(5 * (0.2 - 0.02 - 0.01))
    assert reward_eq7(0.5, 0.0) == 0.0
    assert reward_eq7(0.2, -0.003) == pytest.approx(1.0)  # negative spill (sensor noise) is not a bonus


def test_demonstration_replays_with_high_reward(task, demo):
    recording, dmp, outcome = demo
    home = task.home_joint_angles()
    assert outcome.failure is None
    # Each demonstration, fitted with N = 20 and replayed open loop, reaches R >= 0.9.
    assert outcome.reward >= 0.9
    m = outcome.measurements
    # The default sensors are noisy (kinpractice.tasks.pouring.sensors): the scale's error
    # against the particle bookkeeping has std ~0.76 g (two readings of 0.5 g noise and 1 g
    # quantization) plus what lands on the pan outside the glass: 4 ml is > 4 std.
    assert abs(m["glass_l"] - m["glass_l_true"] - m["spill_on_pan_l_true"]) < 0.004
    # The static F/T estimate: noise, 1/16 N quantization and a drifting bias give a std of
    # ~2 g over a 10-20 s rollout; 8 ml is 4 std.
    assert abs(m["poured_l"] - m["poured_l_true"]) < 0.008
    assert m["spill_l_true"] <= 0.004  # at most two stray units
    assert m["in_flight_l_true"] == 0.0
    assert abs(m["glass_l_true"] - 0.2) < 0.02
    # The movement starts and ends at home (the F/T "after" reading is at the "before" pose);
    # 0.02 rad covers the guiding's residual null-space drift at the end of the hold; the
    # start differs from home only by the position motors' sag under the bottle (~3e-5 rad).
    assert np.max(np.abs(recording.y[0] - home)) < 1e-3
    assert np.max(np.abs(dmp.goal - home)) < 0.02
    assert dmp.n_basis == 20 and dmp.dof == 7
    # The tilt really went beyond the lip (theta_lip ~ 91 deg for 0.3 l) and back upright.
    tilt = np.degrees(outcome.trajectory["tilt_rad"])
    assert tilt.max() > float(recording.info["theta_lip_deg"])
    assert tilt[-1] < 2.0


def test_teacher_demonstrations_vary_with_the_seed(task, demo):
    """Another seed is another trial: the glass stands elsewhere (3 mm std per axis), the bottle
    holds a few ml more or less and the grasp differs, and the teacher's hand trembles
    differently; the teacher aims at where the glass really is, so the movement differs."""
    from kinpractice.tasks.pouring.sensors import TrialVariation

    recording = demo[0]
    other = task.demonstrate(QUERY, seed=1)
    v0, v1 = TrialVariation.draw(task.sensor_model, 0), TrialVariation.draw(task.sensor_model, 1)
    assert v0.glass_offset_m != v1.glass_offset_m
    # At the end of the approach (2.5 s, 100 Hz) the hand is at the pour point over the glass:
    # millimetres of glass offset at ~0.5 m reach move the joints by milliradians.
    k = int(round(task.config.script.approach_s * 100))
    assert np.max(np.abs(other.y[k] - recording.y[k])) > 1e-3
    assert other.info["t_stop_s"] != recording.info["t_stop_s"] or len(other.t) != len(recording.t)


def test_sensor_errors_over_rollouts_have_the_stated_spread(task, demo):
    """Eight rollouts of one movement under eight seeds: each reading against the simulator's
    bookkeeping of the same rollout. Stated noise (kinpractice.tasks.pouring.sensors): scale
    std sqrt(2 * 0.5^2 + 1/12) = 0.76 g (tare and reading noise, 1 g steps); the F/T
    difference std sqrt(2 (0.06^2 + (1/16)^2 / 12) / 60 + 0.005^2 T) N / g, T the seconds
    between the readings (~10 s: 2.0 g). Bounds: the mean within the known biases (display lag
    0.1 g; F/T physics 0.3 g measured with ideal sensors) plus 3 std / sqrt(8); the sample std
    of 8 within 0.4x-1.7x the stated one (chi-square, 7 dof: each tail < 1 %)."""
    import math

    _, dmp, _ = demo
    scale_err, ft_err, between = [], [], []
    for seed in range(8):
        m = task.execute(dmp, QUERY, seed=seed).measurements
        scale_err.append((m["glass_l"] - m["glass_l_true"] - m["spill_on_pan_l_true"]) * 1e3)
        ft_err.append((m["poured_l"] - m["poured_l_true"]) * 1e3)
    scale_err, ft_err = np.array(scale_err), np.array(ft_err)
    sigma_scale = math.sqrt(2 * 0.5**2 + 1 / 12)
    # Between the static readings: settle, the movement, the liquid's settling (~dmp.tau + 1 s).
    t_between = dmp.tau + 1.0
    sigma_ft = math.sqrt(2 * (0.06**2 + (1 / 16) ** 2 / 12) / 60 + 0.005**2 * t_between) / 9.81 * 1e3
    assert abs(scale_err.mean()) < 0.1 + 3 * sigma_scale / math.sqrt(8)
    assert 0.4 * sigma_scale < scale_err.std(ddof=1) < 1.7 * sigma_scale
    assert abs(ft_err.mean()) < 0.3 + 3 * sigma_ft / math.sqrt(8)
    assert 0.4 * sigma_ft < ft_err.std(ddof=1) < 1.7 * sigma_ft


def test_execute_is_deterministic(task, demo):
    _, dmp, first = demo
    second = task.execute(dmp, QUERY, seed=0)
    assert second.reward == first.reward
    assert second.measurements == first.measurements
    np.testing.assert_array_equal(second.trajectory["q"], first.trajectory["q"])


def test_scene_without_renderer_has_the_same_physics(task, demo):
    """execute() builds its scene with renderable=False (faster body creation); nothing physical may change."""
    from kinpractice.tasks.pouring.particles import GLASS
    from kinpractice.tasks.pouring.task import PouringScene

    _, dmp, _ = demo
    traj = dmp.rollout(dt=task.config.dmp_dt_s, duration=dmp.tau, y0=task.home_joint_angles())
    runs = []
    for renderable in (True, False):
        with PouringScene(task.config, QUERY[:2], QUERY[2], 0, renderable=renderable) as scene:
            scene.settle_and_tare()
            result = scene.arm.track(traj.t, traj.y, traj.yd)
            scene.settle_liquid()
            pool = scene.physics.pool
            static = np.flatnonzero(pool.static)
            runs.append({
                "q": result.q, "qd": result.qd, "state": pool.state.copy(), "scale_kg": scene.scale.read_kg(),
                "positions": pool.positions(np.arange(pool.n_released)), "static": static,
                "static_state": pool.state[static], "static_speeds": pool.speeds(static),
            })
    with_renderer, without = runs
    for key in ("q", "qd", "state", "positions", "static"):
        np.testing.assert_array_equal(with_renderer[key], without[key])
    assert with_renderer["scale_kg"] == without["scale_kg"]
    # The demonstration pours ~0.2 l: about 100 particles released, most frozen in the glass.
    assert len(with_renderer["positions"]) >= 90 and len(with_renderer["static"]) >= 50
    # settle_liquid leaves frozen particles out of its rest test because they are in the
    # glass and have exactly zero velocity (static bodies are never integrated).
    assert np.all(with_renderer["static_state"] == GLASS)
    assert np.all(with_renderer["static_speeds"] == 0.0)


def test_movement_record_round_trip(task, demo, tmp_path):
    from kinpractice.knowledge import KnowledgeBase

    recording, dmp, outcome = demo
    with KnowledgeBase(tmp_path / "k.db", create=True) as kb:
        mid = kb.add(movement_record(task, QUERY, dmp, recording, outcome, seed=0))
        back = kb.get(mid)
    assert back.task == "pouring" and back.source == "demonstration"
    np.testing.assert_array_equal(back.query, QUERY)
    assert back.reward == pytest.approx(outcome.reward)
    again = DMP.from_vector(back.parameters, np.array(back.layout["y0"]), back.layout["n_basis"])
    np.testing.assert_allclose(again.rollout(0.01).y, dmp.rollout(0.01).y, atol=1e-12)
    assert back.measurements["glass_l_true"] == pytest.approx(outcome.measurements["glass_l_true"])


def test_limit_violation_is_a_failed_outcome_not_an_exception(task, demo):
    _, dmp, _ = demo
    goal = dmp.goal.copy()
    goal[3] = 1.0  # elbow joint range is [-2.36, 0] rad
    bad = DMP(dmp.weights, dmp.y0, goal, dmp.tau)
    out = task.execute(bad, QUERY)
    assert out.failed and out.reward == 0.0
    assert out.failure.startswith("joint limits") and "arm_left_4_joint" in out.failure


def test_broken_rollout_is_a_failed_outcome(task):
    class Exploding:
        dof = 7
        tau = 1.0

        def rollout(self, **kwargs):
            raise FloatingPointError("overflow in the integrator")

    out = task.execute(Exploding(), QUERY)
    assert out.failed and out.reward == 0.0 and "FloatingPointError" in out.failure


@pytest.mark.parametrize(
    "content, message",
    [
        ([[0.5, 0.15, 0.6], [0.9, 0.15, 0.6]], "x=0.9"),
        ([[0.5, 0.15, 1.3]], "capacity"),
        ({"x": 1}, "list"),
        ([[0.5, 0.15]], "entry 0"),
        (None, "not valid JSON"),
    ],
)
def test_record_bad_queries_file_exits_2_and_writes_nothing(tmp_path, capsys, content, message):
    qfile = tmp_path / "q.json"
    qfile.write_text("[[0.5, 0.15," if content is None else json.dumps(content))
    out = tmp_path / "demos.db"
    assert main(["record", "pouring", "--out", str(out), "--queries", str(qfile)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


@pytest.mark.parametrize(
    "query, message",
    [("0.5,0.15,1.5", "capacity"), ("0.5,0.40,0.6", "y=0.4"), ("0.5,0.15", "X,Y,V"), ("a,b,c", "X,Y,V")],
)
def test_render_bad_query_exits_2_and_writes_nothing(tmp_path, capsys, query, message):
    out = tmp_path / "pour.gif"
    assert main(["render", "pouring", "--query", query, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def test_render_writes_an_animated_gif(tmp_path):
    from PIL import Image

    out = tmp_path / "pour.gif"
    assert main(["render", "pouring", "--query", "0.5,0.15,0.3", "--out", str(out), "--fps", "2",
                 "--width", "320", "--height", "240"]) == 0
    with Image.open(out) as im:
        # About 9 s of pour at 2 frames per second plus the first and last frame.
        assert 12 <= im.n_frames <= 30
        assert im.size == (320, 240)
