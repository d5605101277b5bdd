"""Generalizers (structured-exploration paper eq. 1): GPR after Forte et al., LWR after Ude et al. 2010."""

import numpy as np
import pytest

from kinpractice.generalize import GPRGeneralizer, LWRGeneralizer
from kinpractice.primitives import DMP

N_BASIS = 8


def teacher(q, nonlinear=True, n=81):
    """A 2-DoF demonstration at query q (shape (2,)): goal, duration and shape vary smoothly with q."""
    q = np.asarray(q, dtype=float)
    dur = 0.8 + 0.4 * q[0]
    t = np.linspace(0.0, dur, n)
    s = t / dur
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    start = np.array([0.1, -0.2])
    if nonlinear:
        goal = np.array([np.sin(2.0 * q[0]) + 0.3 * q[1], 0.5 * np.cos(1.5 * q[1]) - 0.2 * q[0] ** 2])
        amp = 0.3 * q[1] ** 2
    else:
        goal = np.array([0.4 + 0.6 * q[0], -0.3 + 0.5 * q[1]])
        amp = 0.3 * q[1]
    y = start + (goal - start) * mj[:, None] + amp * np.sin(np.pi * s)[:, None] * np.array([1.0, -0.5])
    return DMP.fit(t, y, n_basis=N_BASIS)


GRID = np.array([[x, z] for x in (0.0, 0.5, 1.0) for z in (0.0, 0.5, 1.0)])


def demos(queries, nonlinear=True):
    return [teacher(q, nonlinear) for q in queries]


@pytest.fixture(scope="module")
def nonlinear_demos():
    return demos(GRID)


def vectors(dmps):
    return np.array([d.to_vector() for d in dmps])


@pytest.mark.parametrize("gen", [GPRGeneralizer(), LWRGeneralizer(bandwidth=0.1)], ids=["gpr", "lwr"])
def test_reproduces_training_movements(gen, nonlinear_demos):
    gen.fit(GRID, nonlinear_demos)
    target = vectors(nonlinear_demos)
    pred, starts = gen.predict_parameters(GRID)
    scale = np.ptp(target, axis=0).max()
    # GPR: the white-noise level is bounded at 1e-2 of the output variance and settles near its floor, so
    # training outputs come back within 1e-3 of the largest output range (measured 7.6e-4).
    # LWR with bandwidth 0.1 over a grid of spacing 0.5: a neighbour weighs exp(-25) ~ 1e-11.
    assert np.max(np.abs(pred - target)) < 1e-3 * scale
    np.testing.assert_allclose(starts, np.tile([0.1, -0.2], (len(GRID), 1)), atol=1e-6)
    one = gen.predict(GRID[4])
    assert isinstance(one, DMP) and one.n_basis == N_BASIS and one.dof == 2
    np.testing.assert_allclose(one.to_vector(), target[4], atol=1e-3 * scale)


@pytest.mark.parametrize("gen", [GPRGeneralizer(), LWRGeneralizer(bandwidth=0.5)], ids=["gpr", "lwr"])
def test_exact_between_examples_of_a_linear_teacher(gen):
    # With goals and bumps linear in q, the least-squares DMP parameters are linear in q too, so the
    # in-between movement is known exactly.
    gen.fit(GRID, demos(GRID, nonlinear=False))
    between = np.array([[0.25, 0.25], [0.75, 0.4], [0.1, 0.9]])
    truth = vectors(demos(between, nonlinear=False))
    pred, _ = gen.predict_parameters(between)
    scale = np.ptp(truth, axis=0).max()
    # LWR is locally linear, exact for a linear map but for the bias of its 1e-8 ridge on the slope
    # (measured 1e-8 of the output range). GPR's linear kernel part carries a plane exactly, the squared
    # exponential goes to its amplitude floor (measured 4e-11). Both asserted 1e-6.
    assert np.max(np.abs(pred - truth)) < 1e-6 * scale


def test_gpr_between_box_corners_follows_the_trend():
    # Examples only at the corners of the query box (the pouring task's demonstrations): a zero-mean
    # process with a length scale of the corner spacing pulls the in-between movements towards the mean
    # movement; the linear kernel part follows the examples' trend.
    corners = np.array([[x, z] for x in (0.0, 1.0) for z in (0.0, 1.0)])
    between = np.array([[0.25, 0.25], [0.75, 0.4], [0.1, 0.9]])
    demo_corners = demos(corners, nonlinear=False)
    truth = vectors(demos(between, nonlinear=False))
    scale = np.ptp(truth, axis=0).max()
    err = {lp: np.max(np.abs(GPRGeneralizer(linear_part=lp).fit(corners, demo_corners)
                             .predict_parameters(between)[0] - truth)) / scale for lp in (True, False)}
    # Measured: 1e-10 with the linear part, 0.14 of the output range without it.
    assert err[True] < 1e-6
    assert err[False] > 0.05


@pytest.mark.parametrize("gen", [GPRGeneralizer(), LWRGeneralizer()], ids=["gpr", "lwr"])
def test_smooth_between_examples(gen, nonlinear_demos):
    gen.fit(GRID, nonlinear_demos)
    s = np.linspace(0.0, 1.0, 201)
    line = np.stack([s, 0.3 + 0.4 * s], axis=1)
    pred, _ = gen.predict_parameters(line)
    scale = np.ptp(vectors(nonlinear_demos), axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    step = np.abs(np.diff(pred, axis=0)) / scale
    curv = np.abs(np.diff(pred, 2, axis=0)) / scale
    # A smooth map changes by O(h) per step h = 0.005 and has second differences O(h^2): bound the
    # largest first difference at 3% of the output range (measured < 1%) and the second at 1e-3
    # (measured ~1e-5); a jump to the nearest example would give first differences ~ 50%.
    assert step.max() < 0.03
    assert curv.max() < 1e-3


def test_gpr_interpolates_nonlinear_teacher_better_than_linear_fit(nonlinear_demos):
    between = np.array([[0.25, 0.25], [0.75, 0.75], [0.25, 0.75], [0.6, 0.3]])
    truth = vectors(demos(between))
    goals = slice(2 * N_BASIS + 1, None)
    gpr = GPRGeneralizer().fit(GRID, nonlinear_demos)
    lin = LWRGeneralizer(bandwidth=1e3).fit(GRID, nonlinear_demos)  # huge bandwidth = one global plane
    err_gpr = np.abs(gpr.predict_parameters(between)[0][:, goals] - truth[:, goals]).max()
    err_lin = np.abs(lin.predict_parameters(between)[0][:, goals] - truth[:, goals]).max()
    # Goals are smooth trigonometric functions of q: GPR (measured 0.037 rad) beats one global plane
    # (0.26 rad) by a factor of 7; asserted a factor of 4 and 0.06 rad.
    assert err_gpr < 0.25 * err_lin
    assert err_gpr < 0.06


def test_predict_reference_is_the_rollout_of_the_prediction(nonlinear_demos):
    gen = GPRGeneralizer().fit(GRID, nonlinear_demos)
    dmp, ref = gen.predict_reference([0.3, 0.7], dt=0.01)
    direct = dmp.rollout(0.01, dmp.tau)
    np.testing.assert_array_equal(ref.y, direct.y)
    assert ref.t[0] == 0.0 and abs(ref.t[-1] - dmp.tau) < 0.01 + 1e-12


def test_gpr_is_deterministic(nonlinear_demos):
    a = GPRGeneralizer(n_restarts_optimizer=2, random_state=3).fit(GRID, nonlinear_demos)
    b = GPRGeneralizer(n_restarts_optimizer=2, random_state=3).fit(GRID, nonlinear_demos)
    q = np.array([[0.2, 0.9], [0.8, 0.1]])
    np.testing.assert_array_equal(a.predict_parameters(q)[0], b.predict_parameters(q)[0])


@pytest.mark.parametrize("cls", [GPRGeneralizer, LWRGeneralizer])
def test_clear_errors(cls, nonlinear_demos):
    gen = cls()
    with pytest.raises(ValueError, match="not fitted"):
        gen.predict([0.5, 0.5])
    gen.fit(GRID, nonlinear_demos)
    with pytest.raises(ValueError, match="2 values"):
        gen.predict([0.5, 0.5, 0.5])
    with pytest.raises(ValueError, match="2 values"):
        gen.predict_parameters(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="finite"):
        gen.predict([np.nan, 0.5])
    with pytest.raises(ValueError, match="at least"):
        cls().fit(GRID[:1], nonlinear_demos[:1])
    with pytest.raises(ValueError, match="same query"):
        cls().fit(np.vstack([GRID, GRID[2]]), nonlinear_demos + [nonlinear_demos[5]])
    with pytest.raises(ValueError, match="same shape"):
        cls().fit(GRID[:3], nonlinear_demos[:2] + [DMP.fit(np.linspace(0, 1, 30), np.zeros((30, 3)), n_basis=N_BASIS)])
    with pytest.raises(ValueError, match="shape"):
        cls().fit(GRID[:3], nonlinear_demos[:4])


def test_lwr_needs_m_plus_one_examples(nonlinear_demos):
    with pytest.raises(ValueError, match="at least 3 examples"):
        LWRGeneralizer().fit(GRID[:2], nonlinear_demos[:2])
    GPRGeneralizer().fit(GRID[:2], nonlinear_demos[:2])  # two points are enough for a GP


def test_identical_duplicates_are_merged(nonlinear_demos):
    gen = LWRGeneralizer(bandwidth=0.1).fit(np.vstack([GRID, GRID[3]]), nonlinear_demos + [nonlinear_demos[3]])
    assert gen.queries_.shape == (9, 2)


def test_non_positive_predicted_duration_is_refused():
    # tau = 0.8 + 0.4 q_x for the teacher: a global plane extrapolated to q_x = -5 predicts -1.2 s.
    gen = LWRGeneralizer(bandwidth=1e3).fit(GRID, demos(GRID, nonlinear=False))
    with pytest.raises(ValueError, match="not positive"):
        gen.predict([-5.0, 0.5])


def _returning_teacher(q, goal_offset=0.0, n=81):
    """A 2-DoF movement out and back to a fixed home: its goal is home (+ goal_offset), its shape varies with q."""
    q = np.asarray(q, dtype=float)
    dur = 2.0 + 0.5 * q[0]
    t = np.linspace(0.0, dur, n)
    s = t / dur
    home = np.array([0.6, -0.9])
    bump = np.sin(np.pi * s) ** 2
    y = home + bump[:, None] * np.array([0.5 + 0.4 * np.sin(2.0 * q[0]), -0.3 + 0.2 * np.cos(2.5 * q[1])])
    y[:, 0] += goal_offset * (10 * s**3 - 15 * s**4 + 6 * s**5)
    return DMP.fit(t, y, n_basis=N_BASIS)


def test_gpr_is_not_thrown_off_by_a_nearly_constant_goal():
    # Demonstrations that all return home have goals equal to ~1e-12 rad; one practised movement whose goal
    # the search moved by 0.01 rad (its exploration) must not be read as an outlier hundreds of standard
    # deviations away. With per-dimension standardization (output_scale_floor -> 0, the old behaviour) the
    # length scale of q0 falls from 10.7 to 0.90 and the weights predicted at a new query miss the teacher's
    # by 2.1 % of their range; with the 5 % floor by 0.29 %. The bound of 1 % lies between the two.
    queries = list(GRID) + [np.array([0.25, 0.75])]
    movements = [_returning_teacher(q) for q in GRID] + [_returning_teacher(queries[-1], goal_offset=0.01)]
    gen = GPRGeneralizer().fit(np.array(queries), movements)
    q_new = np.array([0.75, 0.25])
    target = _returning_teacher(q_new).to_vector()
    pred = gen.predict(q_new).to_vector()
    n_w = N_BASIS * 2
    assert np.max(np.abs(pred[:n_w] - target[:n_w])) < 0.01 * np.ptp(target[:n_w])
    old = GPRGeneralizer(output_scale_floor=1e-12).fit(np.array(queries), movements)
    assert np.max(np.abs(old.predict(q_new).to_vector()[:n_w] - target[:n_w])) > 0.01 * np.ptp(target[:n_w])


def test_gpr_output_scale_floor_must_be_positive():
    with pytest.raises(ValueError, match="output_scale_floor"):
        GPRGeneralizer(output_scale_floor=0.0)
