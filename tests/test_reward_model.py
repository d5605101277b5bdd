"""The reward model that picks step 5's query (kinpractice.learn.reward_model)."""

import numpy as np
import pytest

from kinpractice.learn.reward_model import evaluation_query


def crest(u):
    """A reward that peaks at u = (0.6, 0.4) and falls off by 0.5 per 0.1 of distance."""
    return np.clip(1.0 - 5.0 * np.linalg.norm(u - np.array([0.6, 0.4]), axis=-1), 0.0, 1.0)


def test_the_chosen_query_beats_the_luckiest_execution_on_a_noisy_crest():
    center, scale = np.array([0.55, 0.45]), np.array([0.05, 0.05])
    chosen, luckiest = [], []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        u = center + scale * rng.standard_normal((12, 2))
        r = crest(u) + 0.02 * rng.standard_normal(12)
        q, p = evaluation_query(u, r, center, scale, 0.95, np.random.default_rng(0), noise=0.02)
        assert 0.0 <= p <= 1.0
        assert np.all(np.abs(q - center) <= 2.0 * scale + 1e-12)  # inside the trust region
        chosen.append(crest(q))
        luckiest.append(crest(u[np.argmax(r)]))
    # Twelve executions with reward noise 0.02 around a crest 1.0 - 5 |u - u*|: the best-rewarded
    # one scores 0.83 on average, the model's choice 0.92 (it averages the noise over neighbours).
    assert np.mean(chosen) > np.mean(luckiest) + 0.05
    assert np.mean(chosen) > 0.88


def test_an_unexplored_dimension_stays_at_the_centre_and_the_query_stays_in_the_unit_cube():
    rng = np.random.default_rng(1)
    center, scale = np.array([0.98, 0.3]), np.array([0.05, 0.0])
    u = np.column_stack([np.clip(center[0] + 0.05 * rng.standard_normal(8), 0, 1), np.full(8, 0.3)])
    r = 1.0 - np.abs(u[:, 0] - 1.0)
    q, _ = evaluation_query(u, r, center, scale, 0.95, np.random.default_rng(0), noise=0.02)
    assert q[1] == 0.3 and 0.0 <= q[0] <= 1.0


def test_bad_input_is_refused_with_what_was_expected():
    with pytest.raises(ValueError, match="do not agree"):
        evaluation_query(np.zeros((3, 2)), np.zeros(4), np.zeros(2), np.ones(2), 0.9, np.random.default_rng(0),
                         noise=0.02)
    with pytest.raises(ValueError, match="noise"):
        evaluation_query(np.zeros((3, 2)), np.zeros(3), np.zeros(2), np.ones(2), 0.9, np.random.default_rng(0),
                         noise=0.0)
