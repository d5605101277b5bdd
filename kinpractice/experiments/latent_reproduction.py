"""The autoencoder paper end to end into a report folder, on any task with a latent setup.

:func:`reproduce_latent` runs

1. :func:`~kinpractice.experiments.latent_collect.collect_rollouts` into ``rollouts.db``
   (enough roll-outs for the largest study database plus the held-out test movements);
2. :func:`~kinpractice.experiments.latent_study.study_autoencoder` into ``study/``
   (Fig. 3 heat maps, PCA baseline, ``study.json``);
3. the comparison model (the paper: L = 4 trained on 200 throws) into ``model_L{L}_n{n}.npz``;
4. :func:`~kinpractice.experiments.latent_learn.compare_spaces` -- every
   finished case is kept in ``learning/{space}_{reward}.json``;
5. ``fig4_error_curves.png``, ``fig5_first_hit.png``, ``summary.json`` and ``report.html``
   (the paper's claims beside our numbers and the figures, one self-contained page).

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
           "SUMMARY_NAME", "PAPER"]

DATABASE_NAME = "rollouts.db"
SUMMARY_NAME = "summary.json"

PAPER = {
    "source": "Loncarevic et al., learning in the latent space of a deep autoencoder (throwing), sections 4-5",
    "study": "reconstruction error settles for databases above 200 throws and L above 4",
    "comparison_model": {"latent_dim": 4, "training_throws": 200},
    "runs_per_case": 25,
    "claim": "latent space converges faster than CDMP space for every reward system",
}


@dataclass(frozen=True)
class ReproduceSizes:
    """Sizes of one reproduction (``FULL`` is the paper's, ``QUICK`` runs in minutes)."""

    database_sizes: tuple[int, ...] = (25, 50, 100, 200, 400, 800)
    latent_sizes: tuple[int, ...] = tuple(range(2, 11))
    n_test: int = 100
    training: dict = field(default_factory=lambda: {"max_epochs": 2000, "patience": 100, "val_fraction": 0.2,
                                                    "batch_size": 32, "lr": 1e-3})
    model_latent_dim: int = 4
    model_training_throws: int = 200
    n_runs: int = 25
    n_iterations: int = 40

    @property
    def n_rollouts(self) -> int:
        return max(max(self.database_sizes), self.model_training_throws) + self.n_test


FULL = ReproduceSizes()
QUICK = ReproduceSizes(database_sizes=(25, 50, 100), latent_sizes=(2, 4, 6), n_test=30,
                       training={"max_epochs": 300, "patience": 30, "val_fraction": 0.2, "batch_size": 32, "lr": 1e-3},
                       model_training_throws=100, n_runs=6, n_iterations=20)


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
        Comparison settings; ``n_runs`` and ``n_iterations`` are taken from ``sizes``.
    backend : object with ``map_execute`` or None
    progress : callable or None
        ``progress(stage, info)`` with stage ``collect``, ``study``, ``learn``.
    """
    from kinpractice.experiments.latent_collect import (CollectConfig, collect_rollouts, collected_outcome_points,
                                                        collected_vectors, collection_convergence, start_movement)
    from kinpractice.experiments.latent_figures import plot_error_curves, plot_first_hit
    from kinpractice.experiments.latent_learn import LEARNER_VERSION, LearningConfig, compare_spaces, latent_coverage
    from kinpractice.experiments.latent_study import load_latent_model, study_autoencoder, train_latent_model
    from kinpractice.knowledge import KnowledgeBase

    t_start = time.monotonic()
    collect = (collect or CollectConfig()).resolved(setup)
    learning = replace(learning or LearningConfig(seed=collect.seed), n_runs=sizes.n_runs,
                       n_iterations=sizes.n_iterations).resolved(setup)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)

    def report(stage):
        return None if progress is None else (lambda info: progress(stage, info))

    with KnowledgeBase(out / DATABASE_NAME, create=True) as kb:
        logger.info("1/4 collecting %d rollouts into %s", sizes.n_rollouts, out / DATABASE_NAME)
        collection = collect_rollouts(setup, kb, sizes.n_rollouts, collect, backend=backend,
                                      progress=report("collect"))
        reference = start_movement(setup, kb, seed=collect.seed)
        thetas, queries, layout = collected_vectors(kb, setup.name)
        outcomes = collected_outcome_points(setup, kb)
        convergence = collection_convergence(setup, kb)
        thetas, queries, outcomes = (a[: sizes.n_rollouts] for a in (thetas, queries, outcomes))

        # 2. study
        study_dir = out / "study"
        request = {"database_sizes": sorted(set(sizes.database_sizes)),
                   "latent_sizes": sorted(set(sizes.latent_sizes)), "n_test": sizes.n_test, "seed": collect.seed,
                   "n_examples": int(len(thetas)), "training": dict(sizes.training)}
        table = None
        if (study_dir / "study.json").exists():
            old = _read_json(study_dir / "study.json")
            if {k: old.get(k) for k in request} == request:
                table = old
        if table is None:
            logger.info("2/4 autoencoder study: %d database sizes x %d latent sizes (+ PCA)",
                        len(request["database_sizes"]), len(request["latent_sizes"]))
            table = study_autoencoder(setup, thetas, layout, study_dir, request["database_sizes"],
                                      request["latent_sizes"], n_test=sizes.n_test, seed=collect.seed,
                                      training=dict(sizes.training), progress=report("study"))

        # 3. model
        L, n_train = sizes.model_latent_dim, sizes.model_training_throws
        model_path = out / f"model_L{L}_n{n_train}.npz"
        if model_path.exists():
            model = load_latent_model(model_path, thetas.shape[1])
            if model.latent_dim != L:
                raise ValueError(f"{model_path} has latent size {model.latent_dim}, expected {L}; delete it to "
                                 "retrain")
        else:
            logger.info("3/4 training the comparison autoencoder (L=%d, %d movements)", L, n_train)
            model = train_latent_model(setup, thetas, L, n_train, seed=collect.seed, training=dict(sizes.training))
            tmp = model_path.with_suffix(".tmp.npz")
            model.save(tmp)
            tmp.replace(model_path)

        # 4. learning comparison
        learn_dir = out / "learning"
        learn_dir.mkdir(exist_ok=True)
        key = {"config": learning.to_json(), "model": model_path.name, "task": setup.name,
               "learner": LEARNER_VERSION}

        def cache(space, reward):
            p = learn_dir / f"{space}_{reward}.json"
            if not p.exists():
                return None
            data = _read_json(p)
            return data["record"] if data.get("key") == key else None

        def store(space, reward, record):
            write_json(learn_dir / f"{space}_{reward}.json", {"key": key, "record": record})
            logger.info("   finished %s / %s", space, reward)

        logger.info("4/4 learning comparison: 2 spaces x %d rewards x %d runs x %d rollouts", len(setup.rewards),
                    learning.n_runs, learning.n_iterations)
        result = compare_spaces(setup, kb, model, learning, avoid_queries=queries, start=reference,
                                reach_points=outcomes, backend=backend, progress=report("learn"), cache=cache,
                                store=store)
    coverage = latent_coverage(setup, model, layout, n=16, seed=collect.seed, backend=backend)
    figures = {"fig4": plot_error_curves(result, out / "fig4_error_curves.png", setup.error_name),
               "fig5": plot_first_hit(result, out / "fig5_first_hit.png")}
    figures.update({f"fig3_{Path(f).stem}": str(study_dir / f) for f in table.get("figures", [])})
    summary = {
        "task": setup.name,
        "seeds": {"collection": collect.seed, "learning": learning.seed},
        "sizes": {"rollouts": sizes.n_rollouts, "database_sizes": request["database_sizes"],
                  "latent_sizes": request["latent_sizes"], "n_test": sizes.n_test,
                  "model": {"latent_dim": L, "training_throws": n_train}, "runs": learning.n_runs,
                  "iterations": learning.n_iterations},
        "collection": {**collection, "config": collect.to_json(),
                       "failure_fraction": collection["failures"] / max(1, collection["done"]),
                       "targets_with_hit": convergence["targets_with_hit"],
                       "targets_hit_in_last_5": convergence["targets_hit_in_last_5"],
                       "per_target": convergence["targets"]},
        "study": table.get("findings"),
        "learning": result["summary"],
        "latent_faster_everywhere": latent_faster(result["summary"]),
        "latent_coverage": coverage,
        "start_outcome": None if reference.outcome_point is None else [float(v) for v in reference.outcome_point],
        "test_targets": result["targets"],
        "learning_config": learning.to_json(),
        "paper": PAPER,
        "database": DATABASE_NAME,
        "model": model_path.name,
        "figures": {k: str(Path(v).relative_to(out)) for k, v in figures.items()},
        "wall_time_s": time.monotonic() - t_start,
    }
    write_json(out / SUMMARY_NAME, summary)
    from kinpractice.experiments.report import REPORT_NAME, write_report

    write_report(summary, summary["figures"], out / REPORT_NAME)
    return summary


def latent_faster(summary: dict) -> bool | None:
    """Whether latent space reached its first success in fewer roll-outs (misses counted as budget + 1) for every reward."""
    if "latent" not in summary or "cdmp" not in summary:
        return None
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
