"""Structured search (structured-exploration paper III-B), database expansion and rollout backends on a cheap synthetic task.

``ReachTask`` is pure numpy: a planar 2-link arm (link lengths 0.5 m and 0.4 m) runs a 2-DoF joint
DMP; the query is the target point (x, z) in metres; the terminal reward falls linearly with the
distance of the final hand position from the target, like the structured-exploration paper's pouring reward (eq. 7) falls
linearly with the filling error: R = max(0, 1 - d / 0.15 m). The hand position is "measured" with
2 mm Gaussian noise drawn from the rollout seed, so seeds matter. The teacher demonstrates with
inverse kinematics and a minimum-jerk path plus a query-dependent bump; generalizing the
nonlinear inverse kinematics from a few examples leaves centimetre errors for practice to remove.
"""

import numpy as np
import pytest
from scipy.stats import qmc

from kinpractice.generalize import GPRGeneralizer, LWRGeneralizer
from kinpractice.knowledge import KnowledgeBase, Movement
from kinpractice.learn import (
    ProcessPoolBackend,
    SerialBackend,
    StructuredSearchConfig,
    design_queries,
    dmp_from_movement,
    dmp_layout,
    expand_database,
    fit_generalizer,
    mean_squared_jerk,
    make_backend,
    rollout_seed,
    structured_search,
    trajectory_costs,
)
from kinpractice.primitives import DMP
from kinpractice.tasks.base import Outcome, QuerySpace

L1, L2 = 0.5, 0.4
Y_START = np.array([0.2, 1.2])


def hand(y):
    """Forward kinematics of the planar arm, metres."""
    y = np.asarray(y, dtype=float)
    return np.stack(
        [L1 * np.cos(y[..., 0]) + L2 * np.cos(y[..., 0] + y[..., 1]),
         L1 * np.sin(y[..., 0]) + L2 * np.sin(y[..., 0] + y[..., 1])], axis=-1)


def inverse_kinematics(p):
    x, z = p
    c2 = (x * x + z * z - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = np.arccos(np.clip(c2, -1.0, 1.0))
    return np.array([np.arctan2(z, x) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2)), q2])


class ReachTask:
    name = "reach"
    query_space = QuerySpace(("x", "z"), ("m", "m"), (0.3, 0.2), (0.7, 0.6))
    reward_range_m = 0.15
    sensor_noise_m = 0.002

    def demonstrate(self, query, seed=0):
        q = np.asarray(query, dtype=float)
        dur = 0.8 + 0.5 * (q[0] - 0.3)
        t = np.linspace(0.0, dur, 101)
        s = t / dur
        mj = 10 * s**3 - 15 * s**4 + 6 * s**5
        bump = np.sin(np.pi * s)[:, None] * np.array([0.3 * q[1], -0.2])
        y = Y_START + (inverse_kinematics(q) - Y_START) * mj[:, None] + bump
        return DMP.fit(t, y, n_basis=10)

    def hand_error(self, movement, query):
        """Noise-free distance (m) of the final hand position from the target."""
        tr = movement.rollout(0.01, movement.tau)
        return float(np.linalg.norm(hand(tr.y[-1]) - np.asarray(query, dtype=float)))

    def execute(self, movement, query, seed=0):
        q = self.query_space.validate(query)
        tr = movement.rollout(0.01, movement.tau)
        measured = hand(tr.y[-1]) + np.random.default_rng(seed).normal(0.0, self.sensor_noise_m, 2)
        d = float(np.linalg.norm(measured - q))
        return Outcome(
            reward=max(0.0, 1.0 - d / self.reward_range_m),
            measurements={"distance_m": d},
            trajectory={"t": tr.t, "q": tr.y},
        )


GRID = np.array([[x, z] for x in (0.3, 0.5, 0.7) for z in (0.2, 0.4, 0.6)])
BETWEEN = np.array([[0.4, 0.3], [0.6, 0.5], [0.45, 0.55], [0.62, 0.28], [0.35, 0.45]])
TASK = ReachTask()


@pytest.fixture(scope="module")
def grid_demos():
    return [TASK.demonstrate(q) for q in GRID]


@pytest.fixture(scope="module")
def lwr(grid_demos):
    return LWRGeneralizer().fit(GRID, grid_demos)


def make_db(path, demos):
    kb = KnowledgeBase(path, create=True)
    for q, d in zip(GRID, demos):
        kb.add(Movement("reach", q, d.to_vector(), layout=dmp_layout(d), source="demonstration"))
    return kb


def test_trajectory_costs_eq6():
    y = np.array([[[0.0, 0.0], [1.0, 2.0]]])
    yd = np.array([[[1.0, 0.0], [0.0, 2.0]]])
    ref = np.zeros((2, 2))
    c = trajectory_costs(y, yd, ref, dt=0.5, kappa=2.0, gamma=[1.0, 3.0])
    # step 0: (2*0 + 1*1) * 0.5; step 1: (2*(1+4) + 3*4) * 0.5
    np.testing.assert_allclose(c, [[0.5, 11.0]])


#: GPR without its linear kernel part: the search tests need a G(q) that leaves the search work to do
#: (with it, G alone reaches R >= 0.9 at 4 of the 5 in-between queries, 0.83-0.99; without, at none: 0.75-0.86).
CONSTANT_MEAN_GPR = {"linear_part": False}


@pytest.fixture(scope="module")
def gpr(grid_demos):
    return GPRGeneralizer(**CONSTANT_MEAN_GPR).fit(GRID, grid_demos)


def test_search_reaches_threshold_in_few_executions(gpr, grid_demos):
    executions = []
    demo_jerk = max(mean_squared_jerk(d) for d in grid_demos)
    for seed in (0, 1, 2):
        for q in BETWEEN:
            assert TASK.execute(gpr.predict(q), q, seed=0).reward < 0.9  # generalization alone is not enough
            res = structured_search(TASK, gpr, q, config=StructuredSearchConfig(threshold=0.9, max_executions=60),
                                    seed=seed, backend="serial")
            assert res.acceptance == "paper"
            assert res.executions == len(res.rewards)
            assert res.accepted, f"query {q} seed {seed}: best reward {res.reward:.3f} after {res.executions}"
            assert res.reward >= 0.9
            # The paper's order: what is accepted is a step-1 or step-5 evaluation, never an exploratory rollout.
            assert res.reward == res.evaluation_rewards[-1] and res.reward == res.rewards[-1]
            # The accepted movement really is what was executed: re-running it with its seed gives its reward.
            assert TASK.execute(res.movement, q, seed=res.rollout_seed).reward == res.reward
            # As smooth as the demonstrations (the database here): squared jerk on normalized time.
            assert res.jerk == pytest.approx(mean_squared_jerk(res.movement), rel=1e-12)
            assert res.jerk <= demo_jerk and res.jerk_limit == pytest.approx(demo_jerk, rel=1e-12)
            assert res.reference_rms_rad <= 0.25
            executions.append(res.executions)
    # Measured over seeds 0-2 at these 5 queries (paper acceptance): 26.0 executions per search on
    # average, 56 at most (with a budget of 40, 14 of 15 accepted); with acceptance="any-rollout"
    # 13.4 on average, 35 at most (the structured-exploration paper reports about 10 on the real
    # pouring task). 35 leaves room while failing a search that degrades into blind exploration
    # (which exhausts the 60-execution budget).
    assert np.mean(executions) <= 35


def test_any_rollout_acceptance_accepts_exploratory_rollouts(gpr):
    q = BETWEEN[0]
    cfg = StructuredSearchConfig(threshold=0.9, max_executions=40, acceptance="any-rollout")
    res = structured_search(TASK, gpr, q, config=cfg, seed=0, backend="serial")
    assert res.accepted and res.acceptance == "any-rollout"
    # Accepted at an exploratory rollout: not the last evaluation of step 1 or 5.
    assert res.reward not in res.evaluation_rewards
    assert TASK.execute(res.movement, q, seed=res.rollout_seed).reward == res.reward
    with pytest.raises(ValueError, match="acceptance must be one of"):
        StructuredSearchConfig(acceptance="first").validate()


def test_a_jerky_movement_is_not_accepted(gpr):
    """A movement that reaches the threshold but is jerkier than the database is refused."""
    q = GRID[4]  # a demonstrated query: G(q) solves it at step 1
    ok = structured_search(TASK, gpr, q, config=StructuredSearchConfig(threshold=0.5), seed=0, backend="serial")
    assert ok.accepted and ok.executions == 1 and ok.shape_rejections == 0
    strict = StructuredSearchConfig(threshold=0.5, jerk_tolerance=0.5 * ok.jerk / ok.jerk_limit, max_executions=6)
    res = structured_search(TASK, gpr, q, config=strict, seed=0, backend="serial")
    assert res.shape_rejections >= 1
    assert not res.accepted or res.jerk <= res.jerk_limit


def test_search_improves_on_generalization(lwr):
    q = BETWEEN[1]
    start = TASK.execute(lwr.predict(q), q, seed=rollout_seed(5, 0, 0)).reward
    res = structured_search(TASK, lwr, q, config=StructuredSearchConfig(threshold=0.9), seed=5,
                            backend="serial")
    assert res.evaluation_rewards[0] == start  # step 1 executes G(q) itself
    assert start < 0.9 and res.accepted and res.reward >= 0.9
    # The movement stays near the manifold of G: its final hand error is what improved, not its shape.
    assert TASK.hand_error(res.movement, q) < TASK.hand_error(lwr.predict(q), q)


@pytest.mark.parametrize("budget, used", [(10, 10), (12, 11)])
def test_search_counts_and_stops_at_budget(lwr, budget, used):
    # R = 1 is out of reach (2 mm sensor noise), so the budget ends the search. Step 1 + epochs of
    # K = 4 rollouts + 1 evaluation: 10 = 1 + 5 + (3 + 1), the last epoch shrunk to fit; with 12 the
    # one execution left after 1 + 5 + 5 cannot hold an epoch (2 rollouts + evaluation), so 11.
    res = structured_search(TASK, lwr, BETWEEN[0], config=StructuredSearchConfig(threshold=1.0, max_executions=budget),
                            seed=0, backend="serial")
    assert not res.accepted
    assert res.executions == used == len(res.rewards)
    assert res.reward == max(res.rewards)


def test_search_rejects_bad_query_and_config(lwr):
    with pytest.raises(ValueError, match="query outside"):
        structured_search(TASK, lwr, [2.0, 0.3], backend="serial")
    with pytest.raises(ValueError, match="n_rollouts"):
        structured_search(TASK, lwr, BETWEEN[0], config=StructuredSearchConfig(n_rollouts=1), backend="serial")


def test_seeds_are_independent_of_backend_and_workers(lwr):
    cfg = StructuredSearchConfig(threshold=0.97, max_executions=16)
    serial = structured_search(TASK, lwr, BETWEEN[2], config=cfg, seed=11, backend=SerialBackend())
    with ProcessPoolBackend(max_workers=2) as pool:
        pooled = structured_search(TASK, lwr, BETWEEN[2], config=cfg, seed=11, backend=pool)
        jobs = [(lwr.predict(q), q, rollout_seed(3, 1, i)) for i, q in enumerate(BETWEEN)]
        out_pool = pool.map_execute(TASK, jobs)
    out_serial = SerialBackend().map_execute(TASK, jobs)
    # Same seeds in the jobs -> bit-identical outcomes, in job order.
    assert [o.reward for o in out_pool] == [o.reward for o in out_serial]
    assert serial.rewards == pooled.rewards
    np.testing.assert_array_equal(serial.movement.to_vector(), pooled.movement.to_vector())


def test_backend_factory():
    assert isinstance(make_backend("serial"), SerialBackend)
    with pytest.raises(ValueError, match="unknown backend"):
        make_backend("threads")
    with pytest.raises(ValueError, match="never 'fork'"):
        ProcessPoolBackend(context="fork")
    with pytest.raises(ValueError, match="seed must be an integer"):
        SerialBackend().map_execute(TASK, [(None, [0.5, 0.4], 0.5)])
    # Distinct keys give distinct seeds; the same key the same seed.
    assert rollout_seed(1, 0, 0) == rollout_seed(1, 0, 0) != rollout_seed(1, 0, 1) != rollout_seed(2, 0, 1)
    # The message for a missing ray is tested in test_backends_ray.py.


def test_design_is_uniform_and_avoids_existing_queries():
    space = TASK.query_space
    pts = design_queries(space, 16, GRID, seed=4, min_distance=0.1)
    assert pts.shape == (16, 2)
    unit = space.normalize(pts)
    assert np.all((unit >= 0) & (unit <= 1))
    d = np.linalg.norm(unit[:, None] - space.normalize(GRID)[None], axis=-1)
    assert d.min() >= 0.1
    # Sobol points fill the square: each quadrant gets 2-6 of 16 (a uniform random draw often gives 0 or 8).
    counts = np.histogram2d(unit[:, 0], unit[:, 1], bins=2, range=[[0, 1], [0, 1]])[0]
    assert counts.min() >= 2
    np.testing.assert_array_equal(pts, design_queries(space, 16, GRID, seed=4, min_distance=0.1))


def test_expansion_needs_demonstrations(tmp_path):
    kb = KnowledgeBase(tmp_path / "empty.db", create=True)
    with pytest.raises(ValueError, match="no movements of task 'reach'"):
        expand_database(TASK, kb, LWRGeneralizer(), 2, backend="serial")
    with pytest.raises(ValueError, match="no demonstrated movements"):
        fit_generalizer(LWRGeneralizer(), kb, "reach")
    kb.close()


def mean_hand_error(gen):
    return float(np.mean([TASK.hand_error(gen.predict(q), q) for q in BETWEEN]))


def test_expansion_adds_movements_and_improves_generalization(tmp_path, grid_demos):
    kb = make_db(tmp_path / "kb.db", grid_demos)
    before = mean_hand_error(GPRGeneralizer(**CONSTANT_MEAN_GPR).fit(GRID, grid_demos))
    seen = []
    # Threshold 0.95 (hand within 7.5 mm): movements accepted at 0.9 may be 15 mm off, and examples
    # that far off make GPR worse at some in-between queries rather than better.
    res = expand_database(TASK, kb, GPRGeneralizer(**CONSTANT_MEAN_GPR), 6, config=StructuredSearchConfig(threshold=0.95), seed=3,
                          backend="serial", callback=seen.append)
    assert [p.index for p in seen] == list(range(6)) and seen[-1].total == 6
    assert seen[-1].total_executions == res.total_executions == sum(h["executions"] for h in res.history)
    assert len(res.added_ids) >= 5  # measured 6 of 6 accepted (5 or 6 with seeds 1-4)
    practice = kb.movements("reach", source="practice")
    assert len(practice) == len(res.added_ids)
    for mv in practice:
        assert mv.reward >= 0.95 and mv.extra["executions"] >= 1 and "distance_m" in mv.measurements
        assert dmp_from_movement(mv).n_basis == 10
    after = mean_hand_error(fit_generalizer(GPRGeneralizer(**CONSTANT_MEAN_GPR), kb, "reach"))
    # Measured: mean hand error at the in-between queries 29.7 mm with the 9 demonstrations, 6.9 mm
    # after the practised movements (7-15 mm with seeds 1-4, ratio <= 0.49); asserted ratio < 0.6.
    assert after < 0.6 * before
    kb.close()


class Interrupt(Exception):
    pass


def _interrupted(path, demos, n_new, cfg, stop_when):
    """A database whose expansion by ``n_new`` (LWR, seed 2) was interrupted where ``stop_when(progress)``; reopened."""
    killed = make_db(path, demos)

    def die(progress):
        if stop_when(progress):
            raise Interrupt

    with pytest.raises(Interrupt):
        expand_database(TASK, killed, LWRGeneralizer(), n_new, config=cfg, seed=2, backend="serial", callback=die)
    killed.close()
    return KnowledgeBase(path)


def test_interrupted_expansion_resumes_to_the_same_database(tmp_path, grid_demos):
    cfg = StructuredSearchConfig(threshold=0.9)
    whole = make_db(tmp_path / "whole.db", grid_demos)
    expand_database(TASK, whole, LWRGeneralizer(), 4, config=cfg, seed=2, backend="serial")

    resumed_kb = _interrupted(tmp_path / "killed.db", grid_demos, 4, cfg, lambda progress: progress.index == 1)
    assert resumed_kb.get_state("expansion:reach")["next"] == 2
    res = expand_database(TASK, resumed_kb, LWRGeneralizer(), 4, config=cfg, seed=2, backend="serial")
    assert res.resumed_at == 2

    a, b = whole.movements("reach"), resumed_kb.movements("reach")
    assert len(a) == len(b) > len(GRID)
    for ma, mb in zip(a, b):
        np.testing.assert_array_equal(ma.query, mb.query)
        np.testing.assert_array_equal(ma.parameters, mb.parameters)
        assert ma.reward == mb.reward and ma.seed == mb.seed and ma.extra == mb.extra
    assert whole.get_state("expansion:reach") == resumed_kb.get_state("expansion:reach")
    with pytest.raises(ValueError, match="another run name"):
        expand_database(TASK, resumed_kb, LWRGeneralizer(), 5, config=cfg, seed=2, backend="serial")
    whole.close()
    resumed_kb.close()


def test_power_exponentiated_weights_follow_the_best_rollout():
    from kinpractice.learn.power import PoWER

    thetas, rewards = [np.array([0.0]), np.array([1.0]), np.array([2.0])], [0.90, 0.92, 0.97]
    raw = PoWER(np.zeros(1), 0.1, rng=np.random.default_rng(0))
    sharp = PoWER(np.zeros(1), 0.1, rng=np.random.default_rng(0), h=10.0)
    for th, r in zip(thetas, rewards):
        raw.tell(th, r)
        sharp.tell(th, r)
    # Raw rewards: (0.92 * 1 + 0.97 * 2) / 2.79 = 1.025, the centroid. h = 10 on the min-max
    # normalized rewards: weights e^-10, e^(-10 * 5/7), 1 -> 2 - 0.000795 ... = 1.9985.
    assert raw.mean[0] == pytest.approx((0.92 + 2 * 0.97) / sum(rewards), rel=1e-12)
    w = np.exp(-10.0 * np.array([0.0, 5.0 / 7.0, 1.0]))
    assert sharp.mean[0] == pytest.approx((w @ [2.0, 1.0, 0.0]) / w.sum(), rel=1e-12)
    assert sharp.mean[0] > 1.99
    np.testing.assert_allclose(sharp.importance_weights(), w, rtol=1e-12)
    with pytest.raises(ValueError, match="h must be"):
        PoWER(np.zeros(1), 0.1, rng=np.random.default_rng(0), h=0.0)


def test_gpr_relative_std_is_small_at_examples_and_grows_away_from_them(grid_demos, lwr):
    gpr = GPRGeneralizer().fit(GRID, grid_demos)
    at_examples = gpr.relative_std(GRID)
    assert at_examples.shape == (len(GRID),) and np.all(at_examples < 0.02)
    # Between the examples larger, outside the grid larger still; never above 1.
    between = gpr.relative_std(np.array([[0.4, 0.3], [0.6, 0.5]]))
    outside = gpr.relative_std(np.array([[1.5, 1.5]]))
    assert np.all(between > 5 * at_examples.max()) and np.all(between < outside)
    # Far away the squared exponential knows nothing, but the examples fix the linear kernel part, so
    # the posterior std stays below the prior's; without the linear part the two meet.
    assert 0.1 < outside[0] < 1.0
    far = GPRGeneralizer(**CONSTANT_MEAN_GPR).fit(GRID, grid_demos).relative_std(np.array([[1.5, 1.5]]))
    assert far[0] == pytest.approx(1.0, abs=1e-3)
    assert np.ndim(gpr.relative_std(np.array([0.4, 0.3]))) == 0
    assert lwr.relative_std(np.array([0.4, 0.3])) is None


def test_uncertainty_scaled_exploration_uses_the_gpr_std(grid_demos, lwr):
    gpr = GPRGeneralizer().fit(GRID, grid_demos)
    q = np.array([0.42, 0.47])
    cfg = StructuredSearchConfig(threshold=0.95, uncertainty_scaled=True, uncertainty_floor=0.05, max_executions=11)
    res = structured_search(TASK, gpr, q, config=cfg, seed=5, backend="serial")
    probe = qmc.Sobol(d=2, scramble=True, seed=0).random_base2(6)
    typical = np.mean(gpr.relative_std(TASK.query_space.denormalize(probe)))
    expected = float(gpr.relative_std(q)) / typical
    assert 0.05 < expected < 2.0  # inside the bounds, so the ratio itself is the scale
    assert res.exploration_scale == pytest.approx(expected, rel=1e-12)
    plain = structured_search(TASK, gpr, q, config=StructuredSearchConfig(threshold=0.95, max_executions=11), seed=5,
                              backend="serial")
    assert plain.exploration_scale == 1.0 and plain.rewards[0] == res.rewards[0]  # step 1 explores nothing
    # Near an example the floor applies; LWR has no predictive std and explores with the full noise.
    near = structured_search(TASK, gpr, GRID[4] + 1e-4, config=cfg, seed=5, backend="serial")
    assert near.exploration_scale == 0.05
    assert structured_search(TASK, lwr, q, config=cfg, seed=5, backend="serial").exploration_scale == 1.0
    with pytest.raises(ValueError, match="uncertainty_floor"):
        StructuredSearchConfig(uncertainty_floor=0.0).validate()
    with pytest.raises(ValueError, match="order"):
        StructuredSearchConfig(order="random").validate()


def test_residual_scaled_exploration_follows_the_latest_evaluation(grid_demos):
    gpr = GPRGeneralizer().fit(GRID, grid_demos)
    q = np.array([0.42, 0.47])
    cfg = StructuredSearchConfig(threshold=0.999, exploration_residual=0.03, max_executions=16)
    res = structured_search(TASK, gpr, q, config=cfg, seed=5, backend="serial")
    assert res.epochs == 3 and len(res.residual_scales) == 3
    # Each epoch's factor is (1 - R) / 0.03 of the evaluation just before it, inside [0.25, 2].
    expected = np.clip((1.0 - np.array(res.evaluation_rewards[:3])) / 0.03, 0.25, 2.0)
    np.testing.assert_allclose(res.residual_scales, expected, rtol=1e-12)
    assert len(set(res.residual_scales)) > 1
    plain = structured_search(TASK, gpr, q, config=StructuredSearchConfig(threshold=0.999, max_executions=16), seed=5,
                              backend="serial")
    assert plain.residual_scales == [] and plain.rewards[0] == res.rewards[0]
    # The first epoch's rollouts lie as far from the mean as the factor says: the same draws, scaled.
    assert plain.rewards[1:5] != res.rewards[1:5]
    with pytest.raises(ValueError, match="exploration_residual"):
        StructuredSearchConfig(exploration_residual=0.0).validate()
    with pytest.raises(ValueError, match="exploration_residual"):
        StructuredSearchConfig(exploration_residual=1.5).validate()


def test_certain_first_with_gpr_starts_where_its_std_is_smallest(tmp_path, grid_demos):
    kb = make_db(tmp_path / "kb.db", grid_demos)
    gpr = GPRGeneralizer().fit(GRID, grid_demos)
    design = design_queries(TASK.query_space, 4, GRID, seed=5)
    res = expand_database(TASK, kb, GPRGeneralizer(), 4, config=StructuredSearchConfig(threshold=0.9, order="certain-first",
                          max_executions=6), seed=5, backend="serial")
    np.testing.assert_array_equal(res.design, design)
    assert res.history[0]["index"] == int(np.argmin(gpr.relative_std(design)))
    kb.close()


def test_certain_first_practises_the_same_design_outwards_and_resumes(tmp_path, grid_demos):
    # LWR has no predictive std: the order goes by the distance to the database's queries.
    cfg = StructuredSearchConfig(threshold=0.9, order="certain-first")
    whole = make_db(tmp_path / "whole.db", grid_demos)
    res = expand_database(TASK, whole, LWRGeneralizer(), 5, config=cfg, seed=2, backend="serial")
    order = [h["index"] for h in res.history]
    assert sorted(order) == list(range(5))  # the same uniform design, another order
    design_unit = TASK.query_space.normalize(res.design)
    # Every point practised was, when its turn came, the unfinished point nearest to the database.
    known = list(TASK.query_space.normalize(GRID))
    for pos, k in enumerate(order):
        left = [j for j in range(5) if j not in order[:pos]]
        gap = {j: min(np.linalg.norm(design_unit[j] - np.array(known), axis=1)) for j in left}
        assert gap[k] == min(gap.values())
        if res.history[pos]["accepted"]:
            known.append(design_unit[k])
    assert order != sorted(order)  # measured [1, 2, 4, 3, 0] with seed 2

    resumed = _interrupted(tmp_path / "killed.db", grid_demos, 5, cfg, lambda progress: progress.done == 2)
    again = expand_database(TASK, resumed, LWRGeneralizer(), 5, config=cfg, seed=2, backend="serial")
    assert [h["index"] for h in again.history] == order
    assert whole.get_state("expansion:reach") == resumed.get_state("expansion:reach")
    with pytest.raises(ValueError, match="another run name"):
        expand_database(TASK, resumed, LWRGeneralizer(), 5, config=StructuredSearchConfig(threshold=0.9), seed=2,
                        backend="serial")
    whole.close()
    resumed.close()


def test_exponentiated_power_weights_need_fewer_executions_under_the_papers_acceptance(grid_demos):
    gpr = GPRGeneralizer().fit(GRID, grid_demos)
    queries = design_queries(TASK.query_space, 8, GRID, seed=11, min_distance=0.1)

    def cost(**over):
        cfg = StructuredSearchConfig(threshold=0.95, **over)
        res = [structured_search(TASK, gpr, q, config=cfg, seed=0, backend="serial") for q in queries]
        return np.mean([r.executions if r.accepted else cfg.max_executions for r in res]), sum(r.accepted for r in res)

    plain, sharp = cost(), cost(power_h=10.0)
    # Measured at these 8 queries (failures count the budget of 40), seeds 0-3: raw rewards 34.8, 29.5,
    # 31.6, 33.5 executions (6, 7, 3, 4 accepted); h = 10: 17.9, 18.5, 20.6, 24.0 (8, 8, 5, 8). Asserted
    # on seed 0 with room for numerical drift: at most 0.75 times the executions and no fewer accepted.
    assert sharp[0] <= 0.75 * plain[0] and sharp[1] >= plain[1]


class UnreachableTask(ReachTask):
    """Every execution scores 0: the hand never gets within a micrometre of the target."""

    reward_range_m = 1e-6


def test_search_without_any_reward_gives_up_after_the_stated_epochs(gpr):
    q = BETWEEN[0]
    cfg = StructuredSearchConfig(threshold=0.9, max_executions=40, n_rollouts=4, stop_without_reward=2)
    res = structured_search(UnreachableTask(), gpr, q, config=cfg, seed=0, backend="serial")
    assert not res.accepted
    assert res.rewards == [0.0] * 11  # step 1, then two epochs of 4 rollouts and an evaluation
    assert res.epochs == 2
    spent = structured_search(UnreachableTask(), gpr, q, config=StructuredSearchConfig(threshold=0.9, max_executions=40),
                              seed=0, backend="serial")
    assert spent.executions == 40  # without the option the whole budget goes


def test_search_with_some_reward_does_not_give_up(gpr):
    cfg = StructuredSearchConfig(threshold=0.999, max_executions=21, stop_without_reward=1)
    res = structured_search(TASK, gpr, BETWEEN[0], config=cfg, seed=0, backend="serial")
    assert max(res.rewards) > 0.0
    assert res.executions == 21


def test_power_memory_as_long_as_the_budget_is_the_search_without_one(gpr):
    base = dict(threshold=0.999, max_executions=21, power_h=10.0)
    runs = [structured_search(TASK, gpr, BETWEEN[0], config=StructuredSearchConfig(**base, power_memory=memory),
                              seed=3, backend="serial") for memory in (None, 21, 4)]
    assert runs[0].rewards == runs[1].rewards  # a window holding every execution forgets nothing
    assert runs[2].rewards[:5] == runs[0].rewards[:5]  # step 1 and the first epoch draw from the same mean
    assert runs[2].rewards != runs[0].rewards  # then a window of 4 moves the mean elsewhere
    with pytest.raises(ValueError, match="power_memory"):
        StructuredSearchConfig(power_memory=0).validate()


def test_stop_without_reward_is_validated():
    with pytest.raises(ValueError, match="stop_without_reward"):
        StructuredSearchConfig(stop_without_reward=0).validate()


@pytest.mark.parametrize("margin", [0.06, 1.0])
def test_an_epoch_close_to_the_threshold_explores_with_fewer_rollouts(grid_demos, margin):
    gpr = GPRGeneralizer().fit(GRID, grid_demos)
    epochs: list[int] = []
    cfg = StructuredSearchConfig(threshold=0.999, max_executions=30, n_rollouts_close=2, close_margin=margin)
    res = structured_search(TASK, gpr, np.array([0.42, 0.47]), config=cfg, seed=5, backend="serial",
                            callback=lambda info: epochs.append(info["executions"]))
    # Each epoch runs its rollouts plus the evaluation of step 5; the rollouts are 2 when the
    # evaluation before the epoch scored within the margin of the threshold, otherwise 4 (the
    # budget's last epoch takes what is left).
    close = np.array(res.evaluation_rewards[: len(epochs)]) >= 0.999 - margin
    used, expected = 1, []
    for c in close:
        expected.append(min(2 if c else 4, 30 - used - 1) + 1)
        used += expected[-1]
    np.testing.assert_array_equal(np.diff([1] + epochs), expected)
    assert res.executions == used and 30 - used < 3  # too few left for two rollouts and an evaluation
    if margin == 1.0:
        assert close.all()
    else:
        assert close.any() and not close.all()
    with pytest.raises(ValueError, match="n_rollouts_close"):
        StructuredSearchConfig(n_rollouts_close=1).validate()
    with pytest.raises(ValueError, match="close_margin"):
        StructuredSearchConfig(close_margin=-0.1).validate()


def test_step_5_can_evaluate_where_the_reward_model_is_most_likely_to_pass(grid_demos):
    gpr = GPRGeneralizer().fit(GRID, grid_demos)
    q = np.array([0.42, 0.47])
    base = dict(threshold=0.999, max_executions=16)
    plain = structured_search(TASK, gpr, q, config=StructuredSearchConfig(**base), seed=5, backend="serial")
    cfg = StructuredSearchConfig(**base, evaluation="reward-model")
    model = structured_search(TASK, gpr, q, config=cfg, seed=5, backend="serial")
    again = structured_search(TASK, gpr, q, config=cfg, seed=5, backend="serial")
    assert model.rewards == again.rewards  # deterministic
    # The first epoch explores with the same draws; only the evaluation of step 5 moves.
    assert model.rewards[:5] == plain.rewards[:5]
    assert model.rewards[5] != plain.rewards[5]
    with pytest.raises(ValueError, match="evaluation"):
        StructuredSearchConfig(evaluation="best").validate()
    with pytest.raises(ValueError, match="reward_noise"):
        StructuredSearchConfig(reward_noise=0.0).validate()


def test_a_reading_above_its_limit_keeps_a_movement_from_being_accepted(grid_demos):
    gpr = GPRGeneralizer().fit(GRID, grid_demos)
    q = np.array([0.42, 0.47])
    base = dict(threshold=0.9, max_executions=30)
    free = structured_search(TASK, gpr, q, config=StructuredSearchConfig(**base), seed=5, backend="serial")
    assert free.accepted and free.limit_rejections == 0
    # A bound just below what the freely accepted movement read: that movement is refused, the
    # search goes on, and whatever it accepts instead reads within the bound.
    bound = 0.999 * free.outcome.measurements["distance_m"]
    cfg = StructuredSearchConfig(**base, reading_limits={"distance_m": bound})
    held = structured_search(TASK, gpr, q, config=cfg, seed=5, backend="serial")
    assert held.limit_rejections >= 1 and held.executions > free.executions
    if held.accepted:
        assert held.outcome.measurements["distance_m"] <= bound and held.reward >= 0.9
    with pytest.raises(ValueError, match="does not read"):
        structured_search(TASK, gpr, q, config=StructuredSearchConfig(**base, reading_limits={"spill_l": 0.005}),
                          seed=5, backend="serial")
    with pytest.raises(ValueError, match="not the simulator's truth"):
        StructuredSearchConfig(reading_limits={"spill_l_true": 0.005}).validate()
    with pytest.raises(ValueError, match="finite number"):
        StructuredSearchConfig(reading_limits={"spill_l": "5 ml"}).validate()
