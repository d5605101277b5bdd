"""Throwing task: ball flight, determinism, spoon flex, rewards, failures, bad queries (pybullet DIRECT)."""

import numpy as np
import pytest

from kinpractice.primitives.quaternion import qmul, quaternion_from_rotvec
from kinpractice.tasks.throwing import (
    SceneSpec,
    SignedGrade,
    SpoonSpec,
    ThrowingTask,
    bracketing_proposal,
    exact_reward,
    grade,
    landing_errors,
    reward_for,
    signed_error_estimate,
    signed_grade,
    simulate_throw,
    unsigned_reward,
)
from kinpractice.tasks.throwing._session import close_client
from kinpractice.tasks.throwing.rewards import EXACT_SCALE_M
from kinpractice.tasks.throwing.flight import projectile_floor_landing


def overarm_flick(dt, duration_s=0.8, pitch_from=-0.2, pitch_to=1.4, radius_m=0.55, hold_s=0.3):
    """A catapult-like tool path without the arm: the spoon swings over a pivot at 1.35 m."""
    n = int(round(duration_s / dt)) + 1
    s = np.linspace(0.0, 1.0, n)
    th = pitch_from + (pitch_to - pitch_from) * (10 * s**3 - 15 * s**4 + 6 * s**5)
    th = np.concatenate([th, np.full(int(hold_s / dt), pitch_to)])
    handle = np.stack([-np.cos(th), np.zeros_like(th), np.sin(th)], axis=1)
    pos = np.array([0.0, 0.2, 1.35]) + radius_m * handle
    # Spoon frame: handle (+x_S) along ``handle``, cup opening (+z_S) along the swing direction.
    q = qmul(quaternion_from_rotvec(np.array([0.0, 1.0, 0.0]) * th[:, None]), np.array([0.0, 0.0, 0.0, 1.0]))
    return pos, q


@pytest.fixture(scope="module")
def flick_records():
    scene = SceneSpec()
    pos, q = overarm_flick(scene.timestep_s)
    return simulate_throw(scene, pos, q), simulate_throw(scene.rigid(), pos, q)


def test_flight_agrees_with_drag_free_projectile(flick_records):
    rec = flick_records[0]
    assert rec.landed and rec.released, rec.failure
    pred, flight_s = projectile_floor_landing(rec.release_position_m, rec.release_velocity_m_s, 0.02)
    # The flight is long enough to matter (> 0.5 s, > 1 m) ...
    assert flight_s > 0.5 and abs(rec.landing_centre_m[0] - rec.release_position_m[0]) > 1.0
    # ... and drag-free: the only difference is semi-implicit Euler's g*dt*t/2 offset
    # (1.6 cm vertically after 0.8 s at 1/240 s, about 6 mm along the floor): 1 cm bound.
    assert np.linalg.norm(pred[:2] - rec.landing_centre_m[:2]) < 0.01
    assert abs((rec.landing_time_s - rec.release_time_s) - flight_s) < 2 * SceneSpec().timestep_s


def test_spoon_flex_matters(flick_records):
    elastic, rigid = flick_records
    assert elastic.landed and rigid.landed
    # The same hand motion: the elastic cup whips and adds speed. Measured 6.1 cm farther
    # (1.433 m vs 1.372 m); 3 cm leaves room for solver-setting changes (3 mm seen).
    assert elastic.landing_centre_m[0] - rigid.landing_centre_m[0] > 0.03
    assert np.ptp(elastic.hinge_angle_rad) > 0.1  # the hinge really flexes (rad)
    assert np.all(rigid.hinge_angle_rad == 0.0)
    assert np.linalg.norm(elastic.release_velocity_m_s) > np.linalg.norm(rigid.release_velocity_m_s)


def test_reused_connection_gives_the_throw_of_a_new_connection(flick_records):
    # The session empties its connection by removing bodies and keeps the collision
    # shapes; a picture throw (visual shapes) forces a full reset of the next world; a
    # throw like the last one (``again``) resets the spoon and ball that one left.
    # None of it may leak into a throw: bit-identical to a brand-new connection.
    scene = SceneSpec()
    pos, q = overarm_flick(scene.timestep_s)
    close_client()
    first = simulate_throw(scene, pos, q, [1.4, 0.2], seed=2)
    simulate_throw(scene.rigid(), pos, q, seed=1)
    simulate_throw(scene, pos, q, [1.4, 0.2], seed=0, with_surface_bodies=True)
    after_picture = simulate_throw(scene, pos, q, [1.4, 0.2], seed=2)
    again = simulate_throw(scene, pos, q, [1.4, 0.2], seed=2)
    for rec in (after_picture, again):
        assert np.array_equal(rec.ball_positions_m, first.ball_positions_m)
        assert np.array_equal(rec.ball_velocities_m_s, first.ball_velocities_m_s)
        assert np.array_equal(rec.landing_centre_m, first.landing_centre_m) and rec.hit == first.hit
    # 0.25 s settling at 1/240 s; the spoon leaves the world after the release, before the landing.
    assert first.settle_steps == 60 and first.release_time_s / scene.timestep_s < first.spoon_steps < len(first.t_s)
    # After the spoon is gone the velocity is read off the positions (x_i = x_{i-1} + v_i dt):
    # the free flight gains exactly g dt per step. Positions of ~1 m carry ~2e-16 m of rounding,
    # divided by dt that is ~1e-13 m/s per velocity: 1e-10 m/s bounds it with room.
    v = first.ball_velocities_m_s[first.spoon_steps:]
    assert np.allclose(np.diff(v[:, 2]), -9.81 * scene.timestep_s, rtol=0.0, atol=1e-10)
    assert np.allclose(np.diff(v[:, :2], axis=0), 0.0, rtol=0.0, atol=1e-10)


def test_hinge_timestep_check_rejects_a_stiff_spring():
    with pytest.raises(ValueError, match="too stiff"):
        SpoonSpec(stiffness_nm_per_rad=200.0).check_timestep(1.0 / 240.0)
    SpoonSpec().check_timestep(1.0 / 240.0)  # the default: sqrt(k/I) dt = 0.23


@pytest.fixture(scope="module")
def task_and_demo():
    task = ThrowingTask()
    return task, task.demonstrate(seed=0)


def test_demo_replay_lands_at_a_definite_spot_and_is_deterministic(task_and_demo):
    task, demo = task_and_demo
    assert demo.dmp.to_vector().shape == (164,)
    query = task.query_for_target([0.3, 0.3])
    a = task.execute(demo.dmp, query, seed=3)
    b = task.execute(demo.dmp, query, seed=3)
    close_client()  # a brand-new pybullet connection gives the same throw
    c = task.execute(demo.dmp, query, seed=3)
    assert a.failure is None, a.failure
    for key in ("landing_x", "landing_y", "release_t"):
        assert a.measurements[key] == b.measurements[key] == c.measurements[key]
    # A real throw: released from the spoon, in front of the torso, landing on the floor.
    assert a.measurements["landing_x"] > 0.0 and a.measurements["flight_time_s"] > 0.3
    # The exact reward is computed from the measured landing errors (eq. in rewards.py), to round-off.
    assert a.reward == pytest.approx(
        np.exp(-np.hypot(a.measurements["downrange_error_m"], a.measurements["lateral_error_m"]) / EXACT_SCALE_M), abs=1e-12
    )
    v = task.execute_vector(demo.dmp.to_vector(), query, seed=3)
    assert abs(v.measurements["landing_x"] - a.measurements["landing_x"]) < 1e-9
    # The arm's throw is a free flight too: the landing follows from the release state
    # (same 1 cm bound as the standalone test: integrator offset g*dt*t/2 only).
    m = a.measurements
    pred, _ = projectile_floor_landing([m["release_x"], m["release_y"], m["release_z"]],
                                       [m["release_vx"], m["release_vy"], m["release_vz"]], 0.02)
    assert np.hypot(pred[0] - m["landing_x"], pred[1] - m["landing_y"]) < 0.01


def test_basket_at_the_landing_spot_is_a_hit(task_and_demo):
    task, demo = task_and_demo
    first = task.execute(demo.dmp, [0.95, 1.25], seed=0)  # basket far away: lands on the floor
    # The touch is bisected to dt / 8 / 2^20 = 5e-10 s; at the ball's ~3-4 m/s vertical speed
    # that is a few nanometres of height (1.5e-9 m measured): 5e-9 m.
    assert first.measurements["hit"] == 0.0 and first.measurements["landing_z"] == pytest.approx(0.0, abs=5e-9)
    spot = [first.measurements["landing_x"], first.measurements["landing_y"]]
    out = task.execute(demo.dmp, task.query_for_target(spot), seed=0, reward="unsigned")
    m = out.measurements
    assert m["hit"] == 1.0 and out.reward == 1.0  # grade 4: in the basket
    # It lands on the basket bottom (1 cm thick), inside the 15 cm radius.
    assert m["landing_z"] == pytest.approx(0.01, abs=1e-6) and m["error_m"] < 0.15
    # The same throw (the basket only ends the flight earlier).
    assert m["release_t"] == first.measurements["release_t"]


def test_demonstration_is_guided_and_fitted_in_task_space(task_and_demo):
    task, demo = task_and_demo
    rec = demo.recording
    # The arm really moved under the teacher's hand: the elbow swung by most of the
    # scripted 0.85 rad (the compliant arm lags the hand a little).
    assert np.ptp(rec.y[:, 3]) > 0.7
    # The CDMP reproduces the recorded spoon path (25 basis functions; 5 mm covers the
    # fit error of the fast part of the flick, measured 0.4 mm).
    traj = demo.dmp.rollout(dt=task.scene.timestep_s)
    n = min(len(traj.t), len(demo.t_s))
    assert np.max(np.abs(traj.positions[:n] - demo.positions_m[:n])) < 0.005


def test_throw_beyond_joint_limits_fails_without_executing(task_and_demo):
    task, demo = task_and_demo
    from kinpractice.primitives import CartesianDMP

    fast = CartesianDMP.from_vector(demo.dmp.to_vector(), demo.dmp.tau * 0.3)  # 3.3x faster
    out = task.execute(fast, task.query_for_target([0.3, 0.3]), reward="unsigned")
    assert out.failed and out.reward == 0.0
    assert "joint limits exceeded" in out.failure and "velocity" in out.failure
    assert "landing_x" not in out.measurements and out.trajectory == {}  # nothing was simulated


def test_bad_queries_raise_clear_errors():
    import pickle

    task = pickle.loads(pickle.dumps(ThrowingTask()))  # plain configuration: picklable for worker processes
    with pytest.raises(ValueError, match="finite"):
        task.target_xy([np.nan, 0.5])
    with pytest.raises(ValueError, match="distance=5 m not in"):
        task.target_xy([5.0, 0.5])
    with pytest.raises(ValueError, match="2 values"):
        task.target_xy([0.5])
    with pytest.raises(ValueError, match="reward must be one of"):
        task.execute(None, [0.5, 0.5], reward="bogus")


def test_reward_systems_on_hand_made_errors():
    assert landing_errors([1.2, 0.1], [1.0, 0.0]) == pytest.approx((0.2, 0.1))
    # Target straight to the left: too far left is "long", the robot's front is "right".
    assert landing_errors([0.1, 1.5], [0.0, 1.0]) == pytest.approx((0.5, -0.1))
    assert exact_reward(0.0, 0.0) == 1.0
    assert exact_reward(0.3, 0.4) == pytest.approx(np.exp(-1.0))
    assert exact_reward(-0.3, 0.4) == exact_reward(0.3, -0.4)
    assert grade(0.05, 0.0, hit=True) == 4
    assert [grade(e, 0.0, False) for e in (0.1, 0.25, 0.4, 0.5)] == [3, 2, 1, 0]
    assert unsigned_reward(-0.25, 0.0, False) == unsigned_reward(0.25, 0.0, False) == 0.5
    sg = signed_grade(-0.2, 0.16, False, basket_radius_m=0.15)
    assert sg == SignedGrade(grade=2, downrange_direction=-1, lateral_direction=1)
    assert signed_grade(0.1, -0.1, False, 0.15).downrange_direction == 0
    assert reward_for("signed", -0.2, 0.16, False, 0.15) == sg.power_reward == 0.5
    assert signed_error_estimate(SignedGrade(3, 1, 0), 1.5) == pytest.approx([0.1, 0.0])
    # Regula falsi between a short (-0.25 m estimate) and a long (+0.1 m) throw: 0.25 / 0.35 of the way.
    theta = bracketing_proposal([[0.0], [1.0], [4.0]], [SignedGrade(2, -1, 0), SignedGrade(3, 1, 0),
                                                        SignedGrade(0, -1, 0)])
    assert theta == pytest.approx([0.25 / 0.35])
    assert bracketing_proposal([[0.0]], [SignedGrade(2, -1, 0)]) is None


def test_cli_record_and_render_throwing(tmp_path):
    from kinpractice.cli import main
    from kinpractice.knowledge import KnowledgeBase

    db = tmp_path / "throw.db"
    queries = tmp_path / "q.json"
    # Where the teacher's unaimed flick lands (about 1.12 m, 0.25 rad): the aim ends at once.
    queries.write_text("[[1.12, 0.25]]")
    assert main(["record", "throwing", "--out", str(db), "--queries", str(queries), "--no-progress"]) == 0
    movements = KnowledgeBase(db).movements("throwing")
    # One aimed demonstration: a 7-DoF joint DMP with 25 basis functions (the structured-exploration
    # pipeline's movement), whose stored throw is the aimed one: within the teacher's 5 cm of the basket.
    assert len(movements) == 1 and movements[0].source == "demonstration"
    mv = movements[0]
    assert mv.layout["kind"] == "dmp" and mv.layout["dof"] == 7 and mv.layout["n_basis"] == 25
    assert mv.measurements["error_m"] == pytest.approx(mv.extra["teacher"]["aim_miss_m"], abs=1e-12)
    assert mv.measurements["error_m"] <= 0.05
    gif = tmp_path / "throw.gif"
    assert main(["render", "throwing", "--out", str(gif)]) == 0
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames > 10  # 20 frames per second over a throw of more than a second
    assert main(["render", "throwing", "--out", str(tmp_path / "throw.png")]) == 2
