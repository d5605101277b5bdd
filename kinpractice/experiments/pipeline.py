"""The structured-exploration paper end to end into a report folder: demonstrations, evaluation, expansion, evaluation, figures.

``reproduce_structured`` runs the experiment of section IV for any
:class:`~kinpractice.experiments.base.TaskExperiment`:

1. the teacher demonstrates at the experiment's demonstration queries (the
   paper: 8 pouring movements, 4 glass positions x 2 volumes);
2. generalization alone is evaluated at in-between test queries (Fig. 5, left);
3. the database grows by ``n_new`` practised movements (section III);
4. generalization is evaluated again at the same queries (Fig. 5, right),
   and both evaluations are repeated with the other generalization method
   (GPR / LWR) for comparison;
5. Figs. 3-6 are drawn and ``summary.json`` is written.

Everything lands in ``out_dir``: ``knowledge.db`` (the expanded database),
``summary.json``, ``figures/fig{3,4,5,6}_*.png`` and ``report.html`` (the
paper's numbers beside ours and the figures, one self-contained page). Resumable: demonstrations
already in the database are kept, the expansion continues from its state,
and finished evaluations are kept in the database's state table (keyed by
their inputs), so a rerun after Ctrl-C repeats no finished rollout.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

from kinpractice.experiments.demonstrations import record_demonstrations
from kinpractice.experiments.evaluation import GENERALIZERS, evaluate_generalization, make_generalizer, spread_over_trials
from kinpractice.experiments.practice import as_stored

__all__ = ["fit_on_sources", "record_demonstrations", "reproduce_structured", "DATABASE_NAME", "SUMMARY_NAME"]

DATABASE_NAME = "knowledge.db"
SUMMARY_NAME = "summary.json"
RUN = "reproduce"

logger = logging.getLogger(__name__)


def _log(message: str, quiet: bool) -> None:
    if not quiet:
        logger.info(message)


def _cached_evaluation(kb, key: str, inputs: dict, compute) -> dict:
    """``compute()`` unless the state table holds a result for the same ``inputs`` under ``key``."""
    stored = kb.get_state(key)
    if stored is not None and stored.get("inputs") == inputs:
        return stored["result"]
    result = compute()
    kb.set_state(key, {"inputs": inputs, "result": result})
    return result


def fit_on_sources(method: str, kb, task_name: str, sources=("demonstration", "practice"), options=None):
    """A generalizer fitted to the movements of ``task_name`` in ``kb`` whose source is in ``sources``.

    ``options``: its constructor arguments (the task's ``generalizer_options(method)``).

    Returns ``(generalizer, ids)``; ``ids`` are the movements it was fitted to.
    """
    from kinpractice.learn import dmp_from_movement

    movements = [mv for mv in kb.movements(task_name, with_trajectory=False) if mv.source in sources]
    if not movements:
        raise ValueError(f"{kb.path} holds no movements of {task_name!r} from {', '.join(sources)}")
    gen = make_generalizer(method, options).fit(np.array([mv.query for mv in movements]),
                                       [dmp_from_movement(mv) for mv in movements])
    return gen, sorted(mv.id for mv in movements)


def _evaluate(experiment, task, kb, method, queries, seed, backend, key, sources) -> dict:
    options = experiment.generalizer_options(method)
    gen, ids = fit_on_sources(method, kb, task.name, sources, options)
    inputs = {"method": method, "seed": int(seed), "examples": ids, "queries": np.asarray(queries).tolist()}
    if options:
        # A cached evaluation of another generalizer is not this one's.
        inputs["generalizer"] = as_stored(options)

    def compute():
        res = evaluate_generalization(task, gen, queries, metrics=experiment.metrics, seed=seed, backend=backend)
        return {**res, "examples": len(ids)}

    return _cached_evaluation(kb, key, inputs, compute)


def reproduce_structured(
    experiment,
    out_dir,
    *,
    n_new: int = 40,
    quick: bool = False,
    seed: int = 0,
    method: str = "gpr",
    config=None,
    backend: str = "process",
    workers: int | None = None,
    progress: bool | None = None,
    quiet: bool = False,
    callback=None,
    demos_from=None,
    test_trials: int = 1,
) -> dict:
    """Run the structured-exploration paper's experiment for ``experiment`` and write the report folder ``out_dir``.

    Parameters
    ----------
    experiment : TaskExperiment
        The task's experiment pieces.
    out_dir : path
        Report folder (created; reused when it holds an earlier run).
    n_new : int
        Movements to add by practice (the paper: 40).
    quick : bool
        Fewer test queries (``experiment.test_queries(..., quick=True)``).
    seed : int
        Seed of the demonstrations, the expansion and the evaluations.
    method : {'gpr', 'lwr'}
        Generalization method.
    config : StructuredSearchConfig, optional
        Search hyperparameters; the experiment's when None.
    backend, workers
        Where rollouts run (see :func:`kinpractice.learn.make_backend`).
    progress : bool, optional
        Progress bar of the expansion (None: when stderr is a terminal).
    quiet : bool
        No step messages on stderr.
    callback : callable, optional
        Passed to the expansion (every ExpansionProgress).
    demos_from : path, optional
        A knowledge database whose demonstrations of the task are copied into
        the report's database (when it has none yet) instead of recording
        new ones, e.g. one written by ``kinpractice record``.
    test_trials : int
        Trials of every test query at each evaluation. The first (run seed
        ``seed``) is the one ``before`` and ``after`` report, one execution per
        test query as in the paper; with more, trial ``k`` uses the run seed
        ``seed + k`` (as ``kinpractice evaluate --seed SEED+k``) and the summary's
        ``test_trials`` holds the mean and std over the trials of each trial's
        mean, per generalizer and stage. A task whose trials vary (pouring's
        glass, liquid and grasp) measures in one trial that trial's spill.

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    from kinpractice.experiments.practice import practice
    from kinpractice.knowledge import KnowledgeBase
    from kinpractice.learn import make_backend

    start = time.perf_counter()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    if int(n_new) != n_new or n_new < 1:
        raise ValueError(f"the number of new movements must be a positive integer, got {n_new!r}")
    if isinstance(test_trials, bool) or int(test_trials) != test_trials or test_trials < 1:
        raise ValueError(f"test_trials must be a positive integer (trials per test query), got {test_trials!r}")
    cfg = config if config is not None else experiment.search_config()
    cfg.validate()
    out.mkdir(parents=True, exist_ok=True)
    task = experiment.make_task()
    runner = make_backend(backend, workers)
    try:
        with KnowledgeBase(out / DATABASE_NAME, create=True) as kb:
            _check_same_reproduction(kb, task.name, out, n_new, method, seed, cfg,
                                     experiment.generalizer_options(method))
            _check_same_conditions(kb, task.name, out, experiment.sensor_description(task), cfg.acceptance)
            _log(f"[1/5] demonstrations of {task.name} into {out / DATABASE_NAME}", quiet)
            if demos_from is not None and kb.count(task.name, "demonstration") == 0:
                with KnowledgeBase(demos_from, readonly=True) as src:
                    copied = src.movements(task.name, "demonstration")
                if not copied:
                    raise ValueError(f"{demos_from} holds no demonstrations of {task.name!r}")
                kb.add_many(copied)
            demo_ids = record_demonstrations(experiment, task, kb, seed=seed, quiet=quiet, backend=runner)
            demo_queries = kb.queries(task.name, "demonstration")
            # Test queries away from the demonstrations and from every point practice will add.
            from kinpractice.learn.expansion import planned_design

            design = planned_design(task, kb, n_new, seed, run=RUN)
            test_queries = experiment.test_queries(task, demo_queries, quick=quick, avoid=design)
            _log(f"[2/5] generalization from {len(demo_ids)} demonstrations at {len(test_queries)} test queries",
                 quiet)
            before = _evaluate(experiment, task, kb, method, test_queries, seed, runner, f"{RUN}:evaluation:before",
                               ("demonstration",))
            _log(f"[3/5] practice: {n_new} new query points", quiet)
            expansion = practice(experiment, task, kb, n_new, method=method, config=cfg, seed=seed, backend=runner,
                                 run=RUN, progress=progress, callback=callback)
            n_examples = kb.count(task.name, "demonstration") + kb.count(task.name, "practice")
            _log(f"[4/5] generalization from {n_examples} example movements at the same test queries", quiet)
            after = _evaluate(experiment, task, kb, method, test_queries, seed, runner, f"{RUN}:evaluation:after",
                              ("demonstration", "practice"))
            # The other generalization method on the same databases and queries: the examples a
            # practice run adds may suit one better than the other.
            others = {}
            for other in (m for m in GENERALIZERS if m != method):
                others[other] = {
                    "before": _evaluate(experiment, task, kb, other, test_queries, seed, runner,
                                        f"{RUN}:evaluation:before:{other}", ("demonstration",)),
                    "after": _evaluate(experiment, task, kb, other, test_queries, seed, runner,
                                       f"{RUN}:evaluation:after:{other}", ("demonstration", "practice")),
                }
            trials = None
            if test_trials > 1:
                _log(f"      {test_trials - 1} more trials of every test query", quiet)
                trials = _trial_means(experiment, task, kb, test_queries, seed, runner, int(test_trials),
                                      {method: {"before": before, "after": after}, **others}, method)
            _log("[5/5] figures", quiet)
            figures = _figures(experiment, task, kb, method, test_queries, before, after, out / "figures")
    finally:
        runner.close()
    summary = _summary(experiment, task, seed, method, quick, n_new, cfg, len(demo_ids), test_queries, before,
                       after, expansion, figures, time.perf_counter() - start)
    if trials is not None:
        summary["test_trials"] = trials
    summary["sensors"] = experiment.sensor_description(task)
    summary["physics"] = experiment.physics_description(task)
    summary["other_generalizers"] = {
        m: {w: {"examples": r["examples"], "mean": r["mean"], "failures": r["failures"]} for w, r in ev.items()}
        for m, ev in others.items()}
    tmp = out / (SUMMARY_NAME + ".tmp")
    tmp.write_text(json.dumps(summary, indent=1) + "\n")
    tmp.replace(out / SUMMARY_NAME)
    from kinpractice.experiments.report import REPORT_NAME, write_report

    write_report(summary, summary["figures"], out / REPORT_NAME)
    return summary


def _trial_means(experiment, task, kb, test_queries, seed, runner, n_trials, first: dict, method: str) -> dict:
    """Trials 1 .. n_trials - 1 beside the first (``first``: generalizer -> stage -> evaluation) and, per
    generalizer and stage, the mean and sample std over all trials of each trial's mean."""
    seeds = [int(seed) + k for k in range(n_trials)]
    out = {"seeds": seeds, "what": "per trial the mean over the test queries; then the mean and sample std of "
                                   "those over the trials (trial k: run seed seed + k)"}
    for name, stages in first.items():
        # Cache keys beside the first trial's (the other generalizer's carry its name).
        suffix = "" if name == method else f":{name}"
        out[name] = {}
        for stage, sources in (("before", ("demonstration",)), ("after", ("demonstration", "practice"))):
            per_trial = [stages[stage]["mean"]] + [
                _evaluate(experiment, task, kb, name, test_queries, s, runner,
                          f"{RUN}:evaluation:{stage}{suffix}:seed-{s}", sources)["mean"] for s in seeds[1:]]
            mean, std = spread_over_trials(per_trial)
            out[name][stage] = {"mean": mean, "std": std, "per_trial": per_trial}
    return out


def _check_same_reproduction(kb, task_name, out, n_new, method, seed, cfg, generalizer_options) -> None:
    from kinpractice.experiments.practice import options_key, run_options

    recorded = kb.get_state(options_key(RUN, task_name))
    asked = run_options(n_new, method, seed, cfg, generalizer_options)
    if recorded is not None and recorded != asked:
        raise ValueError(
            f"{out} holds a reproduction run with {recorded}; this one asks for {asked}. Rerun with the "
            "same options to continue it, or give another --out folder"
        )


def _check_same_conditions(kb, task_name, out, sensors, acceptance) -> None:
    """Refuse to continue a report folder under another sensor model or acceptance mode."""
    key = f"{RUN}:conditions:{task_name}"
    asked = {"sensors": sensors, "acceptance": acceptance}
    recorded = kb.get_state(key)
    if recorded is None:
        kb.set_state(key, asked)
    elif recorded != asked:
        raise ValueError(
            f"{out} holds a reproduction run with sensors {(recorded.get('sensors') or {}).get('name')!r} and "
            f"acceptance {recorded.get('acceptance')!r}; this one asks for {(sensors or {}).get('name')!r} and "
            f"{acceptance!r}. Give another --out folder"
        )


def _figures(experiment, task, kb, method, test_queries, before, after, fig_dir) -> dict:
    from kinpractice.experiments import figures

    fig_dir.mkdir(parents=True, exist_ok=True)
    demos = kb.movements(task.name, "demonstration")
    learned = [mv for mv in kb.movements(task.name, "practice") if mv.extra.get("run") == RUN]
    gen, _ = fit_on_sources(method, kb, task.name, options=experiment.generalizer_options(method))
    paths = {}
    paths["fig3"] = figures.fig3_joint_trajectories(demos, learned, task.query_space, fig_dir / "fig3_joint_trajectories.png")
    cart = figures.fig4_cartesian_paths(demos, learned, experiment.cartesian_path, fig_dir / "fig4_cartesian_paths.png")
    if cart is not None:
        paths["fig4"] = cart
    paths["fig5"] = figures.fig5_rewards(test_queries, before, after, kb.queries(task.name, "demonstration"),
                                         task.query_space, fig_dir / "fig5_rewards.png")
    examples = demos + [mv for mv in kb.movements(task.name, "practice")]
    paths["fig6"] = figures.fig6_generalized(gen, examples, test_queries, task.query_space,
                                             fig_dir / "fig6_generalized.png")
    return {k: str(Path(v).relative_to(fig_dir.parent)) for k, v in paths.items()}


def _summary(experiment, task, seed, method, quick, n_new, cfg, n_demos, test_queries, before, after,
             expansion, figures, wall) -> dict:
    accepted = len(expansion.added_ids)
    history = expansion.history
    executions_accepted = [h["executions"] for h in history if h["accepted"]]
    return {
        "task": task.name,
        "seed": int(seed),
        "method": method,
        "quick": bool(quick),
        "units": {"reward": "1", **experiment.metric_units},
        "sizes": {"demonstrations": n_demos, "new_query_points": int(n_new), "test_queries": len(test_queries)},
        "search": {"threshold": cfg.threshold, "max_executions": cfg.max_executions, "n_rollouts": cfg.n_rollouts,
                   "n_best": cfg.n_best, "acceptance": cfg.acceptance, "jerk_tolerance": cfg.jerk_tolerance,
                   "max_reference_rms_rad": cfg.max_reference_rms_rad, "power_h": cfg.power_h,
                   "uncertainty_scaled": cfg.uncertainty_scaled, "order": cfg.order,
                   "query_noise": np.asarray(cfg.query_noise, dtype=float).tolist(),
                   "goal_noise": np.asarray(cfg.goal_noise, dtype=float).tolist(),
                   "duration_noise": cfg.duration_noise, "weight_noise": cfg.weight_noise,
                   "stop_without_reward": cfg.stop_without_reward,
                   "exploration_residual": cfg.exploration_residual,
                   "n_rollouts_close": cfg.n_rollouts_close, "close_margin": cfg.close_margin,
                   "power_memory": cfg.power_memory,
                   "reading_limits": cfg.reading_limits, "evaluation": cfg.evaluation},
        "generalizer": as_stored(experiment.generalizer_options(method)),
        "before": {"examples": before["examples"], "mean": before["mean"], "failures": before["failures"]},
        "after": {"examples": after["examples"], "mean": after["mean"], "failures": after["failures"]},
        "expansion": {
            "design_points": len(history),
            "accepted": accepted,
            "total_executions": int(expansion.total_executions),
            "executions_per_accepted": expansion.total_executions / accepted if accepted else None,
            "mean_executions_of_accepted_searches": float(np.mean(executions_accepted)) if executions_accepted else None,
            "history": history,
        },
        "test_queries": {"before": before["queries"], "after": after["queries"]},
        "paper": experiment.paper,
        "database": DATABASE_NAME,
        "figures": figures,
        "wall_time_s": round(float(wall), 2),
    }
