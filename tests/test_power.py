"""PoWER (Kober & Peters): update rule, importance sampling, reward checks, a problem with known optimum."""

import numpy as np
import pytest

from kinpractice.learn.power import PoWER

TARGET = np.array([1.0, -0.5, 0.3])


def gaussian_reward(theta):
    """Unnormalized Gaussian, maximum 1 at TARGET, width 0.5 per dimension."""
    return float(np.exp(-np.sum((np.asarray(theta) - TARGET) ** 2) / (2 * 0.5**2)))


def test_update_is_reward_weighted_average_of_best_rollouts():
    p = PoWER(np.zeros(2), 0.1, n_best=2, rng=np.random.default_rng(0))
    p.tell([1.0, 0.0], 0.5)
    p.tell([0.0, 1.0], 1.5)
    p.tell([5.0, 5.0], 0.1)  # not among the best 2: must not move the mean
    # mean = (0.5*[1,0] + 1.5*[0,1]) / 2 exactly (sums of a few floats: 1e-12)
    np.testing.assert_allclose(p.mean, [0.25, 0.75], atol=1e-12)
    theta, reward = p.best
    np.testing.assert_array_equal(theta, [0.0, 1.0])
    assert reward == 1.5
    thetas, rewards = p.kept
    assert thetas.shape == (2, 2) and rewards.tolist() == [1.5, 0.5]


def test_memory_forgets_old_rollouts_and_keeps_the_best_of_the_window():
    p = PoWER(np.zeros(2), 0.1, n_best=2, rng=np.random.default_rng(0), memory=3)
    p.tell([1.0, 0.0], 0.9)  # a lucky early draw
    p.tell([0.0, 1.0], 0.3)
    p.tell([2.0, 2.0], 0.1)
    # Window: all three; kept: the best two. (0.9 [1,0] + 0.3 [0,1]) / 1.2 exactly.
    np.testing.assert_allclose(p.mean, [0.75, 0.25], atol=1e-12)
    p.tell([4.0, 0.0], 0.1)  # the 0.9 draw leaves the window
    thetas, rewards = p.kept
    assert rewards.tolist() == [0.3, 0.1] and thetas[1].tolist() == [2.0, 2.0]  # equal rewards: the earlier first
    np.testing.assert_allclose(p.mean, (0.3 * np.array([0.0, 1.0]) + 0.1 * np.array([2.0, 2.0])) / 0.4, atol=1e-12)
    assert p.best[1] == 0.3
    # Without a memory the lucky draw stays kept for good.
    q = PoWER(np.zeros(2), 0.1, n_best=2, rng=np.random.default_rng(0))
    for theta, r in (([1.0, 0.0], 0.9), ([0.0, 1.0], 0.3), ([2.0, 2.0], 0.1), ([4.0, 0.0], 0.1)):
        q.tell(theta, r)
    assert q.kept[1].tolist() == [0.9, 0.3]
    for bad in (0, -1, 2.5):
        with pytest.raises(ValueError, match="memory"):
            PoWER(np.zeros(2), 0.1, rng=np.random.default_rng(0), memory=bad)


def test_zero_rewards_leave_mean_unchanged_and_negative_rewards_rejected():
    p = PoWER([0.2, 0.3], [0.1, 0.2], rng=np.random.default_rng(1))
    p.tell([1.0, 1.0], 0.0)
    np.testing.assert_array_equal(p.mean, [0.2, 0.3])
    with pytest.raises(ValueError, match="non-negative"):
        p.tell([1.0, 1.0], -0.1)
    with pytest.raises(ValueError, match="non-negative"):
        p.tell([1.0, 1.0], float("nan"))
    with pytest.raises(ValueError, match="shape"):
        p.tell([1.0, 1.0, 1.0], 0.5)


def test_constructor_checks():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="sigma"):
        PoWER(np.zeros(3), [0.1, 0.2], rng=rng)
    with pytest.raises(ValueError, match="Generator"):
        PoWER(np.zeros(3), 0.1)
    with pytest.raises(ValueError, match="n_best"):
        PoWER(np.zeros(3), 0.1, n_best=0, rng=rng)
    with pytest.raises(ValueError, match="decay"):
        PoWER(np.zeros(3), 0.1, rng=rng, decay=1.5)


def test_per_dimension_sigma_and_decay():
    p = PoWER(np.zeros(2), [1.0, 0.0], rng=np.random.default_rng(3), decay=0.5)
    samples = np.array([p.ask() for _ in range(200)])
    assert np.all(samples[:, 1] == 0.0)  # zero std: that dimension is never explored
    # 200 standard-normal draws: sample std within 0.15 of 1 (about 3 standard errors of 0.05)
    assert abs(samples[:, 0].std() - 1.0) < 0.15
    p.tell([0.1, 0.0], 1.0)
    np.testing.assert_allclose(p.sigma, [0.5, 0.0])


def test_same_seed_same_run():
    def run(seed):
        p = PoWER(np.zeros(3), 0.3, rng=np.random.default_rng(seed))
        for _ in range(30):
            th = p.ask()
            p.tell(th, gaussian_reward(th))
        return p.mean

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reaches_known_maximum_of_gaussian_reward(seed):
    p = PoWER(np.zeros(3), 0.3, n_best=10, rng=np.random.default_rng(seed), decay=0.99)
    p.tell(p.mean, gaussian_reward(p.mean))
    updates = None
    for i in range(1, 301):
        th = p.ask()
        p.tell(th, gaussian_reward(th))
        if updates is None and np.linalg.norm(p.mean - TARGET) < 0.1:
            updates = i
    # Measured over seeds 0-5: 46-87 updates to get within 0.1 of the optimum (start 1.2 away);
    # 150 leaves room for other seeds without accepting a learner that does not converge.
    assert updates is not None and updates <= 150
    # With sigma decayed to 0.3 * 0.99^300 = 0.015, the mean settles within 0.02 (measured: < 0.003).
    assert np.linalg.norm(p.mean - TARGET) < 0.02


def test_noise_matrix_gives_the_stated_covariance_and_is_checked():
    # M = [[1, 0], [1, 1], [0, 0]]: covariance M M^T = [[1, 1, 0], [1, 2, 0], [0, 0, 0]].
    m = np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    p = PoWER(np.zeros(3), 1.0, rng=np.random.default_rng(4), noise_matrix=m, decay=0.5)
    samples = np.array([p.ask() for _ in range(4000)])
    # 4000 draws: entries of the sample covariance have standard errors below 0.05 (var 2: sqrt(2*4/4000)=0.045);
    # 0.15 is 3 of them.
    np.testing.assert_allclose(np.cov(samples.T), m @ m.T, atol=0.15)
    assert np.all(samples[:, 2] == 0.0)
    p.tell([1.0, 1.0, 0.0], 1.0)
    # after one tell the scale is halved: the sample is mean + 0.5 M eps with eps the
    # generator's next two normals (replayed from a copy of its state; exact up to rounding)
    twin = np.random.default_rng()
    twin.bit_generator.state = p.rng.bit_generator.state
    np.testing.assert_allclose(p.ask(), p.mean + 0.5 * (m @ twin.standard_normal(2)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(p.sigma, 0.5)
    with pytest.raises(ValueError, match="noise_matrix"):
        PoWER(np.zeros(3), 1.0, rng=np.random.default_rng(0), noise_matrix=np.ones((2, 2)))
    with pytest.raises(ValueError, match="noise_matrix"):
        PoWER(np.zeros(3), 1.0, rng=np.random.default_rng(0), noise_matrix=np.full((3, 1), np.nan))
