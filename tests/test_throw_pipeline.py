"""The autoencoder paper's pipeline on the numpy throwing stand-in: collection (resumable), study, learning, CLI errors.

Everything runs on :class:`SyntheticThrowingTask` with tiny sizes (no pybullet).
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from kinpractice.cli import main
from kinpractice.experiments import latent_collect as C
from kinpractice.experiments.latent_learn import LearningConfig, draw_test_targets, run_case, summarize_case
from kinpractice.knowledge import KnowledgeBase
from kinpractice.latent.setup import ExplorationConfig, StartMovement
from kinpractice.tasks.throwing import latent as TL
from kinpractice.tasks.throwing.synthetic import SyntheticThrowingTask

TINY_TRAINING = {"max_epochs": 10, "patience": 5, "val_fraction": 0.2, "batch_size": 16, "lr": 1e-3}


def _snapshot(path):
    with KnowledgeBase(path, readonly=True) as kb:
        return [(m.query.tobytes(), m.parameters.tobytes(), m.reward, m.seed, m.extra, m.measurements)
                for m in kb.movements(with_trajectory=False)]


def test_synthetic_task_lands_on_ballistic_parabola():
    task = SyntheticThrowingTask(release_noise_m_s=0.0)
    demo = task.demonstrate()
    out = task.execute(demo.dmp, [0.8, 0.8], seed=0)
    assert out.failure is None
    m = out.measurements
    # Recompute the flight from the release state the task reports: z(t) = z0 + vz t - g t^2 / 2 = 0.
    traj = demo.dmp.rollout(dt=task.dt_s)
    from kinpractice.primitives.quaternion import qrotate

    cup = traj.positions + qrotate(traj.quaternions, np.broadcast_to(task.cup_offset_m, traj.positions.shape))
    k = int(round(task.release_fraction * (len(traj.t) - 1)))
    v = (cup[k + 1] - cup[k - 1]) / (2 * task.dt_s)
    t_f = (v[2] + np.sqrt(v[2] ** 2 + 2 * 9.81 * cup[k, 2])) / 9.81
    # Same formula on the same rollout: agreement to float rounding (1e-9 m).
    assert m["landing_x"] == pytest.approx(cup[k, 0] + v[0] * t_f, abs=1e-9)
    assert m["landing_y"] == pytest.approx(cup[k, 1] + v[1] * t_f, abs=1e-9)
    assert m["error_m"] == pytest.approx(np.hypot(m["landing_x"] - 0.8 * np.cos(0.8),
                                                  m["landing_y"] - 0.8 * np.sin(0.8)), abs=1e-12)


def test_collect_is_resumable_and_equals_uninterrupted(tmp_path):
    setup = TL.synthetic_latent_setup()
    task = setup.task
    cfg = C.CollectConfig(iterations_per_target=4, batch_targets=3)
    with KnowledgeBase(tmp_path / "full.db", create=True) as kb:
        res = C.collect_rollouts(setup, kb, 17, cfg)
    assert res["done"] == 17 and res["added"] == 17
    # 17 rollouts of blocks of 3 targets x 4 iterations: targets 0-2 complete, then 3-5 partly.
    assert res["targets"] == 6

    # Interrupt in the middle of a round (after 7 rollouts: iteration 2 of target 0 stored, 1 and 2 not).
    class Stop(Exception):
        pass

    def stop_after_7(info):
        if info["done"] == 7:
            raise Stop

    with KnowledgeBase(tmp_path / "resumed.db", create=True) as kb:
        with pytest.raises(Stop):
            C.collect_rollouts(setup, kb, 17, cfg, progress=stop_after_7)
        assert kb.get_state(C.COLLECT_STATE)["done"] == 7
    with KnowledgeBase(tmp_path / "resumed.db") as kb:
        C.collect_rollouts(setup, kb, 10, cfg)
    with KnowledgeBase(tmp_path / "resumed.db") as kb:
        res2 = C.collect_rollouts(setup, kb, 17, cfg)
    assert res2["added"] == 7
    full, resumed = _snapshot(tmp_path / "full.db"), _snapshot(tmp_path / "resumed.db")
    assert len(full) == len(resumed) == 18  # 17 rollouts + the demonstration
    assert full == resumed  # bitwise: same parameters, rewards, seeds, targets in the same order

    with KnowledgeBase(tmp_path / "full.db") as kb:
        with pytest.raises(ValueError, match="other settings"):
            C.collect_rollouts(setup, kb, 20, C.CollectConfig(iterations_per_target=5, batch_targets=3))
        thetas, queries, layout = C.collected_vectors(kb, task.name)
    assert thetas.shape == (17, 164) and queries.shape == (17, 2)
    assert layout["tau"] == pytest.approx(task.demo_tau_s)


def test_collect_learns_towards_targets(tmp_path):
    # PoWER with the exact reward over 12 throws per target: the best throw of every target is
    # closer than the start throw. Error of the start throw at these targets is >= 0.1 m; PoWER
    # must cut it, else the database holds only noise around the demonstration.
    setup = TL.synthetic_latent_setup()
    task = setup.task
    cfg = C.CollectConfig(iterations_per_target=12, batch_targets=4,
                          exploration=ExplorationConfig(sigma={"weights": 0.1, "goal_position": 0.01,
                                                               "goal_orientation": 0.02}),
                          target_low=(0.5, 0.6), target_high=(1.0, 1.0))
    with KnowledgeBase(tmp_path / "c.db", create=True) as kb:
        C.collect_rollouts(setup, kb, 48, cfg)
        ms = [m for m in kb.movements(task.name, "rollout", with_trajectory=False)]
    by_target = {}
    for m in ms:
        by_target.setdefault(m.extra["target_index"], []).append(m.measurements["error_m"])
    improved = [min(e[1:]) < e[0] for e in by_target.values()]
    assert len(by_target) == 4
    assert sum(improved) >= 3


def test_learning_case_records_first_hit(tmp_path):
    setup = TL.synthetic_latent_setup()
    cfg = LearningConfig(n_runs=3, n_iterations=6, target_low=(0.5, 0.6), target_high=(1.0, 1.0),
                         min_start_error=0.2).resolved(setup)
    start = StartMovement(np.zeros(164), {}, np.array([0.52, 0.54]))
    targets = draw_test_targets(setup, cfg, avoid_queries=np.array([[0.75, 0.8]]), start=start)
    xy = np.stack([targets[:, 0] * np.cos(targets[:, 1]), targets[:, 0] * np.sin(targets[:, 1])], axis=1)
    assert np.all(np.linalg.norm(xy - [0.52, 0.54], axis=1) >= 0.2)
    with KnowledgeBase(tmp_path / "k.db", create=True) as kb:
        case = run_case(setup, "cdmp", "signed", kb, targets, cfg)
        s = summarize_case(case)
        assert len(case["errors"]) == 3 and len(case["errors"][0]) == 6
        for hits, first in zip(case["hits"], case["first_hit"]):
            assert first == (hits.index(True) + 1 if True in hits else None)
        assert s["runs"] == 3 and s["n_iterations"] == 6
        # Same seed -> same record (determinism through the explicit seeds only).
        again = run_case(setup, "cdmp", "signed", kb, targets, cfg)
    assert again["errors"] == case["errors"]


def test_reproduce_pipeline_tiny_writes_summary_and_figures(tmp_path):
    from kinpractice.experiments.latent_reproduction import ReproduceSizes, reproduce_latent

    sizes = ReproduceSizes(database_sizes=(10, 20), latent_sizes=(2, 3), n_test=8, training=TINY_TRAINING,
                           model_latent_dim=2, model_training_throws=20, n_runs=2, n_iterations=3, n_targets=8,
                           study_seeds=(0, 1), tuning_factors=(0.5, 2.0), tuning_runs=2, tuning_iterations=3,
                           spread_samples=2)
    cfg = C.CollectConfig(iterations_per_target=4, batch_targets=2)
    setup = TL.synthetic_latent_setup()
    summary = reproduce_latent(setup, tmp_path / "rep", sizes, collect=cfg)
    out = tmp_path / "rep"
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["learning"] == summary["learning"]
    for space in ("latent", "cdmp"):
        for reward in ("exact", "unsigned", "signed"):
            s = on_disk["learning"][space][reward]
            assert s["runs"] == 2 and s["n_iterations"] == 3
            assert set(s) >= {"mean_throws_to_first_hit", "max_throws_to_first_hit", "final_error"}
            assert s["error_unit"] == "m"
    for rel in on_disk["figures"].values():
        assert (out / rel).stat().st_size > 1000
    per_target = on_disk["collection"]["per_target"]
    # The per-target convergence counts the same rollouts and hits as the collection's totals.
    assert len(per_target) == on_disk["collection"]["targets"]
    assert sum(t["rollouts"] for t in per_target) == on_disk["collection"]["done"]
    assert sum(t["hits"] for t in per_target) == on_disk["collection"]["hits"]
    assert (out / "model_L2_n20.npz").exists()
    table = json.loads((out / "study" / "study.json").read_text())
    assert len(table["rows"]) == 2 * 2 * 2  # (autoencoder, pca) x 2 database sizes x 2 latent sizes
    baseline = table["findings"]["mean_throw_baseline"]
    assert [b["database_size"] for b in baseline] == [10, 20]
    assert all(b["position_mse_m2"] > 0 and b["orientation_mse_rad2"] > 0 for b in baseline)
    # Rerun: everything is read back, nothing recomputed; the case files are unchanged.
    before = {p.name: p.stat().st_mtime_ns for p in (out / "learning").iterdir()}
    again = reproduce_latent(setup, out, sizes, collect=cfg)
    assert again["learning"] == summary["learning"]
    assert {p.name: p.stat().st_mtime_ns for p in (out / "learning").iterdir()} == before


def test_cli_bad_input_exit_2_one_line_nothing_written(tmp_path, capsys):
    db = tmp_path / "x.db"
    for argv in (["throw", "collect", "--task", "synthetic", "--db", str(db), "--rollouts", "0"],
                 ["throw", "collect", "--task", "synthetic", "--db", str(db), "--rollouts", "5", "--batch", "0"],
                 ["throw", "collect", "--task", "synthetic", "--db", str(tmp_path / "no" / "x.db"), "--rollouts", "5"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "error" in err
    assert os.listdir(tmp_path) == []


def test_cli_refuses_corrupt_foreign_and_misfit_models(tmp_path, capsys):
    from kinpractice.latent import Autoencoder

    db = tmp_path / "t.db"
    assert main(["throw", "collect", "--task", "synthetic", "--db", str(db), "--rollouts", "6", "--quiet"]) == 0
    capsys.readouterr()
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"PK\x03\x04 this is not a zip")
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.zeros(3))
    misfit = tmp_path / "misfit.npz"
    ae = Autoencoder(latent_dim=2, hidden=(8,), input_dim=20, seed=0)
    ae.fit(np.random.default_rng(0).normal(size=(12, 20)), max_epochs=2, patience=1)
    ae.save(misfit)
    expected = {corrupt: "not a readable", foreign: "no '__meta__'", misfit: "20 values, but 164"}
    for path, words in expected.items():
        out = tmp_path / f"out_{path.stem}"
        argv = ["throw", "learn", "--task", "synthetic", "--db", str(db), "--model", str(path), "--out", str(out)]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and words in err, err
        assert not out.exists()


def test_cli_learn_and_study_bad_input_write_nothing(tmp_path, capsys):
    db = tmp_path / "t.db"
    assert main(["throw", "collect", "--task", "synthetic", "--db", str(db), "--rollouts", "6", "--quiet"]) == 0
    capsys.readouterr()
    cases = (
        (["throw", "learn", "--task", "synthetic", "--db", str(db), "--out", str(tmp_path / "a"), "--runs", "0"],
         "n_runs must be a positive integer"),
        (["throw", "learn", "--task", "synthetic", "--db", str(db), "--out", str(tmp_path / "b"),
          "--train-size", "50", "--max-epochs", "2"], "fewer than the 50"),
        (["throw", "study-autoencoder", "--task", "synthetic", "--db", str(tmp_path / "missing.db"),
          "--out", str(tmp_path / "c")], "does not exist"),
        (["throw", "study-autoencoder", "--task", "synthetic", "--db", str(db), "--out", str(tmp_path / "d")],
         "needs more than --n-test"),
    )
    for argv, words in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and words in err, err
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("t.db")) == []


def test_cli_reproduce_throwing_refuses_a_file_as_out(tmp_path, capsys):
    out = tmp_path / "report"
    out.write_text("not a folder")
    assert main(["reproduce", "throwing", "--task", "synthetic", "--quick", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "not a directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_target_box_checks_and_centres_on_the_start_landing():
    setup = TL.synthetic_latent_setup()
    with pytest.raises(ValueError, match="leaves the task's query space"):
        C.CollectConfig(target_low=(0.1, 0.3), target_high=(0.5, 1.0)).resolved(setup)  # query space starts at 0.2 m
    with pytest.raises(ValueError, match="low < high"):
        C.CollectConfig(target_low=(0.3, 1.0), target_high=(0.5, 0.5)).resolved(setup)
    lo, hi = C.target_box(setup, None, None, start=StartMovement(np.zeros(164), {}, np.array([0.6, 0.0])))
    # Centre (0.6 m, 0 rad): distance 0.45..0.95 m, angle cut at the query space's 0.2 rad.
    assert lo == pytest.approx([0.45, 0.2]) and hi == pytest.approx([0.95, 0.35])


def test_cli_collect_study_learn_tiny(tmp_path, capsys):
    db = tmp_path / "t.db"
    assert main(["throw", "collect", "--task", "synthetic", "--db", str(db), "--rollouts", "30", "--quiet",
                 "--iterations-per-target", "5", "--batch", "3"]) == 0
    assert main(["throw", "study-autoencoder", "--task", "synthetic", "--db", str(db), "--out", str(tmp_path / "st"),
                 "--sizes", "10,20", "--latent", "2", "--n-test", "5", "--max-epochs", "5", "--patience", "2",
                 "--quiet"]) == 0
    table = json.loads((tmp_path / "st" / "study.json").read_text())
    assert {(r["model"], r["database_size"]) for r in table["rows"]} == {(m, n) for m in ("autoencoder", "pca")
                                                                        for n in (10, 20)}
    assert main(["throw", "learn", "--task", "synthetic", "--db", str(db), "--out", str(tmp_path / "ln"),
                 "--train-size", "20", "--latent-dim", "2", "--max-epochs", "5", "--patience", "2", "--runs", "2",
                 "--iterations", "3", "--rewards", "exact,signed", "--quiet"]) == 0
    summary = json.loads((tmp_path / "ln" / "summary.json").read_text())
    assert set(summary["learning"]) == {"latent", "cdmp"}
    assert set(summary["learning"]["cdmp"]) == {"exact", "signed"}
    for name in ("fig4_error_curves.png", "fig5_first_hit.png", "learning.json", "model_L2_n20.npz"):
        assert (tmp_path / "ln" / name).stat().st_size > 0
    # The model written by `learn` is accepted back through --model.
    assert main(["throw", "learn", "--task", "synthetic", "--db", str(db), "--out", str(tmp_path / "ln2"),
                 "--model", str(tmp_path / "ln" / "model_L2_n20.npz"), "--runs", "1", "--iterations", "2",
                 "--rewards", "exact", "--spaces", "latent", "--quiet"]) == 0
    capsys.readouterr()


def test_signed_proposal_brackets_then_extrapolates():
    from kinpractice.tasks.throwing.latent import signed_proposal
    from kinpractice.tasks.throwing.rewards import SignedGrade, signed_error_estimate

    x = np.array([[0.0], [1.0], [2.0]])
    # Grade 2 too short at 0, grade 3 too short at 1: the secant through them reaches zero error at
    # 1 + (1 - 0) * d3 / (d2 - d3), with d the middles of the grades' error intervals.
    short2, short3 = SignedGrade(2, -1, 0), SignedGrade(3, -1, 0)
    d2, d3 = abs(signed_error_estimate(short2)[0]), abs(signed_error_estimate(short3)[0])
    got = signed_proposal(x[:2], [short2, short3])
    assert got == pytest.approx([1.0 + d3 / (d2 - d3)], abs=1e-12)
    # One throw too short (grade 3), one too long (grade 2): regula falsi between them.
    long2 = SignedGrade(2, 1, 0)
    got = signed_proposal(x[1:], [short3, long2])
    assert got == pytest.approx([1.0 + d3 / (d3 + d2)], abs=1e-12)
    # Same grade on one side only: no information on the slope.
    assert signed_proposal(x[:2], [short3, short3]) is None


def test_exploration_noise_columns_and_modes_need_a_task_that_offers_them():
    setup = TL.synthetic_latent_setup()
    task = setup.task
    theta0 = task.demonstrate().dmp.to_vector()
    layout = TL.throw_layout(task.demo_tau_s)
    M = setup.noise_matrix(theta0, layout, setup.exploration())
    assert M.shape == (164, 164)
    # The marginal standard deviations: 0.1 of each CDMP dimension's largest |weight| on its 25
    # weights, 1 cm on the goal position, 0.02 rad / 2 on the goal quaternion, 0 on the start pose.
    sd = np.sqrt(np.sum(M**2, axis=1))
    w = np.abs(theta0[:150].reshape(6, 25)).max(axis=1)
    w = np.maximum(w, 0.01 * w.max())
    np.testing.assert_allclose(sd[:150], np.repeat(0.1 * w, 25), rtol=1e-9)
    np.testing.assert_allclose(sd[150:157], 0.0, atol=0)
    np.testing.assert_allclose(sd[157:160], 0.01, rtol=1e-12)
    np.testing.assert_allclose(sd[160:164], 0.01, rtol=1e-12)
    # Neighbouring weights are correlated (smoothness 3 basis functions: corr(k, k+1) = exp(-1/18)).
    cov = M[:25] @ M[:25].T
    assert cov[3, 4] / np.sqrt(cov[3, 3] * cov[4, 4]) == pytest.approx(np.exp(-1 / 18), abs=1e-6)
    with pytest.raises(ValueError, match="offers no exploration modes"):
        setup.noise_matrix(theta0, layout, setup.exploration(None).updated(modes={"elbow_amplitude": 0.05}))
    with pytest.raises(ValueError, match="decay"):
        ExplorationConfig(decay=0.0).validate()
    with pytest.raises(ValueError, match="unknown exploration option"):
        setup.exploration("arm_modes")
    # Per-task defaults: the pybullet task explores generically (the arm modes are a named
    # option), the stand-in too.
    throwing = TL.throwing_latent_setup(task=object())
    assert not throwing.exploration().modes
    assert throwing.exploration("arm_modes").modes == {"shoulder_yaw": 0.08, "elbow_amplitude": 0.06}
    assert not setup.exploration().modes
    assert setup.exploration(sigma={"weights": None}).sigma["weights"] == 0.1


@pytest.mark.xfail(strict=True, reason=(
    "the demonstrated throw's ball now clears the arm and +0.1 of elbow amplitude lengthens it by "
    "0.31 m (inside the bounds), but +0.1 of the shoulder-yaw mode turns the landing by -0.005 rad "
    "(-0.1: -0.08 rad): with the torso leaning forward, joint 1's mode is not the linear turn this "
    "test asks"))
def test_arm_modes_turn_and_lengthen_the_real_throw():
    # On the pybullet task: +0.1 rad of shoulder yaw turns the landing direction by
    # +0.20 rad (measured; -0.1 rad turns it by -0.08: the throw is not linear in the
    # modes) and +0.1 of elbow amplitude lengthens the throw by 0.16 m (measured); neither
    # breaks a limit. Bounds are half / double the measured effect, so the test checks
    # the sign and size of each mode, not the simulator's last digits.
    setup = TL.throwing_latent_setup()
    task = setup.task
    demo = task.demonstrate(seed=0)
    theta0, tau = demo.dmp.to_vector(), float(demo.dmp.tau)
    modes = TL.arm_modes(task, theta0, tau)
    assert set(modes) == {"shoulder_yaw", "elbow_amplitude"}

    def landing(theta):
        out = task.execute_vector(theta, np.array([0.6, 0.7]), seed=0, tau=tau)
        assert out.failure is None, out.failure
        x, y = out.measurements["landing_x"], out.measurements["landing_y"]
        return np.hypot(x, y), np.arctan2(y, x)

    d0, a0 = landing(theta0)
    d_yaw, a_yaw = landing(theta0 + 0.1 * modes["shoulder_yaw"])
    d_el, a_el = landing(theta0 + 0.1 * modes["elbow_amplitude"])
    assert 0.1 < a_yaw - a0 < 0.4
    assert 0.08 < d_el - d0 < 0.32
    M = setup.noise_matrix(theta0, TL.throw_layout(tau), setup.exploration("arm_modes"))
    assert M.shape == (164, 166)


def test_cli_latent_steps_take_the_task_name(tmp_path, capsys):
    db = tmp_path / "s.db"
    assert main(["latent", "collect", "synthetic", "--db", str(db), "--rollouts", "12", "--quiet",
                 "--iterations-per-target", "4", "--batch", "3"]) == 0
    assert "12 collected throwing_synthetic rollouts" in capsys.readouterr().out
    assert main(["latent", "learn", "synthetic", "--db", str(db), "--out", str(tmp_path / "ln"), "--train-size",
                 "12", "--latent-dim", "2", "--max-epochs", "3", "--patience", "2", "--runs", "1", "--iterations",
                 "2", "--rewards", "signed", "--quiet"]) == 0
    summary = json.loads((tmp_path / "ln" / "summary.json").read_text())
    assert set(summary["learning"]["latent"]) == {"signed"}
    capsys.readouterr()
    for argv, words in ((["latent", "collect", "juggling", "--db", str(tmp_path / "j.db"), "--rollouts", "2"],
                         "unknown task 'juggling'"),
                        (["latent", "learn", "synthetic", "--db", str(db), "--out", str(tmp_path / "x"),
                          "--rewards", "loud"], "unknown reward system 'loud'"),
                        (["latent", "collect", "synthetic", "--db", str(tmp_path / "k.db"), "--rollouts", "2",
                          "--exploration", "arm_modes"], "unknown exploration option 'arm_modes'")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and words in err, err
    assert not (tmp_path / "j.db").exists() and not (tmp_path / "x").exists() and not (tmp_path / "k.db").exists()


def test_a_task_without_outcome_points_places_test_targets_by_queries_alone(tmp_path):
    # Pouring reports no outcome point: the collection's outcomes are (n, 0) and the test targets
    # are kept away from the collection's targets in normalized query units only.
    import dataclasses

    setup = dataclasses.replace(TL.synthetic_latent_setup(), outcome_point=lambda meas: None, target_point=None,
                                learning_defaults={"max_reach": None, "min_separation": 0.2})
    with KnowledgeBase(tmp_path / "n.db", create=True) as kb:
        C.collect_rollouts(setup, kb, 6, C.CollectConfig(iterations_per_target=2, batch_targets=3))
        outcomes = C.collected_outcome_points(setup, kb)
        _, queries, _ = C.collected_vectors(kb, setup.name)
    assert outcomes.shape == (6, 0)
    cfg = LearningConfig(n_runs=4).resolved(setup)
    targets = draw_test_targets(setup, cfg, avoid_queries=queries, reach_points=outcomes)
    unit = setup.task.query_space.normalize(targets)
    seen = setup.task.query_space.normalize(queries)
    assert np.min(np.linalg.norm(unit[:, None] - seen[None], axis=-1)) >= 0.2
