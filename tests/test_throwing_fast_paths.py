"""The throw's fast paths compute what the plain ones do: kept world, numpy free flight, numpy kinematics."""

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator
from scipy.spatial.transform import Rotation

from kinpractice.tasks.throwing import SceneSpec, simulate_throw
from kinpractice.primitives.quaternion import matrices_from_wxyz, wxyz_from_matrices
from kinpractice.tasks.throwing.spoon import yxz_angles_from_matrices
from kinpractice.tasks.throwing._session import _CONNECTION, close_client
from kinpractice.tasks.throwing.arm_path import _fast_ik, default_spoon_chain, fk_batch, pchip
from test_throwing import overarm_flick

RECORD_ARRAYS = ("t_s", "ball_positions_m", "ball_velocities_m_s", "hinge_angle_rad", "tool_positions_m")


def _same_throw(a, b) -> bool:
    return (all(np.array_equal(getattr(a, k), getattr(b, k)) for k in RECORD_ARRAYS)
            and a.failure == b.failure and a.landed == b.landed and a.hit == b.hit
            and np.array_equal(a.landing_centre_m, b.landing_centre_m) and a.landing_time_s == b.landing_time_s
            and a.release_time_s == b.release_time_s and a.spoon_steps == b.spoon_steps)


def test_throws_in_a_kept_world_equal_throws_in_a_new_connection():
    scene = SceneSpec()
    pos, q = overarm_flick(scene.timestep_s)
    # The spoon held still in the start pose: the ball stays in the cup (contacts and
    # their solver impulses at the end), the throw fails, the world is kept all the same.
    still_p, still_q = np.repeat(pos[:1], 30, axis=0), np.repeat(q[:1], 30, axis=0)
    runs = [(scene, pos, q, [1.4, 0.2], 1), (scene, still_p, still_q, None, 0), (scene, pos, q, [1.4, 0.2], 0),
            (scene.rigid(), pos, q, None, 1), (scene, pos, q, [1.4, 0.2], 1), (scene, pos, q, [1.4, 0.2], 1)]
    alone = []
    for sc, p, o, basket, seed in runs:
        close_client()
        alone.append(simulate_throw(sc, p, o, basket, seed=seed))
    close_client()
    kept_before = []
    in_sequence = []
    for sc, p, o, basket, seed in runs:
        kept_before.append(next(iter(_CONNECTION.values())).kept is not None if _CONNECTION else False)
        in_sequence.append(simulate_throw(sc, p, o, basket, seed=seed))
    assert alone[1].failure is not None and "did not land" in alone[1].failure
    assert alone[0].landed and alone[2].landed and alone[3].landed
    # Bodies were reused after the failed throw, across seeds, and rebuilt for the rigid spoon.
    assert kept_before == [False, True, True, True, True, True]
    for a, b in zip(alone, in_sequence):
        assert _same_throw(a, b)


def test_free_flight_in_numpy_agrees_with_pybullet_stepping():
    scene = SceneSpec()
    pos, q = overarm_flick(scene.timestep_s)
    for seed in (0, 1):
        fast = simulate_throw(scene, pos, q, [1.4, 0.2], seed=seed)
        # With a per-step callback the throw steps pybullet to the end (and removes the spoon).
        stepped = simulate_throw(scene, pos, q, [1.4, 0.2], seed=seed, on_step=lambda *args: None)
        n = fast.spoon_steps
        assert stepped.spoon_steps == n and len(fast.t_s) == len(stepped.t_s) > n + 100
        # Up to the spoon's last step it is the same pybullet computation.
        assert np.array_equal(fast.ball_positions_m[:n], stepped.ball_positions_m[:n])
        assert fast.release_time_s == stepped.release_time_s
        # Then the same recurrence; pybullet turns g into the spinning ball's frame and back
        # (an ulp of velocity, ~4e-16 m/s, now and then; measured 2e-15 m after 150 steps):
        # 1e-12 m over ~150 steps is rounding, nothing else.
        assert np.abs(fast.ball_positions_m - stepped.ball_positions_m).max() < 1e-12
        assert np.abs(fast.landing_centre_m - stepped.landing_centre_m).max() < 1e-12
        assert fast.landing_time_s == pytest.approx(stepped.landing_time_s, abs=1e-12)
        assert fast.hit == stepped.hit


# Rotation conversions on unit-size numbers: a few dozen floating-point operations each,
# so they agree with scipy's to a few ulp; 1e-14 allows ~50 ulp.
ROUNDING = 1e-14


def test_rotation_conversions_agree_with_scipy():
    rot = Rotation.random(500, random_state=7)
    m = rot.as_matrix()
    xyzw = rot.as_quat()
    wxyz = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    wxyz = np.where(wxyz[:, :1] < 0, -wxyz, wxyz)
    assert np.abs(matrices_from_wxyz(wxyz) - m).max() < ROUNDING
    assert np.abs(matrices_from_wxyz(wxyz[3]) - m[3]).max() < ROUNDING  # one quaternion
    assert np.abs(wxyz_from_matrices(m) - wxyz).max() < ROUNDING
    # Every branch of Shepperd's method: rotations by ~pi about x, y, z (trace near -1).
    flips = Rotation.from_rotvec(np.eye(3) * 3.1).as_matrix()
    back = matrices_from_wxyz(wxyz_from_matrices(flips))
    assert np.abs(back - flips).max() < ROUNDING
    angles = np.random.default_rng(0).uniform([-3.0, -1.3, -3.0], [3.0, 1.3, 3.0], size=(500, 3))
    got = yxz_angles_from_matrices(Rotation.from_euler("YXZ", angles).as_matrix())
    assert np.abs(got - angles).max() < ROUNDING * 10  # atan2 near |b| = 1.3 loses a few more bits


def test_pchip_agrees_with_scipy():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 0.7, 169)
    for knots in (2, 3, 23):
        x = np.linspace(0.0, 0.7, knots)
        x[1:-1] += rng.uniform(-0.01, 0.01, knots - 2) if knots > 2 else 0.0
        y = rng.normal(size=(knots, 7))
        y[:, 1] = np.minimum(np.cumsum(np.abs(y[:, 1])), 1.0)  # monotone, then flat (zero slopes)
        values, slopes = pchip(x, y, t)
        ref = PchipInterpolator(x, y, axis=0)
        # Values O(1) rad and slopes O(100) rad/s from different but equivalent polynomial
        # forms: rounding of ~10 operations, relative 1e-13.
        assert np.abs(values - ref(t)).max() < 1e-13
        assert np.abs(slopes - ref(t, 1)).max() < 1e-13 * max(1.0, np.abs(ref(t, 1)).max())


def test_batched_forward_kinematics_agrees_with_the_chain():
    chain = default_spoon_chain()
    q = np.random.default_rng(1).uniform(chain.lower, chain.upper, size=(40, 7))
    p, quat = fk_batch(chain, q)
    for k in range(40):
        p_ref, q_ref = chain.fk(q[k])
        assert np.abs(p[k] - p_ref).max() < 1e-14  # metres: ~1 m arm, rounding only
        # q and -q are one orientation; |<q, q_ref>| = cos(angle / 2).
        assert abs(abs(float(np.dot(quat[k], q_ref))) - 1.0) < 1e-14


def test_start_pose_solve_is_remembered_exactly():
    chain = default_spoon_chain()
    solver = _fast_ik(chain, 0.01)
    q0 = np.array([-0.5, 0.1, -2.35, -1.4, 0.0, 0.0, 0.0])
    p, r = chain.fk(q0 + 0.05)[0], matrices_from_wxyz(chain.fk(q0 + 0.05)[1])
    plain = solver.solve(p, r, q0, iterations=300)
    first = solver.solve_cached(p, r, q0, iterations=300)
    first[0][:] = 0.0  # the caller owns what it gets
    again = solver.solve_cached(p, r, q0, iterations=300)
    assert np.array_equal(again[0], plain[0]) and again[1:] == plain[1:]
    assert plain[1] < 1e-4  # reachable pose: solved to the 0.1 mm tolerance


def test_teacher_does_not_import_the_task():
    # The task uses its teacher; the teacher takes the task as an argument and must not
    # import it back (an import cycle between the two modules).
    import ast
    import inspect

    import kinpractice.tasks.throwing.teacher as teacher

    tree = ast.parse(inspect.getsource(teacher))
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert "kinpractice.tasks.throwing.task" not in imported and "kinpractice.tasks.throwing" not in imported
