"""The autoencoder paper's measurement protocol: held-out targets, paired intervals, disjoint tuning, misses counted."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from scipy import stats

from kinpractice.experiments import latent_collect as C
from kinpractice.experiments.latent_learn import LearningConfig, draw_test_targets, run_case, summarize_case
from kinpractice.experiments.latent_study import pca_spectrum, settles_at, study_findings
from kinpractice.experiments.latent_tuning import (TuningConfig, scaled_learning, spread_matched_factor, tune_steps,
                                                   tuning_targets)
from kinpractice.knowledge import KnowledgeBase
from kinpractice.latent.paired import censored_first_hits, paired_difference
from kinpractice.latent.study import held_out_split, reconstruction_study
from kinpractice.tasks.throwing import latent as TL

torch.set_num_threads(1)

TINY_TRAINING = {"max_epochs": 20, "patience": 5, "val_fraction": 0.2, "batch_size": 16, "lr": 3e-3}


def test_split_by_target_holds_out_whole_targets():
    groups = np.repeat(np.arange(10), 7)  # 10 targets, 7 throws each
    test, pool = held_out_split(len(groups), 15, seed=3, groups=groups)
    # Whole targets: 15 throws need 3 targets of 7 (21 throws); none of them is in the pool.
    assert len(test) == 21 and len(pool) == 49
    assert set(groups[test]).isdisjoint(groups[pool])
    assert sorted(np.concatenate([test, pool]).tolist()) == list(range(70))
    again, _ = held_out_split(len(groups), 15, seed=3, groups=groups)
    assert again.tolist() == test.tolist()
    other, _ = held_out_split(len(groups), 15, seed=4, groups=groups)
    assert set(groups[other]) != set(groups[test])  # the seed picks the targets
    with pytest.raises(ValueError, match="no training data"):
        held_out_split(len(groups), 70, seed=0, groups=groups)


def test_study_tests_on_held_out_targets_over_training_seeds():
    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(8), 10)
    # Each target's throws scatter around a target-specific mean: a model that had seen a test
    # target would reconstruct its throws better, which the split must prevent.
    X = np.repeat(rng.standard_normal((8, 164)), 10, axis=0) + 0.05 * rng.standard_normal((80, 164))

    def roll(theta):
        pos = np.tile(theta[:3] * 0.01, (5, 1))
        return pos, np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))

    tab = reconstruction_study(X, roll, database_sizes=(20, 60), latent_sizes=(2,), n_test=15, seed=1,
                               models=("pca",), groups=groups, training_seeds=(0, 1, 2))
    assert tab["clipped_sizes"] == {}
    # 75 requested, 60 left after holding out 2 targets: trained on all 60 and said so.
    clipped = reconstruction_study(X, roll, database_sizes=(20, 75), latent_sizes=(2,), n_test=15, seed=1,
                                   models=("pca",), groups=groups)
    assert clipped["database_sizes"] == [20, 60] and clipped["clipped_sizes"] == {"75": 60}
    assert tab["split"] == "by group (held-out targets)" and tab["n_test"] == 20
    assert len(tab["test_groups"]) == 2
    assert tab["training_pool"] == 60 and tab["training_seeds"] == [0, 1, 2]
    for row in tab["rows"]:
        assert len(row["per_seed"]) == 3
        vals = [r["position_mse_m2"] for r in row["per_seed"]]
        assert row["position_mse_m2"] == pytest.approx(np.mean(vals), rel=1e-12)
        assert row["position_mse_m2_std"] == pytest.approx(np.std(vals), rel=1e-12)
    # The mean throw: every held-out throw replaced by the mean of the training throws.
    test, pool = held_out_split(80, 15, 1, groups)
    order = pool[np.random.default_rng([1, 0]).permutation(len(pool))]
    mean = X[order[:20]].mean(axis=0)
    expected = np.mean(np.sum((X[test, :3] * 0.01 - mean[:3] * 0.01) ** 2, axis=1))
    assert tab["mean_throw"][0]["per_seed"][0]["position_mse_m2"] == pytest.approx(expected, rel=1e-10)


def test_paired_interval_matches_scipy():
    rng = np.random.default_rng(5)
    a = rng.integers(1, 42, size=25).astype(float)
    b = a + rng.normal(2.0, 4.0, size=25)
    got = paired_difference(a, b)
    ci = stats.ttest_rel(a, b).confidence_interval(0.95)
    assert got["n"] == 25 and got["mean"] == pytest.approx(np.mean(a - b), rel=1e-12)
    assert (got["ci_low"], got["ci_high"]) == pytest.approx((ci.low, ci.high), rel=1e-10)
    ci90 = stats.ttest_1samp(a - b, 0.0).confidence_interval(0.9)
    got90 = paired_difference(a, b, confidence=0.9)
    assert (got90["ci_low"], got90["ci_high"]) == pytest.approx((ci90.low, ci90.high), rel=1e-10)
    same = paired_difference([3.0, 4.0], [1.0, 2.0])  # no spread: the interval is the point
    assert same["ci_low"] == same["ci_high"] == 2.0
    with pytest.raises(ValueError, match="same non-zero length"):
        paired_difference([1.0, 2.0], [1.0])


def test_misses_count_as_budget_plus_one():
    assert censored_first_hits([None, 3, 1, None], 20).tolist() == [21, 3, 1, 21]
    with pytest.raises(ValueError, match="1..20"):
        censored_first_hits([21], 20)
    case = {"first_hit": [None, 4, 2], "errors": [[0.5] * 10] * 3}
    s = summarize_case(case)
    assert s["mean_throws_to_first_hit_misses_as_budget_plus_1"] == pytest.approx((11 + 4 + 2) / 3)
    assert s["mean_throws_to_first_hit"] == 3.0 and s["runs_with_hit"] == 2


def test_plateau_criterion_and_pca_spectrum():
    # Settles once no larger size lowers the error by more than 10 %.
    assert settles_at([25, 50, 100, 200], [1.0, 0.5, 0.48, 0.47]) == {"settles_at": 50, "settled": True,
                                                                      "rel_tol": 0.1}
    # Still halving at the end of the table: it has not settled.
    assert settles_at([25, 50, 100, 200], [1.0, 0.5, 0.25, 0.12])["settled"] is False
    assert settles_at([2, 4, 6], [0.3, None, 0.29])["settles_at"] == 2
    rng = np.random.default_rng(1)
    X = np.zeros((200, 6))
    X[:, :2] = rng.standard_normal((200, 2)) @ np.array([[1.0, 2.0], [0.0, 1.0]])
    X[:, 2] = X[:, 0] + X[:, 1]
    X[:, 3] = 5.0  # never varies: left out
    X[:, 4:] = 1e-3 * rng.standard_normal((200, 2))  # varies a little: standardized to unit variance
    spec = pca_spectrum(X)
    r = np.array(spec["explained_variance_ratio"])
    assert spec["varying_entries"] == 5 and r.sum() == pytest.approx(1.0)
    # Three entries spanning 2 dimensions leave one component empty; the 2 small noise entries are
    # scaled to unit variance and, independent, hold about 1/5 of the total each (sampling error
    # of a correlation over 200 draws ~0.07).
    assert r[-1] < 1e-12
    assert np.sum(np.abs(r - 0.2) < 0.04) >= 2
    table = {"database_sizes": [25, 50], "latent_sizes": [2, 4],
             "rows": [{"model": "pca", "database_size": n, "latent_dim": L, "position_mse_m2": e,
                       "orientation_mse_rad2": e} for (n, L), e in
                      {(25, 2): 1.0, (25, 4): 0.8, (50, 2): 0.5, (50, 4): 0.49}.items()]}
    f = study_findings(table)
    assert f["pca"]["position_mse_m2"]["latent_dim"]["settles_at"] == 2
    assert f["pca"]["position_mse_m2"]["database_size"]["settled"] is False


def test_spread_matching_interpolates_in_log_log():
    spreads = [{"factor": 0.5, "median_shift": 0.1}, {"factor": 1.0, "median_shift": 0.2},
               {"factor": 2.0, "median_shift": 0.4}]
    assert spread_matched_factor(spreads, 0.2)["factor"] == pytest.approx(1.0)
    assert spread_matched_factor(spreads, np.sqrt(0.2 * 0.4))["factor"] == pytest.approx(np.sqrt(2.0))
    far = spread_matched_factor(spreads, 1.0)
    assert far["factor"] == 2.0 and far["clamped"] is True


def test_tuning_uses_its_own_seed_and_targets(tmp_path):
    setup = TL.synthetic_latent_setup()
    with KnowledgeBase(tmp_path / "kb.db", create=True) as kb:
        cfg = C.CollectConfig(iterations_per_target=3, batch_targets=2)
        C.collect_rollouts(setup, kb, 24, cfg)
        reference = C.start_movement(setup, kb)
        _, queries, _ = C.collected_vectors(kb, setup.name)
        learning = LearningConfig(n_runs=3, n_iterations=3, seed=0).resolved(setup)
        evaluation = draw_test_targets(setup, learning, queries, reference)
        tuning = TuningConfig(factors=(0.5, 2.0), n_runs=2, n_iterations=3, seed=100)
        targets = tuning_targets(setup, learning, tuning, queries, evaluation, reference)
        # Disjoint: every tuning target at least min_separation from every evaluation target.
        d = np.linalg.norm(setup.target_point(targets)[:, None] - setup.target_point(evaluation)[None], axis=-1)
        assert d.min() >= learning.min_separation
        with pytest.raises(ValueError, match="must differ from the evaluation seed"):
            tuning_targets(setup, learning, TuningConfig(seed=0), queries, evaluation, reference)
        with pytest.raises(ValueError, match="disjoint"):
            tune_steps(setup, kb, None, learning, tuning, evaluation[:2], evaluation, spaces=("cdmp",))
        seen = []
        result = tune_steps(setup, kb, None, learning, tuning, targets, evaluation, spaces=("cdmp",),
                            store=lambda space, f, case: seen.append((space, f, case)))
        grid = result["spaces"]["cdmp"]["grid"]
        assert [g["factor"] for g in grid] == [0.5, 2.0]
        # Each grid point is the case at the scaled step, run with the tuning seed at the tuning targets.
        for (space, f, case), g in zip(seen, grid):
            again = run_case(setup, "cdmp", "exact", kb, targets,
                             scaled_learning(learning.__class__(**{**learning.__dict__, "seed": 100, "n_runs": 2}),
                                             "cdmp", f))
            assert again["first_hit"] == case["first_hit"] and case["targets"] == targets.tolist()
            assert g["mean_censored"] == pytest.approx(np.mean(censored_first_hits(case["first_hit"], 3)))
        chosen = min(grid, key=lambda g: (g["mean_censored"], g["failed_throws"], abs(np.log(g["factor"]))))
        assert result["spaces"]["cdmp"]["chosen_factor"] == chosen["factor"]
        assert result["budget_rollouts_per_space"] == 2 * 2 * 3


def test_scaled_steps():
    setup = TL.synthetic_latent_setup()
    cfg = LearningConfig().resolved(setup)
    assert scaled_learning(cfg, "latent", 2.0).sigma_latent == pytest.approx(2 * cfg.sigma_latent)
    e = scaled_learning(cfg, "cdmp", 0.5).exploration
    assert e.sigma == {k: 0.5 * v for k, v in cfg.exploration.sigma.items()}
    with pytest.raises(ValueError, match="search space"):
        scaled_learning(cfg, "joint", 1.0)


def test_reproduce_summary_carries_the_protocol(tmp_path):
    from kinpractice.experiments.latent_reproduction import ReproduceSizes, reproduce_latent

    sizes = ReproduceSizes(database_sizes=(10, 20), latent_sizes=(2,), n_test=8, training=TINY_TRAINING,
                           model_latent_dim=2, model_training_throws=20, n_runs=3, n_iterations=3, n_targets=8,
                           study_seeds=(0, 1, 2), tuning_factors=(0.5, 2.0), tuning_runs=2, tuning_iterations=3,
                           spread_samples=3)
    summary = reproduce_latent(TL.synthetic_latent_setup(), tmp_path / "rep", sizes,
                               collect=C.CollectConfig(iterations_per_target=4, batch_targets=2))
    on_disk = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert on_disk["paired_differences"] == summary["paired_differences"]
    col = on_disk["collection"]
    assert col["failure_fraction"] == col["failures"] / col["done"] and col["done"] == 32
    assert sum(col["failures_by_reason"].values()) == col["failures"]
    assert col["targets_learned"] <= col["targets_to_learn"] <= col["targets"]
    assert col["targets_learned"] == sum(t["must_learn"] and t["first_hit"] is not None for t in col["per_target"])
    assert all(t["must_learn"] == (t["start_error"] is None or t["start_error"] > 0.2) for t in col["per_target"])
    assert sum(col["pca_spectrum"]["explained_variance_ratio"]) == pytest.approx(1.0)
    study = on_disk["study"]
    assert study["split"] == "by group (held-out targets)" and study["training_seeds"] == [0, 1, 2]
    assert {r["model"] for r in study["table"]} == {"autoencoder", "pca", "mean_throw"}
    assert "database_size" in study["findings"]["autoencoder"]["position_mse_m2"]
    assert on_disk["seeds"]["tuning"] == 100 and on_disk["seeds"]["evaluation"] == 0
    tune_pts = setup_points(on_disk["tuning"]["targets"])
    eval_pts = setup_points(on_disk["test_targets"])
    assert np.linalg.norm(tune_pts[:, None] - eval_pts[None], axis=-1).min() >= 0.05
    assert set(on_disk["learning"]) == {"latent", "cdmp", "latent_spread_matched"}
    for case, per in on_disk["learning"].items():
        assert set(per) == {"exact", "unsigned", "signed"}
        for s in per.values():
            assert {"mean_throws_to_first_hit_misses_as_budget_plus_1", "std_throws_to_first_hit_misses_as_budget_plus_1",
                    "runs_with_hit", "failed_throws"} <= set(s)
    for reward, diffs in on_disk["paired_differences"].items():
        assert set(diffs) == {"latent_minus_cdmp", "latent_spread_matched_minus_cdmp"}
        d = diffs["latent_minus_cdmp"]
        lat = on_disk["learning"]["latent"][reward]["mean_throws_to_first_hit_misses_as_budget_plus_1"]
        cd = on_disk["learning"]["cdmp"][reward]["mean_throws_to_first_hit_misses_as_budget_plus_1"]
        assert d["mean"] == pytest.approx(lat - cd) and d["ci_low"] <= d["mean"] <= d["ci_high"] and d["n"] == 3
    html = (tmp_path / "rep" / "report.html").read_text()
    assert "Paired differences" in html and "Reconstruction study" in html and "Step tuning" in html


def setup_points(queries):
    return TL.floor_xy(np.asarray(queries))
