"""A task written in one file outside kinpractice runs from the command line, and entry points register tasks.

The task file below is the one ``docs/adding-a-task.md`` walks through: a
point "hand" moved by a 2-DoF DMP to a target (x, y) metres, a teacher
whose path bows and whose timing depends on the target (so generalizing
from the corner demonstrations leaves errors that practice removes), a
reward falling linearly with the distance to the target. Every command runs
in its own process, as a user would run it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

TASK_FILE = textwrap.dedent('''
    """tiny: move a point to a target (x, y) metres with a 2-DoF DMP."""

    import numpy as np

    from kinpractice.knowledge import Movement, dmp_layout
    from kinpractice.primitives import DMP
    from kinpractice.tasks import Outcome, QuerySpace
    from kinpractice.tasks.registry import register
    from kinpractice.tasks.spec import TaskSpec

    START_M = np.array([0.0, 0.0])


    class TinyTask:
        """The hand starts at START_M; R = 1 - distance / 0.1 m, clipped to [0, 1]."""

        name = "tiny"
        query_space = QuerySpace(("x", "y"), ("m", "m"), (0.2, 0.2), (0.6, 0.6))

        def demonstrate(self, query, seed=0):
            """The teacher: a bowed minimum-jerk path to the target, slower for far targets, 100 Hz."""
            x, y = self.query_space.validate(query)
            duration = 0.5 + 0.8 * np.hypot(x, y)
            t = np.linspace(0.0, duration, int(round(duration * 100)) + 1)
            s = t / duration
            mj = 10 * s**3 - 15 * s**4 + 6 * s**5
            bow = 0.3 * x * y * np.sin(np.pi * s)[:, None] * np.array([1.0, -1.0])
            return t, START_M + (np.array([x, y]) - START_M) * mj[:, None] + bow

        def execute(self, movement, query, seed=0):
            q = self.query_space.validate(query)
            tr = movement.rollout(0.01, movement.tau)
            d = float(np.hypot(*(tr.y[-1] - q)))
            return Outcome(reward=float(np.clip(1.0 - d / 0.1, 0.0, 1.0)), measurements={"distance_m": d},
                           trajectory={"t": tr.t, "q": tr.y})


    class TinySpec(TaskSpec):
        name = "tiny"
        description = "move a point to (x, y)"
        metric_units = {"distance_m": "m"}
        n_basis = 8
        test_levels = ((0.25, 0.5, 0.75), (0.25, 0.5, 0.75))
        quick_test_levels = ((0.3, 0.7), (0.3, 0.7))

        def make_task(self):
            return TinyTask()

        def demonstration_queries(self, task):
            lo, hi = task.query_space.low, task.query_space.high
            return np.array([[x, y] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])])

        def demonstrate(self, task, query, seed):
            t, y = task.demonstrate(query, seed=seed)
            dmp = DMP.fit(t, y, n_basis=self.n_basis)
            return Movement(task.name, query, dmp.to_vector(), layout=dmp_layout(dmp), trajectory={"t": t, "q": y},
                            source="demonstration", seed=int(seed))

        def metrics(self, outcome):
            return {"distance_m": outcome.measurements["distance_m"]}

        def search_config(self, **overrides):
            from kinpractice.learn import StructuredSearchConfig

            return StructuredSearchConfig(**{"threshold": 0.9, "max_executions": 24, **overrides})


    register("tiny", TinySpec)
''')


def kinpractice(tmp_path, *args, check=True):
    """Run ``python -m kinpractice.cli ARGS`` in ``tmp_path`` with ``tmp_path`` on the import path."""
    env = {**os.environ, "PYTHONPATH": str(tmp_path) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.run([sys.executable, "-m", "kinpractice.cli", *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture
def task_dir(tmp_path):
    (tmp_path / "mytask_module.py").write_text(TASK_FILE)
    return tmp_path


def test_one_file_task_runs_record_practice_evaluate_from_the_cli(task_dir):
    from kinpractice.knowledge import KnowledgeBase

    name = "mytask_module:tiny"
    db = task_dir / "tiny.db"
    out = kinpractice(task_dir, "record", name, "--out", str(db), "--no-progress").stdout
    assert "recorded 4 tiny demonstrations" in out
    with KnowledgeBase(db, readonly=True) as kb:
        assert kb.count("tiny", "demonstration") == 4

    before = json.loads(kinpractice(task_dir, "evaluate", name, "--db", str(db), "--backend", "serial",
                                    "--quick", "--json").stdout)
    assert before["rollouts"] == 4 and set(before["mean"]) == {"reward", "distance_m"}

    summary = json.loads(kinpractice(task_dir, "practice", name, "--db", str(db), "--add", "3", "--backend",
                                     "serial", "--json").stdout)
    assert summary["design_points"] == 3 and summary["task"] == "tiny"
    # Every practice search starts from one execution of G(q) and may spend the whole budget of 24.
    assert 3 <= summary["total_executions"] <= 3 * 24
    with KnowledgeBase(db, readonly=True) as kb:
        assert kb.count("tiny", "practice") == summary["accepted"]
        rewards = [mv.reward for mv in kb.movements("tiny", "practice", with_trajectory=False)]
    # An accepted movement reached the threshold 0.9: its hand ended within 1 cm of the target.
    assert all(r >= 0.9 for r in rewards)

    after = json.loads(kinpractice(task_dir, "evaluate", name, "--db", str(db), "--backend", "serial",
                                   "--quick", "--json").stdout)
    assert after["examples"] == 4 + summary["accepted"]


def test_unknown_task_is_one_line_and_exit_2(task_dir):
    proc = kinpractice(task_dir, "record", "mytask_module:nothing", "--out", str(task_dir / "x.db"), check=False)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "nothing" in proc.stderr
    assert not (task_dir / "x.db").exists()
    proc = kinpractice(task_dir, "practice", "no_such_task", "--db", "x.db", "--add", "1", check=False)
    assert proc.returncode == 2 and "unknown task 'no_such_task'" in proc.stderr


def test_entry_point_of_an_installed_distribution_registers_a_task(task_dir):
    dist = task_dir / "fakedist-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fakedist\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[kinpractice.tasks]\ntiny = mytask_module:TinySpec\n")
    env = {**os.environ, "PYTHONPATH": str(task_dir)}
    code = ("from kinpractice.tasks.registry import task_names, get_spec; "
            "print(' '.join(task_names())); s = get_spec('tiny'); print(type(s).__module__, s.name)")
    proc = subprocess.run([sys.executable, "-c", code], cwd=task_dir, env=env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    names, spec = proc.stdout.strip().splitlines()
    assert "tiny" in names.split() and "pouring" in names.split()
    # The module registers itself on import too, with the same class: no conflict.
    assert spec == "mytask_module tiny"
    out = kinpractice(task_dir, "record", "tiny", "--out", str(task_dir / "ep.db"), "--no-progress").stdout
    assert "recorded 4 tiny demonstrations" in out


def test_registry_lazy_names_and_conflicts():
    from kinpractice.tasks import registry
    from kinpractice.tasks.reach3 import Reach3Spec

    assert {"pouring", "reach3", "throwing"} <= set(registry.task_names())
    assert isinstance(registry.get_spec("reach3"), Reach3Spec)
    # The same class under its lazy name is no conflict; another one is.
    registry.register("reach3", Reach3Spec)
    with pytest.raises(ValueError, match="already registered"):
        registry.register("reach3", "kinpractice.tasks.pouring.spec:PouringSpec")
    with pytest.raises(ValueError, match="module:attribute"):
        registry.register("x_task", "no_colon")
    with pytest.raises(ValueError, match="unknown task"):
        registry.get_spec("no_such_task")


def test_one_file_task_runs_the_latent_pipeline_from_the_cli(task_dir):
    """The same file, with no latent code of its own, runs collect, study and learn (the joint-DMP default)."""
    from kinpractice.knowledge import KnowledgeBase

    name = "mytask_module:tiny"
    db = task_dir / "lat.db"
    # An empty database: the 4 corner demonstrations are recorded first, then PoWER learns
    # at 3 targets x 4 iterations from the GPR of the demonstrations.
    out = kinpractice(task_dir, "latent", "collect", name, "--db", str(db), "--rollouts", "12",
                      "--iterations-per-target", "4", "--batch", "4", "--backend", "serial", "--quiet").stdout
    assert "12 collected tiny rollouts" in out
    with KnowledgeBase(db, readonly=True) as kb:
        rollouts = kb.movements("tiny", "rollout", with_trajectory=False)
    # The vector of a 2-DoF DMP with 8 basis functions: 2 x 8 weights, tau, 2 goals.
    assert len(rollouts) == 12 and all(m.parameters.shape == (2 * 8 + 1 + 2,) for m in rollouts)
    kinpractice(task_dir, "latent", "study", name, "--db", str(db), "--out", str(task_dir / "st"), "--sizes", "6,8",
                "--latent", "2", "--n-test", "2", "--max-epochs", "5", "--patience", "2", "--quiet")
    table = json.loads((task_dir / "st" / "study.json").read_text())
    assert {r["database_size"] for r in table["rows"]} == {6, 8} and table["input_dim"] == 19
    kinpractice(task_dir, "latent", "learn", name, "--db", str(db), "--out", str(task_dir / "ln"), "--train-size",
                "12", "--latent-dim", "2", "--max-epochs", "5", "--patience", "2", "--runs", "2", "--iterations",
                "3", "--backend", "serial", "--quiet")
    learned = json.loads((task_dir / "ln" / "learning.json").read_text())
    for space, dim in (("latent", 2), ("cdmp", 19)):
        case = learned["cases"][space]["exact"]
        assert case["search_dim"] == dim and len(case["errors"]) == 2 and len(case["errors"][0]) == 3
