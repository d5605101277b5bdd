"""The arm in the throw's physics: its body and controller, tracking failures, fast paths, determinism."""

import numpy as np
import pytest

from kinpractice.tasks.throwing import ThrowingTask, simulate_throw
from kinpractice.tasks.throwing._session import _CONNECTION, close_client
from kinpractice.tasks.throwing.arm_path import ARM_BASE_POSITION_M, default_spoon_chain, fk_batch, plan_joint_path
from kinpractice.tasks.throwing.task import DEMO_Q_START


@pytest.fixture(scope="module")
def demo_path():
    task = ThrowingTask()
    demo = task.demonstrate(seed=0)
    traj = demo.dmp.rollout(dt=task.scene.timestep_s)
    path = plan_joint_path(default_spoon_chain(), np.asarray(traj.t), np.asarray(traj.positions),
                           np.asarray(traj.quaternions), DEMO_Q_START, ik_rate_hz=task.ik_rate_hz)
    assert path.failure is None, path.failure
    return task, demo, path


def _throw(task, path, seed=0, **kw):
    return simulate_throw(task.scene, path.positions_m, path.quats_wxyz, [0.6, 0.0], seed=seed,
                          joint_path=(path.q, path.qd), arm_base_position_m=ARM_BASE_POSITION_M, **kw)


def test_the_arm_is_a_body_whose_joints_follow_the_controller(demo_path):
    import os

    task, _, path = demo_path
    close_client()
    rec = _throw(task, path)
    c = _CONNECTION[os.getpid()]
    arm_body, ball = c.kept
    # The world holds the arm (7 arm joints + the spoon's hinge, fixed links merged) and the ball.
    assert c.getNumBodies() == 2 and c.getNumJoints(arm_body.body_id) == 8
    # Its joints really moved by the controller: the elbow swung through most of the
    # planned 0.85 rad and, at the last step of the motion (still decelerating), is within
    # 5 mrad of the path's end (2.6 mrad measured).
    q = rec.joint_positions_rad
    assert q.shape == (rec.arm_steps, 7) and np.ptp(q[:, 3]) > 0.7
    assert np.max(np.abs(q[-1] - path.q[-1])) < 5e-3
    # The spoon is fixed to the hand: pybullet's hinge (cup link) frame is where the
    # numpy chain puts it for pybullet's current joint angles (spoon frame S, then the
    # 0.2 m handle along x_S).
    now = np.array([s[0] for s in c.getJointStates(arm_body.body_id, arm_body.joint_indices)])
    p_s, r_s = default_spoon_chain().joint_frames(now)[7][:3, 3], default_spoon_chain().joint_frames(now)[7][:3, :3]
    hinge = np.array(c.getLinkState(arm_body.body_id, arm_body.cup_link, computeForwardKinematics=1)[4])
    # The merged URDF stores the hinge pose as decimal text (~8 digits: 2e-8 m measured): 1e-6 m.
    assert np.allclose(hinge, p_s + r_s @ [task.scene.spoon.handle_length_m, 0.0, 0.0], rtol=0.0, atol=1e-6)
    # Torque saturation is reported: the flick needs the elbow's whole 17.9 N m (peak = 1),
    # and the arm lags the planned path by 1-5 cm of spoon (2.3 cm measured at 0.525 s).
    assert rec.peak_torque_fraction == pytest.approx(1.0, abs=1e-6)
    assert 0.005 < rec.tracking_error_rad < task.max_tracking_error_rad


def test_a_throw_the_arm_cannot_track_fails_with_its_reason(demo_path):
    task, demo, _ = demo_path
    from kinpractice.primitives import CartesianDMP

    # 0.8x the duration: within the joint velocity limits, but the elbow motor (17.9 N m)
    # cannot accelerate the forearm that fast (0.45 s flick: 0.11 rad behind).
    fast = CartesianDMP.from_vector(demo.dmp.to_vector(), demo.dmp.tau * 0.8)
    out = task.execute(fast, task.query_for_target([0.6, 0.0]))
    assert out.failed and out.reward == 0.0
    assert "cannot track" in out.failure and "rad" in out.failure
    assert out.measurements["tracking_error_rad"] > task.max_tracking_error_rad
    assert out.measurements["peak_torque_fraction"] == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("seed", [0, 3])
def test_numpy_flight_gives_the_landing_of_full_physics(demo_path, seed):
    task, _, path = demo_path
    fast = _throw(task, path, seed=seed)
    full = _throw(task, path, seed=seed, full_physics=True)
    assert fast.landed and full.landed
    # The fast path stops stepping pybullet once nothing can touch the ball; full physics
    # steps arm, spoon and ball to the landing. The same landing to 1 mm (the brief's bound;
    # they agree to rounding, ~1e-12 m, as the ball alone follows the same recurrence).
    assert np.linalg.norm(fast.landing_centre_m - full.landing_centre_m) < 1e-3
    assert fast.release_time_s == full.release_time_s
    assert fast.spoon_steps < full.spoon_steps  # the fast path really stepped less


def test_kept_arm_world_is_bit_identical_to_a_new_connection(demo_path):
    task, _, path = demo_path
    close_client()
    first = _throw(task, path, seed=2)
    _throw(task, path, seed=5)  # a different throw in between, then the same again
    again = _throw(task, path, seed=2)
    assert np.array_equal(first.ball_positions_m, again.ball_positions_m)
    assert np.array_equal(first.joint_positions_rad, again.joint_positions_rad)
    assert np.array_equal(first.landing_centre_m, again.landing_centre_m)
    assert first.peak_torque_fraction == again.peak_torque_fraction


def test_merged_hand_has_the_dynamics_of_the_unmerged_arm():
    import pybullet as pb

    from kinpractice.sim.kinematics import FLANGE_IN_GRIPPER
    from kinpractice.sim.urdf import GRIPPER_LINK, left_arm_urdf_path
    from kinpractice.tasks.throwing.arm_body import arm_with_spoon_urdf_path
    from kinpractice.tasks.throwing.arm_path import SPOON_IN_FLANGE
    from kinpractice.tasks.throwing.spoon import SpoonSpec, spoon_links_xml
    import tempfile
    import os

    spec = SpoonSpec()
    text = left_arm_urdf_path().read_text()
    end = text.rindex("</robot>")
    unmerged = text[:end] + spoon_links_xml(spec, GRIPPER_LINK, FLANGE_IN_GRIPPER @ SPOON_IN_FLANGE, False) + text[end:]
    fd, tmp = tempfile.mkstemp(suffix=".urdf")
    with os.fdopen(fd, "w") as f:
        f.write(unmerged)
    cid = pb.connect(pb.DIRECT)
    try:
        q = list(DEMO_Q_START) + [0.1]
        qd = [0.3, -0.2, 0.1, 0.5, -0.4, 0.2, 0.1, 0.6]
        qdd = [0.5, -0.3, 1.0, 2.0, 0.3, -0.7, 1.1, 0.4]
        out = []
        for path in (tmp, arm_with_spoon_urdf_path(spec)):
            b = pb.loadURDF(path, [0, 0, 1], useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                            physicsClientId=cid)
            revolute = [j for j in range(pb.getNumJoints(b, physicsClientId=cid))
                        if pb.getJointInfo(b, j, physicsClientId=cid)[2] == pb.JOINT_REVOLUTE]
            assert len(revolute) == 8
            out.append(np.array(pb.calculateInverseDynamics(b, q, qd, qdd, physicsClientId=cid)))
        # Same masses, centres and inertias: the joint torques of any motion agree to
        # rounding of the inertia sums (4e-12 of the largest torque measured).
        assert np.allclose(out[0], out[1], rtol=0.0, atol=1e-9 * np.abs(out[0]).max())
    finally:
        pb.disconnect(cid)
        os.unlink(tmp)


def test_a_joint_path_passing_a_limit_by_its_fitting_error_is_held_at_the_limit():
    # A joint DMP fitted to a recording that touches arm_left_2_joint's lower limit (0 rad)
    # undershoots it by its fitting error: up to JOINT_LIMIT_SLACK_RAD the arm holds the
    # limit there; farther is the joint limit failure it always was.
    from kinpractice.tasks.throwing.arm_path import JOINT_LIMIT_SLACK_RAD, joint_path
    from kinpractice.tasks.throwing.teacher import DEMO_Q_START

    chain = default_spoon_chain()
    t = np.arange(50) / 240.0
    q = np.repeat(DEMO_Q_START[None], 50, axis=0)
    q[:, 1] = 0.05 * np.cos(np.pi * t / t[-1])  # 0.05 -> -0.05 rad
    qd = np.gradient(q, t, axis=0)
    for depth, held in ((0.5 * JOINT_LIMIT_SLACK_RAD, True), (2.0 * JOINT_LIMIT_SLACK_RAD, False)):
        qs = q.copy()
        qs[:, 1] = np.maximum(q[:, 1], -depth)
        path = joint_path(chain, t, qs, qd)
        if held:
            assert path.failure is None
            assert path.q[:, 1].min() == 0.0 and np.all(path.qd[qs[:, 1] < 0, 1] == 0.0)
            # Elsewhere the path is the one given, and its tool poses are its forward kinematics.
            free = qs[:, 1] >= 0
            assert np.array_equal(path.q[free], qs[free])
            np.testing.assert_allclose(path.positions_m, fk_batch(chain, path.q)[0], rtol=0, atol=1e-12)
        else:
            assert "arm_left_2_joint below its lower position limit" in path.failure
