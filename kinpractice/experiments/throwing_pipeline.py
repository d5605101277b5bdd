"""Seed B end to end into a report folder: collection, autoencoder study, learning comparison.

:func:`reproduce_throwing` runs

1. :func:`~kinpractice.experiments.throwing.collect_rollouts` into ``throws.db``
   (enough rollouts for the largest study database plus the held-out test throws);
2. :func:`~kinpractice.experiments.throwing.study_autoencoder` into ``study/``
   (Fig. 3 heat maps, PCA baseline, ``study.json``);
3. the comparison model (seed B: L = 4 trained on 200 throws) into ``model_L{L}_n{n}.npz``;
4. :func:`~kinpractice.experiments.throwing_learning.compare_spaces` -- every
   finished case is kept in ``learning/{space}_{reward}.json``;
5. ``fig4_error_curves.png``, ``fig5_first_hit.png``, ``summary.json`` and ``report.html``
   (the paper's claims beside our numbers and the figures, one self-contained page).

Resumable: the database continues its schedule, a study / model / case whose
settings match the request is read back instead of recomputed, so a rerun
after Ctrl-C repeats only unfinished work. Settings that differ from what the
folder holds raise ValueError (use another ``--out``).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["ReproduceSizes", "FULL", "QUICK", "reproduce_throwing"]

DATABASE_NAME = "throws.db"
SUMMARY_NAME = "summary.json"

SEED_B = {
    "source": "seed B (Loncarevic et al., autoencoder throwing), sections 4-5",
    "study": "reconstruction error settles for databases above 200 throws and L above 4",
    "comparison_model": {"latent_dim": 4, "training_throws": 200},
    "runs_per_case": 25,
    "claim": "latent space converges faster than CDMP space for every reward system",
}


@dataclass(frozen=True)
class ReproduceSizes:
    """Sizes of one reproduction (``FULL`` is seed B's, ``QUICK`` runs in minutes)."""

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


def _log(message: str, quiet: bool) -> None:
    if not quiet:
        print(message, file=sys.stderr, flush=True)


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path} is not a readable JSON file ({exc}); delete it to recompute") from None


def _write_json(path: Path, data) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)  # atomic: an interrupted write never leaves half a file behind


def reproduce_throwing(
    out_dir,
    task_name: str = "throwing",
    sizes: ReproduceSizes = FULL,
    collect=None,
    learning=None,
    backend=None,
    quiet: bool = True,
    progress: Callable[[str, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run seed B into ``out_dir`` (see module docstring) and return the summary.

    Parameters
    ----------
    task_name : {"throwing", "synthetic"}
    sizes : ReproduceSizes
    collect : CollectConfig or None
        Collection settings (default :class:`~kinpractice.experiments.throwing.CollectConfig`).
    learning : LearningConfig or None
        Comparison settings; ``n_runs`` and ``n_iterations`` are taken from ``sizes``.
    backend : object with ``map_execute`` or None
    progress : callable or None
        ``progress(stage, info)`` with stage ``collect``, ``study``, ``learn``.
    """
    from kinpractice.experiments.throwing import (CollectConfig, collect_rollouts, collected_landings,
                                                  collected_throws, collection_convergence, load_latent_model,
                                                  make_task, start_landing, start_throw, study_autoencoder,
                                                  train_latent_model)
    from kinpractice.experiments.throwing_figures import plot_error_curves, plot_first_hit
    from kinpractice.experiments.throwing_learning import (LEARNER_VERSION, LearningConfig, compare_spaces,
                                                           latent_coverage)
    from kinpractice.knowledge import KnowledgeBase

    t_start = time.monotonic()
    task = make_task(task_name)
    collect = (collect or CollectConfig.for_task(task_name)).validate(task)
    learning = replace(learning or LearningConfig.for_task(task_name, seed=collect.seed), n_runs=sizes.n_runs,
                       n_iterations=sizes.n_iterations).validate()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    out.mkdir(parents=True, exist_ok=True)

    def report(stage):
        return None if progress is None else (lambda info: progress(stage, info))

    with KnowledgeBase(out / DATABASE_NAME, create=True) as kb:
        _log(f"1/4 collecting {sizes.n_rollouts} rollouts into {out / DATABASE_NAME}", quiet)
        collection = collect_rollouts(task, kb, sizes.n_rollouts, collect, backend=backend, progress=report("collect"))
        theta0, tau = start_throw(task, kb, seed=collect.seed)
        thetas, queries, tau = collected_throws(kb, task.name)
        landings = collected_landings(kb, task.name)
        convergence = collection_convergence(kb, task.name)
        landing0 = start_landing(kb, task.name)
    thetas, queries, landings = thetas[: sizes.n_rollouts], queries[: sizes.n_rollouts], landings[: sizes.n_rollouts]

    # 2. study
    study_dir = out / "study"
    request = {"database_sizes": sorted(set(sizes.database_sizes)), "latent_sizes": sorted(set(sizes.latent_sizes)),
               "n_test": sizes.n_test, "seed": collect.seed, "n_examples": int(len(thetas)),
               "training": dict(sizes.training)}
    table = None
    if (study_dir / "study.json").exists():
        old = _read_json(study_dir / "study.json")
        if {k: old.get(k) for k in request} == request:
            table = old
    if table is None:
        _log(f"2/4 autoencoder study: {len(request['database_sizes'])} database sizes x "
             f"{len(request['latent_sizes'])} latent sizes (+ PCA)", quiet)
        table = study_autoencoder(thetas, tau, study_dir, request["database_sizes"], request["latent_sizes"],
                                  n_test=sizes.n_test, seed=collect.seed, training=dict(sizes.training),
                                  progress=report("study"))

    # 3. model
    L, n_train = sizes.model_latent_dim, sizes.model_training_throws
    model_path = out / f"model_L{L}_n{n_train}.npz"
    if model_path.exists():
        model = load_latent_model(model_path)
        if model.latent_dim != L:
            raise ValueError(f"{model_path} has latent size {model.latent_dim}, expected {L}; delete it to retrain")
    else:
        _log(f"3/4 training the comparison autoencoder (L={L}, {n_train} throws)", quiet)
        model = train_latent_model(thetas, L, n_train, seed=collect.seed, training=dict(sizes.training))
        tmp = model_path.with_suffix(".tmp.npz")
        model.save(tmp)
        tmp.replace(model_path)

    # 4. learning comparison
    learn_dir = out / "learning"
    learn_dir.mkdir(exist_ok=True)
    key = {"config": learning.to_json(), "model": model_path.name, "task": task.name, "learner": LEARNER_VERSION}

    def cache(space, reward):
        p = learn_dir / f"{space}_{reward}.json"
        if not p.exists():
            return None
        data = _read_json(p)
        return data["record"] if data.get("key") == key else None

    def store(space, reward, record):
        _write_json(learn_dir / f"{space}_{reward}.json", {"key": key, "record": record})
        _log(f"   finished {space} / {reward}", quiet)

    _log(f"4/4 learning comparison: 2 spaces x 3 rewards x {learning.n_runs} runs x {learning.n_iterations} throws",
         quiet)
    result = compare_spaces(task, theta0, tau, model, learning, avoid_queries=queries, start_landing_xy=landing0,
                            reach_xy=landings, backend=backend,
                            progress=report("learn"), cache=cache, store=store)
    coverage = latent_coverage(task, model, tau, n=16, seed=collect.seed, backend=backend)
    figures = {"fig4": plot_error_curves(result, out / "fig4_error_curves.png"),
               "fig5": plot_first_hit(result, out / "fig5_first_hit.png")}
    figures.update({f"fig3_{Path(f).stem}": str(study_dir / f) for f in table.get("figures", [])})
    summary = {
        "task": task.name,
        "seeds": {"collection": collect.seed, "learning": learning.seed},
        "sizes": {"rollouts": sizes.n_rollouts, "database_sizes": request["database_sizes"],
                  "latent_sizes": request["latent_sizes"], "n_test": sizes.n_test,
                  "model": {"latent_dim": L, "training_throws": n_train}, "runs": learning.n_runs,
                  "iterations": learning.n_iterations},
        "collection": {**collection, "config": collect.to_json(),
                       "targets_with_hit": convergence["targets_with_hit"],
                       "targets_hit_in_last_5": convergence["targets_hit_in_last_5"],
                       "per_target": convergence["targets"]},
        "study": table.get("findings"),
        "learning": result["summary"],
        "latent_faster_everywhere": _latent_faster(result["summary"]),
        "latent_coverage": coverage,
        "start_landing_xy_m": None if landing0 is None else [float(v) for v in landing0],
        "test_targets_xy_m": [[float(q[0] * np.cos(q[1])), float(q[0] * np.sin(q[1]))] for q in result["targets"]],
        "learning_config": learning.to_json(),
        "paper": SEED_B,
        "database": DATABASE_NAME,
        "model": model_path.name,
        "figures": {k: str(Path(v).relative_to(out)) for k, v in figures.items()},
        "wall_time_s": time.monotonic() - t_start,
    }
    _write_json(out / SUMMARY_NAME, summary)
    from kinpractice.experiments.report import REPORT_NAME, write_report

    write_report(summary, summary["figures"], out / REPORT_NAME)
    return summary


def _latent_faster(summary: dict) -> bool | None:
    """Whether latent space reached its first hit in fewer throws (misses counted as budget + 1) for every reward."""
    if "latent" not in summary or "cdmp" not in summary:
        return None
    key = "mean_throws_to_first_hit_misses_as_budget_plus_1"
    return all(summary["latent"][r][key] < summary["cdmp"][r][key] for r in summary["latent"] if r in summary["cdmp"])
