"""Teaching by hand, headless: the session loop of ``kinpractice teach`` with a scripted hand instead of the mouse."""

from __future__ import annotations

import numpy as np
import pytest

from kinpractice.teach.by_hand import GuiView, ScriptedHand, teach_by_hand

QUERY = np.array([0.5, 0.15, 0.5])
#: Where the hand moves the wrist (arm_left_7_link's centre of mass), metres: towards the glass and down.
PULL_M = np.array([0.0, -0.08, -0.03])


def _link_positions(task, joint_angles, link_name: str) -> np.ndarray:
    from kinpractice.sim import Arm, World

    with World() as world:
        arm = Arm(world, base_position_m=task.config.base_position_m)
        link = arm.link_index(link_name)
        out = []
        for q in joint_angles:
            arm.reset(q)
            out.append(world.client.getLinkState(arm.body_id, link)[0])
    return np.asarray(out)


@pytest.fixture(scope="module")
def taught(tmp_path_factory):
    """One headless session: record, drag the wrist for 1.3 s, stop, save, quit."""
    from kinpractice.knowledge import KnowledgeBase
    from kinpractice.tasks.pouring.by_hand import PouringTeachingScene
    from kinpractice.tasks.pouring.task import PouringTask

    task = PouringTask()
    db = tmp_path_factory.mktemp("teach") / "taught.db"
    hand = ScriptedHand("arm_left_7_link", lambda t: PULL_M * min(t / 0.8, 1.0), grab_s=0.2, release_s=1.6,
                        keys_at=[(0.1, "r"), (1.5, "r"), (1.6, "s"), (1.7, "q")])
    with KnowledgeBase(db, create=True) as kb:
        result = teach_by_hand(lambda: PouringTeachingScene(task, QUERY, kb, seed=0, gui=False), hand,
                               info={"input": "scripted"})
    return task, db, result


def test_the_recording_moved_where_the_hand_pulled(taught):
    task, _, result = taught
    assert result.stopped_by == "quit"
    assert len(result.takes) == 1 and len(result.saved) == 1
    rec = result.takes[0]
    # The take started at 0.1 s and the hand grabbed at 0.2 s: sample 10 is the grabbed pose.
    p = _link_positions(task, [rec.y[10], rec.y[-1]], "arm_left_7_link")
    moved = p[1] - p[0]
    # The hand is a 400 N/m spring on the wrist and holds its target for 0.5 s before the
    # stop, so the wrist is within F/K of the target: a 2 N residual (the payload model's
    # and the null-space spring's pull, damping of the last motion) is 5 mm. Measured: 1.6 mm.
    np.testing.assert_allclose(moved, PULL_M, rtol=0, atol=0.005)


def test_the_recording_is_sampled_at_100_hz(taught):
    _, _, result = taught
    rec = result.takes[0]
    assert rec.rate_hz == 100.0
    np.testing.assert_allclose(np.diff(rec.t), 0.01, rtol=0, atol=1e-12)
    # R at 0.1 s, R again at 1.5 s: 1.4 s of recording (keys are read every 25 ms, 6 steps of 1/240 s,
    # so each press is seen within one 25 ms poll of its time).
    assert abs(rec.duration_s - 1.4) <= 0.03


def test_the_take_is_stored_with_its_query_like_a_recorded_demonstration(taught):
    from kinpractice.knowledge import KnowledgeBase
    from kinpractice.primitives import DMP
    from kinpractice.tasks.pouring.task import N_BASIS, fit_demonstration

    task, db, result = taught
    rec = result.takes[0]
    with KnowledgeBase(db) as kb:
        (m,) = kb.movements("pouring", "demonstration")
    np.testing.assert_array_equal(m.query, QUERY)
    np.testing.assert_array_equal(m.trajectory["t"], rec.t)
    np.testing.assert_array_equal(m.trajectory["y"], rec.y)
    assert m.extra["teacher"]["teacher"] == "by hand" and m.extra["teacher"]["input"] == "scripted"
    # Loadable like a recorded demonstration: the stored parameters rebuild the fitted DMP.
    dmp = DMP.from_vector(m.parameters, m.layout["y0"], m.layout["n_basis"]) if "y0" in m.layout else None
    fitted = fit_demonstration(rec)
    assert m.layout["n_basis"] == N_BASIS
    np.testing.assert_array_equal(m.parameters, fitted.to_vector())
    if dmp is not None:
        np.testing.assert_allclose(dmp.to_vector(), fitted.to_vector(), rtol=0, atol=1e-12)
    # The stored reward is the replay's, as for `record pouring`; it exists and is in [0, 1].
    assert m.reward is not None and 0.0 <= m.reward <= 1.0
    # The live reward (scale and wrist after the take) was shown; no liquid was poured by this pull.
    # The readings are the sensors' (scale, wrist F/T), checked against the simulator's bookkeeping:
    # the scale within 2 ml (its noise), the wrist within 10 ml (F/T noise over 60 averaged steps).
    assert abs(rec.info["live_glass_l"] - rec.info["live_glass_l_true"]) < 0.002
    assert abs(rec.info["live_poured_l"] - rec.info["live_poured_l_true"]) < 0.010
    assert rec.info["live_glass_l_true"] == 0.0 and rec.info["live_reward"] < 0.01
    assert any(msg.startswith("R = ") for msg in result.messages)


def test_redo_rebuilds_the_scene_and_save_before_a_take_is_refused():
    from kinpractice.tasks.pouring.by_hand import PouringTeachingScene
    from kinpractice.tasks.pouring.task import PouringTask

    class NoStore:
        def add(self, movement):
            raise AssertionError("nothing may be saved")

    task = PouringTask()
    built = []

    def make():
        built.append(PouringTeachingScene(task, QUERY, NoStore(), seed=0, gui=False))
        return built[-1]

    hand = ScriptedHand("arm_left_7_link", lambda t: PULL_M, grab_s=0.0, release_s=0.1,
                        keys_at=[(0.05, "s"), (0.1, "n"), (0.15, "q")])
    result = teach_by_hand(make, hand)
    assert len(built) == 2 and result.takes == [] and result.saved == []
    assert "nothing recorded yet: R starts the recording" in result.messages
    assert built[0].world._closed and built[1].world._closed


def test_gui_view_pixel_matches_pybullet_projection():
    import pybullet

    view = GuiView(target_m=(0.5, 0.2, 0.9), distance_m=1.2, yaw_deg=30.0, pitch_deg=-25.0)
    # The target is drawn at the window's centre whatever the size.
    np.testing.assert_allclose(view.pixel(view.target_m, 800, 600), (400.0, 300.0), atol=1e-9)
    # A point 0.1 m along the camera's right axis: 90 deg vertical field of view, so at 1.2 m
    # the half-height of the view is 1.2 m, i.e. 300 px; 0.1 m is 25 px to the right.
    right = np.linalg.inv(view.view_matrix())[:3, 0]
    u, v = view.pixel(np.asarray(view.target_m) + 0.1 * right, 800, 600)
    np.testing.assert_allclose((u, v), (425.0, 300.0), atol=1e-6)
    vm = np.asarray(pybullet.computeViewMatrixFromYawPitchRoll([0.5, 0.2, 0.9], 1.2, 30.0, -25.0, 0.0, 2))
    np.testing.assert_allclose(view.view_matrix().T.ravel(), vm, atol=1e-12)


def test_scripted_hand_checks_its_arguments():
    with pytest.raises(ValueError, match="grab_s < release_s"):
        ScriptedHand("arm_left_7_link", lambda t: PULL_M, grab_s=1.0, release_s=0.5)
    with pytest.raises(ValueError, match="unknown key"):
        ScriptedHand("arm_left_7_link", lambda t: PULL_M, grab_s=0.0, release_s=0.5, keys_at=[(0.1, "x")])


def test_teach_without_a_display_says_so_and_exits_2(monkeypatch, tmp_path, capsys):
    from kinpractice.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    code = main(["teach", "pouring", "--query", "0.5,0.15,0.5", "--out", str(tmp_path / "d.db")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and "DISPLAY is not set" in err[0]
    assert not (tmp_path / "d.db").exists()


def test_throwing_take_is_thrown_and_stored_like_the_recorded_demonstration(tmp_path):
    from kinpractice.knowledge import KnowledgeBase
    from kinpractice.primitives import CartesianDMP
    from kinpractice.tasks.throwing import ThrowingTask
    from kinpractice.tasks.throwing.by_hand import ThrowingTeachingScene

    task = ThrowingTask()
    query = np.array([0.6, 0.7])
    # A quick pull of the wrist up and back: a flick the replay can throw within the joint limits
    # (with the torso leaning forward, a steeper pull spins joint 6 past its 1.76 rad/s in the
    # replay's joint path; this one throws the ball backwards, 0.65 m, which is stored as it is).
    flick = np.array([-0.12, 0.0, 0.12])
    hand = ScriptedHand("arm_left_7_link", lambda t: flick * min(t / 0.35, 1.0) ** 2, grab_s=0.2, release_s=0.6,
                        keys_at=[(0.1, "r"), (0.9, "r"), (1.0, "s"), (1.1, "q")],
                        stiffness_n_m=2000.0, damping_ns_m=80.0, max_force_n=400.0)
    with KnowledgeBase(tmp_path / "throw.db", create=True) as kb:
        scenes = []

        def make():
            scenes.append(ThrowingTeachingScene(task, query, kb, seed=0, gui=False))
            return scenes[-1]

        result = teach_by_hand(make, hand)
        (m,) = kb.movements("throwing", "demonstration")
    outcome = scenes[0].outcome
    assert not outcome.failed and len(result.saved) == 1
    rec = result.takes[0]
    np.testing.assert_allclose(np.diff(rec.t), 0.01, rtol=0, atol=1e-12)
    # Stored as `record throwing` stores its demonstration: the CDMP's 164 parameters, the landing as query.
    assert m.layout["kind"] == "cartesian_dmp" and m.parameters.shape == (164,)
    landed = np.array([outcome.measurements["landing_x"], outcome.measurements["landing_y"]])
    np.testing.assert_allclose(m.query, [np.hypot(*landed), np.arctan2(landed[1], landed[0])], rtol=0, atol=1e-12)
    assert m.extra["basket_query"] == query.tolist()
    # The stored vector throws the same throw again (the replay is deterministic for a seed).
    again = task.execute(CartesianDMP.from_vector(m.parameters, m.layout["tau"]), query, seed=0)
    assert again.measurements["landing_x"] == outcome.measurements["landing_x"]
    assert m.reward == outcome.reward
