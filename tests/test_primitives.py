"""Joint-space DMP: imitation, attractor, temporal scaling, integrator, vector form, batch and step."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from kinpractice.primitives import (
    DMP,
    basis_centers,
    basis_widths,
    dmp_vector_layout,
    forcing_features,
    rollout_batch,
)

# Rounding-level agreement: same discrete map evaluated in a different order
# (lfilter recursion vs state-space step); ~1e-14 observed, 1e-12 leaves margin.
ROUNDING = 1e-12


def seven_dof_demo(n=501, duration=1.5, t=None):
    """Minimum-jerk segments plus sines, at rest at both ends (radians)."""
    if t is None:
        t = np.linspace(0.0, duration, n)
    s = (t - t[0]) / (t[-1] - t[0])
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    cols = [(0.3 + 0.1 * j) * mj + 0.1 * np.sin(np.pi * (j + 1) * s) * np.sin(np.pi * s) ** 2 for j in range(7)]
    return t, np.stack(cols, axis=1)


def rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.ptp(b, axis=0).mean())


@pytest.fixture(scope="module")
def demo():
    return seven_dof_demo()


@pytest.fixture(scope="module")
def dmp(demo):
    return DMP.fit(*demo, n_basis=20)


def test_basis_layout_matches_the_autoencoder_paper():
    c = basis_centers(3, 2.0)
    assert np.allclose(c, [1.0, np.exp(-1.0), np.exp(-2.0)], rtol=0, atol=1e-15)
    h = basis_widths(3, 2.0)
    assert np.allclose(h, [1 / (c[1] - c[0]) ** 2, 1 / (c[2] - c[1]) ** 2, 1 / (c[2] - c[1]) ** 2], rtol=1e-15)
    # Normalized features sum to the phase: f(x) = x when every weight is 1.
    x = np.linspace(0, 1, 11)
    assert np.abs(forcing_features(x, basis_centers(20), basis_widths(20)).sum(axis=1) - x).max() < 1e-15


def test_fit_attributes(dmp, demo):
    t, y = demo
    assert (dmp.n_basis, dmp.dof) == (20, 7)
    assert dmp.weights.shape == (20, 7)
    assert dmp.tau == pytest.approx(1.5, abs=1e-15)
    assert np.array_equal(dmp.goal, y[-1]) and np.array_equal(dmp.y0, y[0])
    assert (dmp.alpha_z, dmp.beta_z, dmp.alpha_x) == (48.0, 12.0, 2.0)
    assert dmp.centers.shape == dmp.widths.shape == (20,)


def test_reproduction_small_and_shrinks_with_n_basis(demo):
    t, y = demo
    errors = {}
    for n in (10, 20, 40):
        traj = DMP.fit(t, y, n_basis=n).rollout(dt=t[1] - t[0])
        assert traj.y.shape == y.shape
        errors[n] = rel_rms(traj.y, y)
    # Measured 6.6e-3, 6.5e-5, 2.5e-5 of the mean joint range; bounds at ~3x.
    assert errors[20] < 2e-4
    assert errors[10] > errors[20] > errors[40]


def test_reproduction_ends_at_goal(dmp, demo):
    t, y = demo
    traj = dmp.rollout(dt=t[1] - t[0])
    # At t = tau the forcing term (x = e^-2) still acts; the demonstration is at rest
    # at g there, so the end error is the fit error: 2.3e-4 rad measured.
    assert np.abs(traj.y[-1] - dmp.goal).max() < 1e-3
    assert np.abs(traj.yd[-1]).max() < 1e-2  # rad/s; the demonstration ends at rest


@pytest.mark.parametrize("offset", [-0.7, 0.0, 0.4])
def test_converges_to_goal_from_any_start(dmp, offset):
    traj = dmp.rollout(dt=0.01, duration=10 * dmp.tau, y0=dmp.y0 + offset)
    # f ~ w x with x = e^-20 at 10 tau and |w| < 1e3: offset f/(alpha_z beta_z) < 1e-8.
    assert np.abs(traj.y[-1] - dmp.goal).max() < 1e-8


def test_changing_goal_moves_end_point(dmp):
    new_goal = dmp.goal + np.linspace(-0.3, 0.3, 7)
    traj = dmp.rollout(dt=0.01, duration=10 * dmp.tau, goal=new_goal)
    assert np.abs(traj.y[-1] - new_goal).max() < 1e-8  # as in the convergence test


def test_double_tau_same_path_half_speed(dmp):
    a = dmp.rollout(dt=0.01)
    # Same normalized step dt/tau: the discrete maps are identical, so rounding only.
    b = dmp.rollout(dt=0.02, tau=2 * dmp.tau)
    assert np.abs(a.y - b.y).max() < ROUNDING
    assert np.abs(a.yd - 2 * b.yd).max() < 1e-10  # velocities scaled by 1/tau, |yd| ~ 1 rad/s
    # Same dt: y(t) for tau against y(2t) for 2 tau differ only by the first-order-hold
    # interpolation error of the forcing term, O(dt^2): 1.4e-4 rad measured.
    c = dmp.rollout(dt=0.01, tau=2 * dmp.tau)
    assert np.abs(a.y - c.y[::2]).max() < 5e-4


def _reference_solution(dmp, t_eval):
    def rhs(t, s):
        y, z = s[: dmp.dof], s[dmp.dof:]
        f = dmp.forcing(np.exp(-dmp.alpha_x * t / dmp.tau))
        return np.concatenate([z / dmp.tau, (dmp.alpha_z * (dmp.beta_z * (dmp.goal - y) - z) + f) / dmp.tau])

    s0 = np.concatenate([dmp.y0, np.zeros(dmp.dof)])
    sol = solve_ivp(rhs, [0, t_eval[-1]], s0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval)
    return sol.y[: dmp.dof].T


def test_integrator_is_second_order_accurate(dmp):
    errors = []
    for dt in (0.01, 0.005):
        traj = dmp.rollout(dt=dt, duration=1.0)
        errors.append(np.abs(traj.y - _reference_solution(dmp, traj.t)).max())
    # Exact linear part, first-order hold on f: error O(dt^2), ratio 4 when halving dt.
    assert 3.5 < errors[0] / errors[1] < 4.5
    assert errors[0] < 5e-4  # 1.8e-4 rad measured at dt = 0.01 s


def test_accelerations_consistent_with_velocities(dmp):
    traj = dmp.rollout(dt=0.001)
    num = np.gradient(traj.yd, traj.t, axis=0, edge_order=2)
    # Central differences of yd at 1 ms: O(dt^2 |y''''|) ~ 1e-3 rad/s^2 against |ydd| ~ 10.
    assert np.abs(num - traj.ydd)[5:-5].max() < 1e-2


def test_vector_roundtrip_and_layout(dmp):
    v = dmp.to_vector()
    assert v.shape == (20 * 7 + 1 + 7,)
    layout = DMP.vector_layout(20, 7)
    assert layout == dmp_vector_layout(20, 7)
    assert np.array_equal(v[layout["weights"]][:20], dmp.weights[:, 0])  # DoF-major
    assert np.array_equal(v[layout["weights"]][20:40], dmp.weights[:, 1])
    assert v[layout["tau"]][0] == dmp.tau
    assert np.array_equal(v[layout["goal"]], dmp.goal)
    back = DMP.from_vector(v, dmp.y0, 20)
    assert np.array_equal(back.to_vector(), v)
    assert np.array_equal(back.weights, dmp.weights)
    # Not bit-for-bit: BLAS may round differently for arrays at other memory addresses.
    assert np.abs(back.rollout(0.01).y - dmp.rollout(0.01).y).max() < ROUNDING


def test_single_and_batch_rollouts_agree(dmp):
    rng = np.random.default_rng(0)
    base = dmp.to_vector()
    layout = DMP.vector_layout(20, 7)
    vectors = np.tile(base, (6, 1))
    vectors[:, layout["weights"]] += rng.normal(0, 20, (6, 140))
    vectors[3:, layout["tau"]] += rng.uniform(-0.3, 0.3, (3, 1))  # some members with their own tau
    vectors[:, layout["goal"]] += rng.normal(0, 0.1, (6, 7))
    batch = rollout_batch(vectors, y0=dmp.y0, n_basis=20, dt=0.01, duration=2.0)
    assert batch.y.shape == (6, len(batch.t), 7)
    for i in range(6):
        single = DMP.from_vector(vectors[i], dmp.y0, 20).rollout(dt=0.01, duration=2.0)
        assert np.array_equal(single.t, batch.t)
        assert np.abs(single.y - batch.y[i]).max() < ROUNDING
        assert np.abs(single.yd - batch.yd[i]).max() < ROUNDING
        assert np.abs(single.ydd - batch.ydd[i]).max() < 1e-9  # |ydd| ~ 1e2-1e3: relative 1e-12


def test_step_chain_reproduces_rollout_and_modulates_goal(dmp):
    traj = dmp.rollout(dt=0.01)
    state = dmp.initial_state()
    ys = [state.y]
    for _ in range(len(traj.t) - 1):
        state = dmp.step(state, 0.01)
        ys.append(state.y)
    assert np.abs(np.array(ys) - traj.y).max() < ROUNDING
    # On-line goal change: switch half way, end at the new goal.
    new_goal = dmp.goal - 0.2
    state = dmp.initial_state()
    for k in range(int(10 * dmp.tau / 0.01)):
        state = dmp.step(state, 0.01, goal=new_goal if k > 75 else None)
    assert np.abs(state.y - new_goal).max() < 1e-8  # as in the convergence test
    assert np.abs(dmp.velocity(state)).max() < 1e-7


def test_fit_non_uniform_time_and_given_derivatives():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.5, 501)
    t[1:-1] += rng.uniform(-0.3, 0.3, 499) * (t[1] - t[0])  # jittered time stamps
    t, y = seven_dof_demo(t=t)
    uniform_t, uniform_y = seven_dof_demo()
    traj = DMP.fit(t, y, n_basis=20).rollout(dt=uniform_t[1] - uniform_t[0])
    # Same accuracy as on the uniform grid (6.5e-5): np.gradient is second order here too.
    assert rel_rms(traj.y, uniform_y) < 2e-4
    yd = np.gradient(uniform_y, uniform_t, axis=0, edge_order=2)
    ydd = np.gradient(yd, uniform_t, axis=0, edge_order=2)
    given = DMP.fit(uniform_t, uniform_y, 20, yd=yd, ydd=ydd)
    assert np.array_equal(given.weights, DMP.fit(uniform_t, uniform_y, 20).weights)


def test_one_dof_demo_as_1d_array():
    t = np.linspace(0, 1, 101)
    y = np.sin(np.pi * t / 2) ** 2
    d = DMP.fit(t, y, n_basis=15)
    assert d.dof == 1
    traj = d.rollout(dt=0.01)
    assert traj.y.shape == (101, 1)
    assert rel_rms(traj.y[:, 0], y) < 2e-3  # one smooth DoF, 15 bases: 1.2e-4 measured
