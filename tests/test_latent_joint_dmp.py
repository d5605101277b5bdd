"""The autoencoder paper's pipeline on a joint-DMP task through the generic setup: ``reach3`` from the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinpractice.cli import main
from kinpractice.knowledge import KnowledgeBase


def test_reach3_collect_study_learn_from_the_cli(tmp_path, capsys):
    db = tmp_path / "r.db"
    # An empty database: the teacher's 8 corner demonstrations are recorded first, then PoWER
    # learns at 4 targets x 5 iterations from the GPR of the demonstrations.
    assert main(["latent", "collect", "reach3", "--db", str(db), "--rollouts", "20", "--iterations-per-target", "5",
                 "--batch", "4", "--quiet"]) == 0
    assert "20 collected reach3 rollouts" in capsys.readouterr().out
    with KnowledgeBase(db, readonly=True) as kb:
        demos = kb.movements("reach3", "demonstration", with_trajectory=False)
        rollouts = kb.movements("reach3", "rollout", with_trajectory=False)
    assert len(demos) == 8 and len(rollouts) == 20
    assert all(m.parameters.shape == (3 * 10 + 1 + 3,) for m in rollouts)
    # Every stored reward is the task's (the measurement the generic setup adds equals it).
    assert all(m.reward == pytest.approx(m.measurements["reward"], abs=0) for m in rollouts)
    assert main(["latent", "study", "reach3", "--db", str(db), "--out", str(tmp_path / "st"), "--sizes", "8,12",
                 "--latent", "2", "--n-test", "4", "--max-epochs", "5", "--patience", "2", "--quiet"]) == 0
    table = json.loads((tmp_path / "st" / "study.json").read_text())
    assert {r["database_size"] for r in table["rows"]} == {8, 12} and table["input_dim"] == 34
    assert main(["latent", "learn", "reach3", "--db", str(db), "--out", str(tmp_path / "ln"), "--train-size", "16",
                 "--latent-dim", "2", "--max-epochs", "5", "--patience", "2", "--runs", "2", "--iterations", "3",
                 "--quiet"]) == 0
    out = json.loads((tmp_path / "ln" / "learning.json").read_text())
    for space in ("latent", "cdmp"):
        case = out["cases"][space]["exact"]
        assert case["error_unit"] == "m" and len(case["errors"]) == 2 and len(case["errors"][0]) == 3
        assert case["search_dim"] == (2 if space == "latent" else 34)
    # The parameter-space runs start at the GPR movement itself: its error at iteration 0 is the
    # task's own reading of that movement at the run's target (same seed, same floats).
    from kinpractice.experiments.latent_tasks import latent_setup

    setup = latent_setup("reach3")
    with KnowledgeBase(db, readonly=True) as kb:
        target = np.array(out["targets"][0])
        start = setup.start(kb, target, 0)
    from kinpractice.learn.backends import rollout_seed

    outcome = setup.task.execute(setup.movement(start.theta, start.layout), target, seed=rollout_seed(0, 6, 0, 0))
    assert out["cases"]["cdmp"]["exact"]["errors"][0][0] == pytest.approx(outcome.measurements["distance_m"], abs=0)
