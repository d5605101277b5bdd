"""``kinpractice practice`` / ``evaluate`` / ``reproduce`` on the synthetic numpy task ``reach3``."""

import json
import os
import shutil

import numpy as np
import pytest

from kinpractice.cli import build_parser, main
from kinpractice.commands import practice as practice_cmd
from kinpractice.experiments import get_experiment
from kinpractice.experiments.pipeline import record_demonstrations
from kinpractice.knowledge import KnowledgeBase

EXP = get_experiment("reach3")


@pytest.fixture(scope="module")
def demo_db(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "demos.db"
    with KnowledgeBase(path, create=True) as kb:
        record_demonstrations(EXP, EXP.make_task(), kb, seed=0)
    return path


def practice_argv(db, n=3):
    # "any-rollout" acceptance: within the small budget that keeps this test fast, the paper's order
    # (only step-5 evaluations accepted) adds no movement at these points, and resuming is the point here.
    return ["practice", "reach3", "--db", str(db), "--add", str(n), "--backend", "serial", "--seed", "4",
            "--method", "lwr", "--threshold", "0.85", "--max-executions", "20", "--acceptance", "any-rollout"]


def snapshot(db):
    with KnowledgeBase(db, readonly=True) as kb:
        rows = [(mv.source, mv.query.tolist(), mv.parameters.tolist(), mv.reward, mv.seed, mv.extra)
                for mv in kb.movements("reach3", with_trajectory=False)]
        return rows, kb.state()


def test_practice_resumes_after_ctrl_c_to_the_same_database(tmp_path, demo_db, capsys):
    whole, killed = tmp_path / "whole.db", tmp_path / "killed.db"
    shutil.copy(demo_db, whole)
    shutil.copy(demo_db, killed)
    assert main(practice_argv(whole) + ["--json"]) == 0
    reference = json.loads(capsys.readouterr().out)
    assert reference["design_points"] == 3 and reference["resumed_at"] == 0

    def ctrl_c_after_two(progress):
        if progress.index == 1:
            raise KeyboardInterrupt

    args = build_parser().parse_args(practice_argv(killed))
    with pytest.raises(KeyboardInterrupt):
        practice_cmd.run(args, callback=ctrl_c_after_two)
    with KnowledgeBase(killed, readonly=True) as kb:
        assert kb.get_state("practice:reach3")["next"] == 2
    assert main(practice_argv(killed)) == 0
    out = capsys.readouterr().out
    assert "resumed at point 3" in out
    a, b = snapshot(whole), snapshot(killed)
    assert a[0] == b[0] and len(a[0]) > 8
    assert a[1] == b[1]
    # Finished: a rerun adds nothing; other options are refused with one line and change nothing.
    assert main(practice_argv(killed)) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert snapshot(killed) == b
    assert main(practice_argv(killed)[:-2] + ["--max-executions", "30"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "another --run name" in err
    assert snapshot(killed) == b


def test_evaluate_json(tmp_path, demo_db, capsys):
    qfile = tmp_path / "q.json"
    qfile.write_text(json.dumps([[0.5, 0.25, 0.0], [0.4, 0.3, 0.2], [0.6, 0.15, -0.3]]))
    assert main(["evaluate", "reach3", "--db", str(demo_db), "--queries", str(qfile), "--backend", "serial",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rollouts"] == 3 and report["examples"] == 8 and report["method"] == "gpr"
    assert [r["query"] for r in report["queries"]] == json.loads(qfile.read_text())
    for row in report["queries"]:
        assert set(row) == {"query", "reward", "distance_m", "pitch_error_rad", "failure", "seed"}
        assert 0.0 <= row["reward"] <= 1.0 and row["failure"] is None
        # Eq. of reach3: R = 1 - d / 0.1 - |e| / 0.3 whenever that is inside [0, 1].
        expect = 1.0 - row["distance_m"] / 0.1 - row["pitch_error_rad"] / 0.3
        assert row["reward"] == pytest.approx(min(1.0, max(0.0, expect)), abs=1e-12)
    assert report["mean"]["reward"] == pytest.approx(np.mean([r["reward"] for r in report["queries"]]), rel=1e-12)
    assert report["units"]["distance_m"] == "m"
    # Default test set: the 18 in-between points; the table form prints one line per query.
    assert main(["evaluate", "reach3", "--db", str(demo_db), "--backend", "serial", "--quick"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len(table) == 2 + 4 + 1 and table[-1].strip().startswith("mean R")


def test_evaluate_in_several_trials_reports_each_and_their_mean(tmp_path, demo_db, capsys):
    qfile = tmp_path / "q.json"
    qfile.write_text(json.dumps([[0.5, 0.25, 0.0], [0.4, 0.3, 0.2]]))
    base = ["evaluate", "reach3", "--db", str(demo_db), "--queries", str(qfile), "--backend", "serial", "--json"]
    singles = []
    for seed in (3, 4, 5):
        assert main(base + ["--seed", str(seed)]) == 0
        singles.append(json.loads(capsys.readouterr().out))
    assert main(base + ["--seed", "3", "--trials", "3"]) == 0
    report = json.loads(capsys.readouterr().out)
    # Trial k is the single evaluation with the seed 3 + k, rollout for rollout.
    assert [t["seed"] for t in report["trials"]] == [3, 4, 5]
    for trial, single in zip(report["trials"], singles):
        assert trial["queries"] == single["queries"] and trial["mean"] == single["mean"]
    for k in ("reward", "distance_m"):
        values = [s["mean"][k] for s in singles]
        assert report["over_trials"]["mean"][k] == pytest.approx(np.mean(values), rel=1e-12)
        assert report["over_trials"]["std"][k] == pytest.approx(np.std(values, ddof=1), rel=1e-12)
    assert main(base[:-1] + ["--trials", "2"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len(table) == 1 + 2 + 2 and table[-2].strip().startswith("mean over trials: reward")
    one_line_error(capsys, base + ["--trials", "0"])


def one_line_error(capsys, argv):
    capsys.readouterr()
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and "error:" in captured.err
    return captured.err


def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, demo_db, capsys):
    missing = tmp_path / "missing.db"
    assert "does not exist" in one_line_error(capsys, practice_argv(missing))
    assert "does not exist" in one_line_error(capsys, ["evaluate", "reach3", "--db", str(missing)])
    assert not missing.exists()

    db = tmp_path / "demos.db"
    shutil.copy(demo_db, db)
    before = snapshot(db)
    bad = tmp_path / "bad.json"
    bad.write_text("[[0.5, 0.2], [0.4, 0.3, 0.1]]")
    assert "entry 0" in one_line_error(capsys, ["evaluate", "reach3", "--db", str(db), "--queries", str(bad)])
    bad.write_text("[[0.5, 0.2, 0.1]")
    assert "not valid JSON" in one_line_error(capsys, ["evaluate", "reach3", "--db", str(db), "--queries", str(bad)])
    bad.write_text("[[0.5, 0.2, 0.1], [0.5, 0.9, 0.1]]")
    assert "z=0.9 m not in [0.1, 0.4]" in one_line_error(
        capsys, ["evaluate", "reach3", "--db", str(db), "--queries", str(bad)])
    assert "threshold" in one_line_error(capsys, practice_argv(db)[:-4] + ["--threshold", "1.5"])
    assert "--add" in one_line_error(capsys, practice_argv(db, n=0))
    # A database without this task's demonstrations: refused before any state is written.
    other = tmp_path / "other.db"
    KnowledgeBase(other, create=True).close()
    assert "no demonstrated movements" in one_line_error(capsys, practice_argv(other))
    with KnowledgeBase(other, readonly=True) as kb:
        assert kb.state() == {} and len(kb) == 0
    assert snapshot(db) == before


def test_reproduce_is_a_command_with_a_pouring_experiment(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", "pouring", "--help"])
    assert "--quick" in capsys.readouterr().out
    not_a_dir = tmp_path / "file"
    not_a_dir.write_text("x")
    assert "not a directory" in one_line_error(capsys, ["reproduce", "pouring", "--out", str(not_a_dir)])


def test_reproduce_test_trials_on_reach3_prints_their_spread(tmp_path, capsys):
    out = tmp_path / "r"
    argv = ["reproduce", "reach3", "--quick", "--add", "1", "--backend", "serial", "--out", str(out), "--seed", "2"]
    assert "--test-trials must be a positive" in one_line_error(capsys, argv + ["--test-trials", "0"])
    assert not (out / "summary.json").exists()
    assert main(argv + ["--test-trials", "2"]) == 0
    text = capsys.readouterr().out
    assert "over 2 trials of every test query" in text and " +- " in text
    assert json.loads((out / "summary.json").read_text())["test_trials"]["seeds"] == [2, 3]


def test_c_level_stdout_is_moved_to_stderr(capfd):
    from kinpractice.experiments.console import stdout_to_stderr

    with stdout_to_stderr():
        os.write(1, b"argv[0]=\n")  # what pybullet's C code prints on connect
        print("python print")
    print('{"clean": true}')
    out, err = capfd.readouterr()
    assert out == '{"clean": true}\n'
    assert "argv[0]=" in err and "python print" in err


def test_ideal_on_a_task_without_sensor_model_exits_2(tmp_path, demo_db, capsys):
    db = tmp_path / "d.db"
    shutil.copy(demo_db, db)
    assert main(["practice", "reach3", "--db", str(db), "--add", "1", "--backend", "serial", "--ideal"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has no sensor model to switch off" in err[0]
    with KnowledgeBase(db, readonly=True) as kb:
        assert kb.count("reach3", "practice") == 0
