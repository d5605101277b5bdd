"""The structured-exploration experiment layer on the synthetic ``reach3`` task: evaluation, the reproduce pipeline, figures.

``reach3`` (kinpractice.experiments.synthetic) is pure numpy: a planar 3-link arm, query (x, z, phi),
R = clip(1 - d / 0.1 m - |e| / 0.3 rad, 0, 1) from readings with 1 mm / 0.005 rad noise drawn from
the rollout seed, so every number below is reproducible from its seed.
"""

import json
import shutil

import numpy as np
import pytest

from kinpractice.experiments import get_experiment
from kinpractice.experiments.base import in_between_queries
from kinpractice.experiments.evaluation import evaluate_generalization, load_queries_file, make_generalizer
from kinpractice.experiments.figures import joint_path, most_moving_joint
from kinpractice.experiments.pipeline import fit_on_sources, record_demonstrations, reproduce_structured
from kinpractice.experiments.synthetic import Reach3Experiment, Reach3Task, planar_fk, planar_ik
from kinpractice.knowledge import KnowledgeBase
from kinpractice.learn import dmp_from_movement, fit_generalizer

EXP = get_experiment("reach3")
TASK = EXP.make_task()


@pytest.fixture(scope="module")
def demo_db(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "demos.db"
    with KnowledgeBase(path, create=True) as kb:
        record_demonstrations(EXP, TASK, kb, seed=0)
    return path


def test_in_between_queries_lie_strictly_inside_the_box():
    q = in_between_queries([0.0, 10.0, -1.0], [1.0, 20.0, 1.0], [(0.25, 0.75), (0.5,), (0.1, 0.5, 0.9)])
    assert q.shape == (2 * 1 * 3, 3)
    np.testing.assert_allclose(q[0], [0.25, 15.0, -0.8])
    np.testing.assert_allclose(q[-1], [0.75, 15.0, 0.8])
    with pytest.raises(ValueError, match="strictly inside"):
        in_between_queries([0.0], [1.0], [(0.0, 0.5)])


def test_synthetic_task_kinematics_and_teacher():
    # IK then FK returns the target exactly (closed form; 1e-12 is rounding).
    for q in np.random.default_rng(0).uniform(TASK.query_space.low, TASK.query_space.high, (20, 3)):
        hand = planar_fk(planar_ik(*q))
        np.testing.assert_allclose(hand[[0, 2, 3]], q, atol=1e-12)
    rec = TASK.demonstrate([0.5, 0.25, 0.0], seed=1)
    np.testing.assert_allclose(planar_fk(rec["q"][-1])[[0, 2, 3]], [0.5, 0.25, 0.0], atol=1e-12)


def test_demonstrations_are_recorded_once(demo_db):
    with KnowledgeBase(demo_db) as kb:
        assert kb.count("reach3", "demonstration") == 8
        again = record_demonstrations(EXP, TASK, kb, seed=0)
        assert kb.count("reach3", "demonstration") == 8 and sorted(again) == sorted(kb.ids("reach3"))
        for mv in kb.movements("reach3", "demonstration"):
            # A fitted demonstration replays its teacher's target: R >= 0.9 means the hand is within
            # about 1 cm (measured R 0.96-0.98 with the 10-basis fit of the 100 Hz recording).
            assert TASK.execute(dmp_from_movement(mv), mv.query, seed=0).reward >= 0.9


def test_evaluation_numbers_reproduce_from_their_seeds(demo_db):
    with KnowledgeBase(demo_db, readonly=True) as kb:
        gen = fit_generalizer(make_generalizer("gpr"), kb, "reach3")
        train = kb.queries("reach3", "demonstration")
    queries = EXP.test_queries(TASK, train, quick=True)
    res = evaluate_generalization(TASK, gen, queries, metrics=EXP.metrics, seed=3)
    assert res["rollouts"] == len(queries) == len(res["queries"]) == 4 and res["failures"] == 0
    for row, q in zip(res["queries"], queries):
        assert row["query"] == q.tolist()
        out = TASK.execute(gen.predict(q), q, seed=row["seed"])
        assert row["reward"] == out.reward
        assert row["distance_m"] == out.measurements["distance_m"]
        assert row["pitch_error_rad"] == abs(out.measurements["pitch_error_rad"])
    for key in ("reward", "distance_m", "pitch_error_rad"):
        assert res["mean"][key] == pytest.approx(np.mean([r[key] for r in res["queries"]]), rel=1e-12)
    # Generalizing from the 8 corners misses the in-between targets by centimetres (measured mean
    # distance 45 mm at the 18 full test points): practice has something to fix.
    assert res["mean"]["distance_m"] > 0.02 and res["mean"]["reward"] < 0.8
    # At the training queries GPR reproduces the demonstrations (noise floor 1e-10), so R stays as
    # high as the demonstrations' own replays (>= 0.9).
    at_train = evaluate_generalization(TASK, gen, train, metrics=EXP.metrics, seed=3)
    assert min(r["reward"] for r in at_train["queries"]) >= 0.9


def test_queries_file_is_checked(tmp_path):
    space = TASK.query_space
    good = tmp_path / "q.json"
    good.write_text(json.dumps([[0.5, 0.2, 0.1], [0.4, 0.3, -0.2]]))
    np.testing.assert_array_equal(load_queries_file(good, space), [[0.5, 0.2, 0.1], [0.4, 0.3, -0.2]])
    cases = {"not json": "[[0.5, 0.2", "not a list": '{"x": 1}', "empty": "[]", "short row": "[[0.5, 0.2]]",
             "string value": '[[0.5, "a", 0.1]]'}
    for text in cases.values():
        (tmp_path / "bad.json").write_text(text)
        with pytest.raises(ValueError, match="queries file"):
            load_queries_file(tmp_path / "bad.json", space)
    (tmp_path / "far.json").write_text("[[0.5, 0.2, 0.1], [2.0, 0.2, 0.1]]")
    with pytest.raises(ValueError, match=r"entry 1: query outside .*x=2"):
        load_queries_file(tmp_path / "far.json", space)
    with pytest.raises(FileNotFoundError):
        load_queries_file(tmp_path / "missing.json", space)


class CountingTask(Reach3Task):
    executions = 0

    def execute(self, movement, query, seed=0):
        CountingTask.executions += 1
        return super().execute(movement, query, seed)


class CountingExperiment(Reach3Experiment):
    def make_task(self):
        return CountingTask()


def test_reproduce_pipeline_writes_report_and_resumes(tmp_path):
    out = tmp_path / "report"
    CountingTask.executions = 0
    summary = reproduce_structured(CountingExperiment(), out, n_new=3, quick=True, backend="serial", quiet=True,
                               progress=False)
    first_run = CountingTask.executions
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    with KnowledgeBase(out / "knowledge.db", readonly=True) as kb:
        n_practice = kb.count("reach3", "practice")
        assert kb.count("reach3", "demonstration") == 8
    e = summary["expansion"]
    assert e["design_points"] == 3 and e["accepted"] == n_practice == len([h for h in e["history"] if h["accepted"]])
    assert e["total_executions"] == sum(h["executions"] for h in e["history"])
    # Every execution is accounted for: 8 demonstrations are recorded without executing, the
    # evaluations before and after (GPR, and LWR for comparison) execute once per test query (4
    # each), the expansion executes what it reports.
    assert first_run == 4 * 4 + e["total_executions"]
    assert summary["before"]["examples"] == 8 and summary["after"]["examples"] == 8 + n_practice
    lwr = summary["other_generalizers"]["lwr"]
    assert lwr["before"]["examples"] == 8 and lwr["after"]["examples"] == 8 + n_practice
    assert lwr["after"]["mean"]["reward"] != summary["after"]["mean"]["reward"]  # a different fit
    rewards = [r["reward"] for r in summary["test_queries"]["before"]]
    assert summary["before"]["mean"]["reward"] == pytest.approx(np.mean(rewards), rel=1e-12)
    # The summary names the acceptance mode and the sensor model (reach3 has none).
    assert summary["search"]["acceptance"] == "paper" and summary["sensors"] is None
    assert summary["physics"] is None
    # Every test query is at least 0.1 (normalized to the query box) from every demonstrated and
    # practised query.
    space = CountingTask().query_space
    with KnowledgeBase(out / "knowledge.db", readonly=True) as kb:
        training = space.normalize(np.vstack([kb.queries("reach3"), [h["query"] for h in e["history"]]]))
    tests = space.normalize(np.array([r["query"] for r in summary["test_queries"]["before"]]))
    assert np.min(np.linalg.norm(tests[:, None] - training[None], axis=2)) >= 0.1
    for name in ("fig3", "fig4", "fig5", "fig6"):
        png = out / summary["figures"][name]
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    # A rerun reuses demonstrations, evaluations and the expansion state: no execution at all.
    again = reproduce_structured(CountingExperiment(), out, n_new=3, quick=True, backend="serial", quiet=True,
                             progress=False)
    assert CountingTask.executions == first_run
    assert {k: v for k, v in again.items() if k != "wall_time_s"} == {
        k: v for k, v in summary.items() if k != "wall_time_s"}


def test_reproduce_with_more_test_trials_reports_their_spread_and_keeps_the_first(tmp_path):
    from kinpractice.experiments.evaluation import evaluate_trials

    single = reproduce_structured(CountingExperiment(), tmp_path / "one", n_new=2, quick=True, backend="serial",
                                  quiet=True, progress=False, seed=4)
    CountingTask.executions = 0
    summary = reproduce_structured(CountingExperiment(), tmp_path / "three", n_new=2, quick=True, backend="serial",
                                   quiet=True, progress=False, seed=4, test_trials=3)
    n_tests = summary["sizes"]["test_queries"]
    # Two trials more of every test query, for both generalizers before and after.
    assert CountingTask.executions == summary["expansion"]["total_executions"] + 3 * 4 * n_tests
    assert summary["before"] == single["before"] and summary["after"] == single["after"]  # trial 0 is the paper's
    trials = summary["test_trials"]
    assert trials["seeds"] == [4, 5, 6]
    with KnowledgeBase(tmp_path / "three" / "knowledge.db", readonly=True) as kb:
        gen, _ = fit_on_sources("lwr", kb, "reach3")
    queries = [r["query"] for r in summary["test_queries"]["after"]]
    direct = evaluate_trials(CountingTask(), gen, queries, seeds=[4, 5, 6], metrics=CountingExperiment().metrics)
    lwr = trials["lwr"]["after"]
    # The same executions as `kinpractice evaluate --trials 3 --seed 4`: equal to rounding of the means.
    assert set(lwr["mean"]) == set(direct["over_trials"]["mean"]) and len(lwr["mean"]) >= 2
    for k in lwr["mean"]:
        assert lwr["mean"][k] == pytest.approx(direct["over_trials"]["mean"][k], rel=1e-12, abs=1e-15)
        assert lwr["std"][k] == pytest.approx(direct["over_trials"]["std"][k], rel=1e-9, abs=1e-15)
    assert lwr["std"]["reward"] > 0  # the readings' noise differs from trial to trial
    assert trials["gpr"]["after"]["per_trial"][0] == summary["after"]["mean"]
    with pytest.raises(ValueError, match="test_trials"):
        reproduce_structured(CountingExperiment(), tmp_path / "bad", n_new=2, quick=True, backend="serial",
                             quiet=True, progress=False, test_trials=0)


def test_most_moving_joint_and_paths(demo_db):
    with KnowledgeBase(demo_db, readonly=True) as kb:
        demos = kb.movements("reach3", "demonstration")
    paths = [joint_path(mv) for mv in demos]
    ranges = np.mean([np.ptp(q, axis=0) for _, q in paths], axis=0)
    assert most_moving_joint(paths) == int(np.argmax(ranges))
    t, q = paths[0]
    assert q.shape == (len(t), 3) and t[0] == 0.0


def test_reproduce_refuses_other_options_in_the_same_folder(tmp_path):
    from kinpractice.experiments.practice import options_key

    out = tmp_path / "report"
    out.mkdir()
    recorded = {"n_new": 1, "method": "gpr", "seed": 0, "threshold": 0.85, "max_executions": 40}
    with KnowledgeBase(out / "knowledge.db", create=True) as kb:
        kb.set_state(options_key("reproduce", "reach3"), recorded)
    with pytest.raises(ValueError, match="another --out folder"):
        reproduce_structured(EXP, out, n_new=2, quick=True, backend="serial", quiet=True, progress=False)
    with KnowledgeBase(out / "knowledge.db", readonly=True) as kb:
        assert len(kb) == 0 and kb.state() == {options_key("reproduce", "reach3"): recorded}
    assert not (out / "summary.json").exists()


def test_demonstrations_of_another_task_configuration_are_refused(tmp_path, demo_db):
    class Moved(Reach3Experiment):
        def demonstration_queries(self, task):
            return super().demonstration_queries(task) * np.array([1.0, 1.0, 0.5])

    path = tmp_path / "demos.db"
    shutil.copy(demo_db, path)
    with KnowledgeBase(path) as kb:
        with pytest.raises(ValueError, match="configuration changed"):
            record_demonstrations(Moved(), TASK, kb)
        assert kb.count("reach3") == 8


def test_the_pouring_summary_names_its_flow_law():
    from kinpractice.tasks.pouring.spec import PouringSpec
    from kinpractice.tasks.pouring.task import PouringTask

    described = PouringSpec().physics_description(PouringTask())
    assert described["discharge_coefficient"] == 0.47 and described["discharge_volume_exponent"] == 0.69
    assert json.loads(json.dumps(described)) == described


def test_a_tasks_generalizer_options_reach_the_fit(demo_db):
    from kinpractice.experiments.pipeline import fit_on_sources
    from kinpractice.tasks.pouring.spec import PouringSpec

    options = PouringSpec().generalizer_options("gpr")
    assert PouringSpec().generalizer_options("lwr") == {}
    with KnowledgeBase(demo_db, readonly=True) as kb:
        floor, _ = fit_on_sources("gpr", kb, "reach3", ("demonstration",), options)
        default, _ = fit_on_sources("gpr", kb, "reach3", ("demonstration",))
    noise = {k: v for k, v in floor.gp_.kernel_.get_params().items() if k.endswith("noise_level")}
    assert noise and all(v >= options["noise_level_bounds"][0] * (1 - 1e-9) for v in noise.values())
    noise_default = {k: v for k, v in default.gp_.kernel_.get_params().items() if k.endswith("noise_level")}
    assert all(v <= 1e-3 * (1 + 1e-9) for v in noise_default.values())


def test_the_plain_search_takes_nothing_from_the_tasks_tuning():
    import argparse

    from kinpractice.commands.practice import search_config
    from kinpractice.learn import StructuredSearchConfig
    from kinpractice.tasks.pouring.spec import PouringSpec

    def cfg(search):
        return search_config(PouringSpec(), argparse.Namespace(max_executions=None, threshold=None, acceptance=None,
                                                               search=search))

    library, informed, plain = StructuredSearchConfig(), cfg(None), cfg("plain")
    assert (informed.n_best, informed.weight_noise, informed.power_h, informed.order) == (5, 0.0, 10.0, "certain-first")
    assert informed.n_rollouts_close == 2 and informed.power_memory == 6
    for name in ("n_rollouts", "n_rollouts_close", "close_margin", "n_best", "power_memory", "query_noise",
                 "goal_noise", "duration_noise", "weight_noise", "power_h", "order", "uncertainty_scaled"):
        assert getattr(plain, name) == getattr(library, name), name
    # The task's threshold, budget and acceptance hold for every variant.
    assert (plain.threshold, plain.max_executions, plain.acceptance) == (0.90, 40, "paper")


def test_generalizer_options_that_do_not_fit_are_refused():
    with pytest.raises(ValueError, match="do not fit the 'lwr' generalizer"):
        make_generalizer("lwr", {"noise_level_bounds": (0.1, 1.0)})


class NoisyGPRExperiment(Reach3Experiment):
    """reach3 with a raised GPR noise floor, as a task whose examples are noisy would set it."""

    floor = 0.1

    def generalizer_options(self, method):
        return {"noise_level_bounds": (self.floor, 1.0)} if method == "gpr" else {}


def test_summary_names_the_generalizer_options_and_a_rerun_with_others_is_refused(tmp_path):
    out = tmp_path / "report"
    summary = reproduce_structured(NoisyGPRExperiment(), out, n_new=1, quick=True, backend="serial", quiet=True,
                                   progress=False)
    assert summary["generalizer"] == {"noise_level_bounds": [0.1, 1.0]}
    assert summary["search"]["stop_without_reward"] is None and summary["search"]["n_rollouts"] == 4
    again = reproduce_structured(NoisyGPRExperiment(), out, n_new=1, quick=True, backend="serial", quiet=True,
                                 progress=False)
    assert again["expansion"]["history"] == summary["expansion"]["history"]  # resumed, nothing redone
    other = NoisyGPRExperiment()
    other.floor = 0.01
    with pytest.raises(ValueError, match="noise_level_bounds"):
        reproduce_structured(other, out, n_new=1, quick=True, backend="serial", quiet=True, progress=False)
