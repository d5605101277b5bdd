"""The autoencoder paper end to end into a report folder, on any task with a latent setup.

:func:`reproduce_latent` runs

1. :func:`~kinpractice.experiments.latent_collect.collect_rollouts` into ``rollouts.db``:
   PoWER at ``n_targets`` targets, every roll-out stored; reported: targets learned
   (counting only targets whose first throw missed by more than ``must_learn_error``),
   failures by reason, the PCA spectrum of the standardized stored vectors;
2. :func:`~kinpractice.experiments.latent_study.study_autoencoder` into ``study/``
   (Fig. 3: test throws from held-out targets, ``study_seeds`` training seeds, PCA and the
   mean throw beside the autoencoder, where the error settles);
3. the comparison model (the paper: L = 4 trained on 200 throws) into ``model_L{L}_n{n}.npz``;
4. :func:`~kinpractice.experiments.latent_tuning.tune_steps`: each space's exploration step
   tuned by the same grid and budget at tuning targets with the tuning seed (``100 + seed``),
   disjoint from the evaluation; the landing spread of every grid step, and the latent step
   whose spread matches the tuned parameter-space step's (``tuning/``);
5. the evaluation at fresh targets (seed ``seed``): per reward system the cases ``latent``
   and ``cdmp`` at their tuned steps and ``latent_spread_matched``; the paired differences
   (same target and run seed) latent - cdmp with 95 % t-intervals (``learning/``);
6. ``fig4_error_curves.png``, ``fig5_first_hit.png``, ``summary.json`` and ``report.html``.

Resumable: the database continues its schedule, a study / model / case whose
settings match the request is read back instead of recomputed, so a rerun
after Ctrl-C repeats only unfinished work. Settings that differ from what the
folder holds raise ValueError (use another folder).

:func:`run_reproduction` is the entry point of ``kinpractice reproduce throwing``.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable


logger = logging.getLogger(__name__)

__all__ = ["ReproduceSizes", "FULL", "QUICK", "reproduce_latent", "run_reproduction", "DATABASE_NAME",
           "SUMMARY_NAME", "PAPER", "CASES", "paired_differences"]

DATABASE_NAME = "rollouts.db"
SUMMARY_NAME = "summary.json"
#: Evaluation cases: (name, search space). ``latent_spread_matched`` searches latent space with
#: the step whose landing spread equals the tuned parameter-space step's.
CASES = (("latent", "latent"), ("cdmp", "cdmp"), ("latent_spread_matched", "latent"))
#: Version of the protocol's records; part of the cache keys so changed code never reuses old results.
PROTOCOL_VERSION = 1

PAPER = {
    "source": "Loncarevic et al., learning in the latent space of a deep autoencoder (throwing), sections 4-5",
    "study": "reconstruction error settles for databases above 200 throws and L above 4",
    "comparison_model": {"latent_dim": 4, "training_throws": 200},
    "runs_per_case": 25,
    "claim": "latent space converges faster than CDMP space for every reward system",
}


@dataclass(frozen=True)
class ReproduceSizes:
    """Sizes of one reproduction (``FULL`` is the paper's, ``QUICK`` runs in minutes).

    ``n_targets`` x the collection's iterations per target is the database; the study holds
    out whole targets (at least ``n_test`` throws) and trains on the rest.
    """

    database_sizes: tuple[int, ...] = (25, 50, 100, 200, 400, 800)
    latent_sizes: tuple[int, ...] = tuple(range(2, 11))
    n_test: int = 100
    training: dict = field(default_factory=lambda: {"max_epochs": 2000, "patience": 100, "val_fraction": 0.2,
                                                    "batch_size": 32, "lr": 1e-3})
    model_latent_dim: int = 4
    model_training_throws: int = 200
    n_runs: int = 25
    n_iterations: int = 40
    n_targets: int = 48
    study_seeds: tuple[int, ...] = (0, 1, 2)
    # Wide enough that the chosen step lies inside the grid on the throwing task: 4 was the
    # largest factor of a narrower grid and both spaces chose it (seed-100 tuning targets).
    tuning_factors: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
    tuning_runs: int = 8
    tuning_iterations: int = 20
    spread_samples: int = 16
    must_learn_error: float = 0.2

    def n_rollouts(self, iterations_per_target: int) -> int:
        return int(self.n_targets) * int(iterations_per_target)


FULL = ReproduceSizes()
QUICK = ReproduceSizes(database_sizes=(25, 50, 100, 200), latent_sizes=(2, 4, 6), n_test=45,
                       training={"max_epochs": 300, "patience": 30, "val_fraction": 0.2, "batch_size": 32, "lr": 1e-3},
                       model_training_throws=100, n_runs=8, n_iterations=20, n_targets=24,
                       tuning_factors=(0.5, 1.0, 2.0, 4.0, 8.0), tuning_runs=4, tuning_iterations=15, spread_samples=8)


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path} is not a readable JSON file ({exc}); delete it to recompute") from None


def write_json(path: Path, data) -> None:
    """Write ``data`` as JSON atomically: an interrupted write never leaves half a file behind."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)


def paired_differences(cases: dict[str, dict[str, Any]], budget: int, reference: str = "cdmp") -> dict[str, Any]:
    """Per reward system, each case minus ``reference`` in roll-outs to the first success (misses as
    ``budget + 1``), paired over the runs (same target and run seed): :func:`~kinpractice.latent.paired.paired_difference`."""
    from kinpractice.latent.paired import censored_first_hits, paired_difference

    out: dict[str, Any] = {}
    ref = cases.get(reference, {})
    for name, per in cases.items():
        if name == reference:
            continue
        for reward, case in per.items():
            if reward not in ref:
                continue
            if case["targets"] != ref[reward]["targets"]:
                raise ValueError(f"cases {name} and {reference} ({reward}) ran at different targets; cannot pair them")
            a = censored_first_hits(case["first_hit"], budget)
            b = censored_first_hits(ref[reward]["first_hit"], budget)
            out.setdefault(reward, {})[f"{name}_minus_{reference}"] = paired_difference(a, b)
    return out


def _study_rows(table: dict[str, Any]) -> list[dict[str, Any]]:
    keys = ("model", "database_size", "latent_dim", "position_mse_m2", "position_mse_m2_std", "orientation_mse_rad2",
            "orientation_mse_rad2_std")
    rows = [{k: r.get(k) for k in keys} for r in table["rows"]]
    rows += [{"model": "mean_throw", "database_size": b["database_size"], "latent_dim": 0,
              **{k: b.get(k) for k in keys[3:]}} for b in table.get("mean_throw", [])]
    return rows


def reproduce_latent(
    setup,
    out_dir,
    sizes: ReproduceSizes = FULL,
    collect=None,
    learning=None,
    backend=None,
    progress: Callable[[str, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run the autoencoder paper's pipeline on ``setup``'s task into ``out_dir`` and return the summary.

    Parameters
    ----------
    setup : LatentSetup
    sizes : ReproduceSizes
    collect : CollectConfig or None
        Collection settings (default :class:`~kinpractice.experiments.latent_collect.CollectConfig`).
    learning : LearningConfig or None
        Evaluation settings (their steps are the tuning's base steps); ``n_runs`` and
        ``n_iterations`` are taken from ``sizes``.
    backend : object with ``map_execute`` or None
    progress : callable or None
        ``progress(stage, info)`` with stage ``collect``, ``study``, ``tune``, ``learn``.
    """
    from kinpractice.experiments.latent_collect import (CollectConfig, collect_rollouts, collected_groups,
                                                        collected_outcome_points, collected_vectors,
                                                        collection_convergence, start_movement)
    from kinpractice.experiments.latent_figures import plot_error_curves, plot_first_hit
    from kinpractice.experiments.latent_learn import (LEARNER_VERSION, LearningConfig, draw_test_targets,
                                                      latent_coverage, run_case, summarize_case)
    from kinpractice.experiments.latent_study import (load_latent_model, pca_spectrum, study_autoencoder,
                                                      train_latent_model)
    from kinpractice.experiments.latent_tuning import (TuningConfig, landing_spread, scaled_learning,
                                                       spread_matched_factor, step_of, tune_steps, tuning_targets)
    from kinpractice.knowledge import KnowledgeBase

    t_start = time.monotonic()
    times: dict[str, float] = {}
    collect = (collect or CollectConfig()).resolved(setup)
    learning = replace(learning or LearningConfig(seed=collect.seed), n_runs=sizes.n_runs,
                       n_iterations=sizes.n_iterations).resolved(setup)
    tuning = TuningConfig(factors=tuple(sizes.tuning_factors), n_runs=sizes.tuning_runs,
                          n_iterations=sizes.tuning_iterations, seed=100 + int(learning.seed),
                          spread_samples=sizes.spread_samples).validate()
    if sizes.n_targets % collect.batch_targets:
        raise ValueError(f"the collection learns {collect.batch_targets} targets in lockstep; {sizes.n_targets} "
                         "targets is not a multiple of that, so the last targets would get fewer roll-outs")
    n_rollouts = sizes.n_rollouts(collect.iterations_per_target)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)

    def report(stage):
        return None if progress is None else (lambda info: progress(stage, info))

    def lap(name, t0):
        times[name] = time.monotonic() - t0

    with KnowledgeBase(out / DATABASE_NAME, create=True) as kb:
        t0 = time.monotonic()
        logger.info("1/5 collecting %d rollouts (%d targets) into %s", n_rollouts, sizes.n_targets,
                    out / DATABASE_NAME)
        collection = collect_rollouts(setup, kb, n_rollouts, collect, backend=backend, progress=report("collect"))
        reference = start_movement(setup, kb, seed=collect.seed)
        thetas, queries, layout = collected_vectors(kb, setup.name)
        outcomes = collected_outcome_points(setup, kb)
        groups = collected_groups(kb, setup.name)
        convergence = collection_convergence(setup, kb, must_learn_error=sizes.must_learn_error)
        thetas, queries, outcomes, groups = (a[:n_rollouts] for a in (thetas, queries, outcomes, groups))
        spectrum = pca_spectrum(thetas)
        lap("collect_s", t0)

        # 2. study
        t0 = time.monotonic()
        study_dir = out / "study"
        request = {"database_sizes": sorted(set(sizes.database_sizes)),
                   "latent_sizes": sorted(set(sizes.latent_sizes)), "n_test_requested": sizes.n_test,
                   "seed": collect.seed, "n_examples": int(len(thetas)), "training": dict(sizes.training),
                   "training_seeds": [int(s) for s in sizes.study_seeds], "split": "by group (held-out targets)"}
        table = None
        if (study_dir / "study.json").exists():
            old = _read_json(study_dir / "study.json")
            if old.get("format_request") == request:
                table = old
        if table is None:
            logger.info("2/5 autoencoder study: %d database sizes x %d latent sizes x %d seeds (+ PCA, mean throw)",
                        len(request["database_sizes"]), len(request["latent_sizes"]), len(sizes.study_seeds))
            table = study_autoencoder(setup, thetas, layout, study_dir, request["database_sizes"],
                                      request["latent_sizes"], n_test=sizes.n_test, seed=collect.seed,
                                      training=dict(sizes.training), progress=report("study"), groups=groups,
                                      training_seeds=sizes.study_seeds)
            table["format_request"] = request
            write_json(study_dir / "study.json", table)
        lap("study_s", t0)

        # 3. model
        t0 = time.monotonic()
        L, n_train = sizes.model_latent_dim, sizes.model_training_throws
        model_path = out / f"model_L{L}_n{n_train}.npz"
        if model_path.exists():
            model = load_latent_model(model_path, thetas.shape[1])
            if model.latent_dim != L:
                raise ValueError(f"{model_path} has latent size {model.latent_dim}, expected {L}; delete it to "
                                 "retrain")
        else:
            logger.info("3/5 training the comparison autoencoder (L=%d, %d movements)", L, n_train)
            model = train_latent_model(setup, thetas, L, n_train, seed=collect.seed, training=dict(sizes.training))
            tmp = model_path.with_suffix(".tmp.npz")
            model.save(tmp)
            tmp.replace(model_path)
        lap("model_s", t0)

        # 4. tuning on targets and seeds disjoint from the evaluation's
        t0 = time.monotonic()
        targets = draw_test_targets(setup, learning, queries, reference, outcomes)
        tune_targets = tuning_targets(setup, learning, tuning, queries, targets, reference, outcomes)
        tune_dir = out / "tuning"
        tune_dir.mkdir(exist_ok=True)
        key_base = {"model": model_path.name, "task": setup.name, "learner": LEARNER_VERSION,
                    "protocol": PROTOCOL_VERSION}
        tune_key = {**key_base, "learning": learning.to_json(), "tuning": tuning.to_json(),
                    "targets": tune_targets.tolist()}

        def tune_cache(space, f):
            p = tune_dir / f"{space}_x{f:g}.json"
            if not p.exists():
                return None
            data = _read_json(p)
            return data["record"] if data.get("key") == tune_key else None

        def tune_store(space, f, record):
            write_json(tune_dir / f"{space}_x{f:g}.json", {"key": tune_key, "record": record})

        logger.info("4/5 tuning: %d steps x 2 spaces x %d runs x %d rollouts", len(tuning.factors), tuning.n_runs,
                    tuning.n_iterations)
        tuned = tune_steps(setup, kb, model, learning, tuning, tune_targets, targets, backend=backend,
                           progress=report("tune"), cache=tune_cache, store=tune_store)
        query0 = targets[0]  # where the basket stands while the spread is measured; it does not move the throw
        spread_path = tune_dir / "spread.json"
        spreads = None
        if spread_path.exists():
            data = _read_json(spread_path)
            spreads = data["record"] if data.get("key") == tune_key else None
        if spreads is None:
            # The spread is cheap beside a learning run, so it is also measured two octaves beyond
            # the tuning grid on each side: the latent step matching the CDMP spread may lie outside it.
            lo, hi = min(tuning.factors), max(tuning.factors)
            spread_factors = sorted({*tuning.factors, lo / 4, lo / 2, hi * 2, hi * 4})
            spreads = {space: [landing_spread(setup, kb, model, learning, space, f, reference, query0,
                                              tuning.spread_samples, tuning.seed, backend=backend)
                               for f in spread_factors] for space in ("latent", "cdmp")}
            write_json(spread_path, {"key": tune_key, "record": spreads})
        cdmp_factor = tuned["spaces"]["cdmp"]["chosen_factor"]
        cdmp_spread = next(s for s in spreads["cdmp"] if s["factor"] == cdmp_factor)
        try:
            matched = spread_matched_factor(spreads["latent"], cdmp_spread["median_shift"])
        except ValueError as exc:
            matched = {"factor": None, "reason": str(exc)}
        lap("tune_s", t0)

        # 5. evaluation at fresh targets
        t0 = time.monotonic()
        steps = {"latent": tuned["spaces"]["latent"]["chosen_factor"], "cdmp": cdmp_factor,
                 "latent_spread_matched": matched["factor"]}
        learn_dir = out / "learning"
        learn_dir.mkdir(exist_ok=True)
        rewards = list(setup.rewards)
        cases: dict[str, dict[str, Any]] = {}
        configs: dict[str, Any] = {}
        for name, space in CASES:
            if steps[name] is None:
                continue
            cfg = scaled_learning(learning, space, steps[name])
            configs[name] = {"factor": steps[name], "step": step_of(cfg, space)}
            key = {**key_base, "config": cfg.to_json(), "targets": targets.tolist()}
            for reward in rewards:
                p = learn_dir / f"{name}_{reward}.json"
                record = None
                if p.exists():
                    data = _read_json(p)
                    record = data["record"] if data.get("key") == key else None
                if record is None:
                    logger.info("5/5 %s / %s at step x%.3g", name, reward, steps[name])
                    record = run_case(setup, space, reward, kb, targets, cfg, model=model, backend=backend,
                                      progress=report("learn"))
                    record["case"] = name
                    write_json(p, {"key": key, "record": record})
                cases.setdefault(name, {})[reward] = record
        lap("learn_s", t0)
    result = {"cases": cases, "summary": {n: {r: summarize_case(c) for r, c in d.items()} for n, d in cases.items()}}
    paired = paired_differences(cases, learning.n_iterations)
    coverage = latent_coverage(setup, model, layout, n=16, seed=collect.seed, backend=backend)
    figures = {"fig4": plot_error_curves(result, out / "fig4_error_curves.png", setup.error_name),
               "fig5": plot_first_hit(result, out / "fig5_first_hit.png")}
    figures.update({f"fig3_{Path(f).stem}": str(study_dir / f) for f in table.get("figures", [])})
    summary = {
        "task": setup.name,
        "seeds": {"collection": collect.seed, "evaluation": learning.seed, "tuning": tuning.seed,
                  "study_training": [int(s) for s in sizes.study_seeds]},
        "sizes": {"rollouts": n_rollouts, "targets": sizes.n_targets, "database_sizes": request["database_sizes"],
                  "latent_sizes": request["latent_sizes"], "n_test": table["n_test"],
                  "model": {"latent_dim": L, "training_throws": n_train}, "runs": learning.n_runs,
                  "iterations": learning.n_iterations, "tuning": tuning.to_json()},
        "collection": {**collection, "config": collect.to_json(),
                       "failure_fraction": convergence["failure_fraction"],
                       "failures_by_reason": convergence["failures_by_reason"],
                       "must_learn_error": convergence["must_learn_error"],
                       "targets_to_learn": convergence["targets_to_learn"],
                       "targets_learned": convergence["targets_learned"],
                       "targets_with_hit": convergence["targets_with_hit"],
                       "targets_hit_in_last_5": convergence["targets_hit_in_last_5"],
                       "pca_spectrum": spectrum,
                       "per_target": convergence["targets"]},
        "study": {"split": table.get("split"), "test_targets": table.get("test_groups"), "n_test": table["n_test"],
                  "training_seeds": table.get("training_seeds"), "training_pool": table.get("training_pool"),
                  "clipped_sizes": table.get("clipped_sizes"), "table": _study_rows(table),
                  "findings": {k: v for k, v in table.get("findings", {}).items()
                               if k not in ("pca_spectrum_all_throws", "mean_throw_baseline")}},
        "tuning": {"spaces": tuned["spaces"], "reward": tuned["reward"], "seed": tuning.seed,
                   "targets": tuned["targets"], "budget_rollouts_per_space": tuned["budget_rollouts_per_space"],
                   "landing_spread": spreads, "spread_matched": matched},
        "steps": configs,
        "learning": result["summary"],
        "paired_differences": paired,
        "latent_faster_everywhere": latent_faster(result["summary"], paired),
        "latent_coverage": coverage,
        "start_outcome": None if reference.outcome_point is None else [float(v) for v in reference.outcome_point],
        "test_targets": targets.tolist(),
        "learning_config": learning.to_json(),
        "paper": PAPER,
        "database": DATABASE_NAME,
        "model": model_path.name,
        "figures": {k: str(Path(v).relative_to(out)) for k, v in figures.items()},
        "times_s": times,
        "wall_time_s": time.monotonic() - t_start,
    }
    write_json(out / SUMMARY_NAME, summary)
    from kinpractice.experiments.report import REPORT_NAME, write_report

    write_report(summary, summary["figures"], out / REPORT_NAME)
    return summary


def latent_faster(summary: dict, paired: dict | None = None) -> bool | None:
    """Whether latent space (tuned step) needed significantly fewer roll-outs to the first success (misses
    counted as budget + 1) for every reward: the 95 % interval of the paired difference below 0. Without
    paired differences: whether its mean was lower for every reward."""
    if "latent" not in summary or "cdmp" not in summary:
        return None
    if paired:
        diffs = [paired[r].get("latent_minus_cdmp") for r in summary["latent"] if r in paired]
        return bool(diffs) and all(d is not None and d["ci_high"] < 0 for d in diffs)
    key = "mean_throws_to_first_hit_misses_as_budget_plus_1"
    return all(summary["latent"][r][key] < summary["cdmp"][r][key] for r in summary["latent"] if r in summary["cdmp"])


def run_reproduction(task_name: str, options: dict[str, Any], out_dir) -> dict[str, Any]:
    """``kinpractice reproduce TASK`` for the latent pipeline: returns the summary.

    ``options``: ``quick`` (bool, :data:`QUICK` sizes instead of :data:`FULL`), ``seed``
    (int), ``backend`` (an object with ``map_execute`` or None), ``progress``
    (``progress(stage, info)`` or None), ``exploration`` (a named exploration option or None
    for the task's default).
    """
    from kinpractice.experiments.latent_collect import CollectConfig
    from kinpractice.experiments.latent_learn import LearningConfig
    from kinpractice.experiments.latent_tasks import latent_setup

    setup = latent_setup(task_name)
    seed = int(options.get("seed", 0))
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed}")
    exploration = setup.exploration(options.get("exploration", "default"))
    return reproduce_latent(setup, out_dir, QUICK if options.get("quick") else FULL,
                            collect=CollectConfig(seed=seed, exploration=exploration),
                            learning=LearningConfig(seed=seed, exploration=exploration),
                            backend=options.get("backend"), progress=options.get("progress"))
