"""The autoencoder paper's learning comparison as a benchmark: PoWER in latent space vs parameter space; prints JSON.

For every seed: collect a roll-out database (PoWER in the task's parameter space,
every roll-out kept), train the comparison autoencoder (L latent variables on the
first ``--train`` movements), and run ``--runs`` learning runs of ``--iterations``
roll-outs per (space, reward system) at held-out targets
(:func:`kinpractice.experiments.latent_learn.compare_spaces`). The baseline
measured in the same run is PoWER in parameter space (the paper's CDMP space).
Reported per space x reward over the seeds: mean, std and max of the per-seed
mean roll-outs to the first success (runs that succeeded), the success rate, the
mean with misses counted as ``iterations + 1``, the final task error, and the
wall time of each stage. Any task with a latent setup (``--task``: throwing,
synthetic, pouring, ...).

Usage::

    python benchmarks/bench_latent.py --quick                 # synthetic task, minutes
    python benchmarks/bench_latent.py --task throwing --quick # pybullet task, ~10 min per seed
    python benchmarks/bench_latent.py --task throwing --seeds 3 --rollouts 300 --train 200 --runs 25 --iterations 40
    python benchmarks/bench_latent.py --task throwing --reuse /tmp/latent_results/full_s0 --cdmp-exploration generic

``--reuse DIR`` takes the database, comparison model and test targets of a finished
``kinpractice reproduce throwing --out DIR`` and runs parameter-space PoWER only, with
another exploration (``--cdmp-exploration``): ``generic`` -- the task's generic Gaussian
exploration (for throwing 0.03 of the weights, 1 cm, 0.02 rad, no arm modes), ``wide`` --
the arm modes at twice the collection's size, ``collection`` -- as collected.
The latent and default parameter-space cases of that folder are the comparison.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

from kinpractice.experiments import latent_collect as C  # noqa: E402
from kinpractice.experiments.latent_learn import LearningConfig, compare_spaces  # noqa: E402
from kinpractice.experiments.latent_study import train_latent_model  # noqa: E402
from kinpractice.experiments.latent_tasks import latent_setup, latent_task_names  # noqa: E402
from kinpractice.knowledge import KnowledgeBase  # noqa: E402
from kinpractice.learn.backends import make_backend  # noqa: E402


def one_seed(args, seed: int) -> dict:
    setup = latent_setup(args.task)
    times = {}
    with tempfile.TemporaryDirectory() as tmp, make_backend(args.backend, args.workers) as backend:
        with KnowledgeBase(os.path.join(tmp, "rollouts.db"), create=True) as kb:
            t0 = time.perf_counter()
            C.collect_rollouts(setup, kb, args.rollouts, C.CollectConfig(seed=seed), backend=backend)
            times["collect_s"] = time.perf_counter() - t0
            thetas, queries, _ = C.collected_vectors(kb, setup.name)
            outcomes = C.collected_outcome_points(setup, kb)
            reference = C.start_movement(setup, kb)
            t0 = time.perf_counter()
            training = {"max_epochs": args.max_epochs, "patience": max(10, args.max_epochs // 10),
                        "val_fraction": 0.2, "batch_size": 32, "lr": 1e-3}
            model = train_latent_model(setup, thetas, args.latent_dim, args.train, seed=seed, training=training)
            times["train_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            config = LearningConfig(n_runs=args.runs, n_iterations=args.iterations, seed=seed,
                                    sigma_latent=args.sigma_latent)
            result = compare_spaces(setup, kb, model, config, avoid_queries=queries, start=reference,
                                    reach_points=outcomes, backend=backend)
            times["learn_s"] = time.perf_counter() - t0
    return {"seed": seed, "summary": result["summary"], "times": times}


def cdmp_exploration(setup, name: str):
    """The parameter-space exploration of ``--cdmp-exploration``: ``collection`` (the task's default),
    ``generic`` (its generic Gaussian, no named option), ``wide`` (the arm modes, where offered, at twice their size)."""
    if name == "collection":
        return setup.exploration()
    if name == "generic":
        return setup.exploration(None)
    base = setup.exploration("arm_modes" if "arm_modes" in setup.exploration_options else "default")
    return base.updated(modes={k: 2.0 * v for k, v in base.modes.items()})


CDMP_EXPLORATIONS = ("collection", "generic", "wide")


def reuse_folder(args) -> dict:
    """CDMP-space cases on a finished reproduction folder (same database, start throw and test targets)."""
    from kinpractice.experiments.latent_learn import run_case, summarize_case

    summary = json.loads(open(os.path.join(args.reuse, "summary.json")).read())
    setup = latent_setup(summary["task"])
    learning = summary["learning_config"]
    exploration = cdmp_exploration(setup, args.cdmp_exploration)
    config = LearningConfig(exploration=exploration, n_runs=learning["n_runs"], n_iterations=learning["n_iterations"],
                            seed=learning["seed"])
    targets = np.array(summary["test_targets"], dtype=float)
    out, t0 = {}, time.perf_counter()
    with make_backend(args.backend, args.workers) as backend, \
            KnowledgeBase(os.path.join(args.reuse, "rollouts.db"), readonly=True) as kb:
        for reward in setup.rewards:
            case = run_case(setup, "cdmp", reward, kb, targets, config, backend=backend)
            out[reward] = {"summary": summarize_case(case), "first_hit": case["first_hit"]}
    return {"benchmark": f"parameter-space PoWER with the {args.cdmp_exploration!r} exploration on {args.reuse}",
            "exploration": exploration.to_json(), "cases": out,
            "reference": {s: {r: summary["learning"][s][r] for r in summary["learning"][s]} for s in summary["learning"]},
            "wall_time_s": time.perf_counter() - t0}


def aggregate(per_seed: list[dict]) -> dict:
    out = {}
    for space in per_seed[0]["summary"]:
        for reward in per_seed[0]["summary"][space]:
            cases = [p["summary"][space][reward] for p in per_seed]
            means = [c["mean_throws_to_first_hit"] for c in cases if c["mean_throws_to_first_hit"] is not None]
            maxes = [c["max_throws_to_first_hit"] for c in cases if c["max_throws_to_first_hit"] is not None]
            cens = [c["mean_throws_to_first_hit_misses_as_budget_plus_1"] for c in cases]
            final = [c["final_error"] for c in cases if c["final_error"] is not None]
            out.setdefault(space, {})[reward] = {
                "mean_throws_to_first_hit": float(np.mean(means)) if means else None,
                "std_throws_to_first_hit": float(np.std(means)) if means else None,
                "max_throws_to_first_hit": int(max(maxes)) if maxes else None,
                "hit_rate": float(sum(c["runs_with_hit"] for c in cases) / sum(c["runs"] for c in cases)),
                "mean_throws_misses_as_budget_plus_1": float(np.mean(cens)),
                "final_error": float(np.mean(final)) if final else None,
                "error_unit": cases[0].get("error_unit"),
            }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", choices=latent_task_names(), default="synthetic")
    ap.add_argument("--quick", action="store_true", help="2 seeds, 130 rollouts, 6 runs x 20 throws")
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--rollouts", type=int, default=None)
    ap.add_argument("--train", type=int, default=None, help="throws the autoencoder trains on")
    ap.add_argument("--latent-dim", type=int, default=4)
    ap.add_argument("--max-epochs", type=int, default=None)
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--sigma-latent", type=float, default=0.35)
    ap.add_argument("--backend", default="serial")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", default=None, help="also write the JSON here")
    ap.add_argument("--reuse", default=None, help="a finished `kinpractice reproduce throwing --out` folder")
    ap.add_argument("--cdmp-exploration", choices=CDMP_EXPLORATIONS, default="generic")
    args = ap.parse_args()
    if args.reuse is not None:
        text = json.dumps(reuse_folder(args), indent=1)
        if args.out:
            with open(args.out, "w") as fh:
                fh.write(text)
        print(text)
        return
    quick = dict(seeds=2, rollouts=130, train=100, max_epochs=300, runs=6, iterations=20)
    full = dict(seeds=3, rollouts=300, train=200, max_epochs=2000, runs=25, iterations=40)
    for k, v in (quick if args.quick else full).items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    t0 = time.perf_counter()
    per_seed = [one_seed(args, s) for s in range(args.seeds)]
    report = {
        "benchmark": "the autoencoder paper's learning comparison: PoWER in latent space vs parameter space (baseline)",
        "settings": {k: getattr(args, k) for k in ("task", "seeds", "rollouts", "train", "latent_dim", "max_epochs",
                                                   "runs", "iterations", "sigma_latent", "backend")},
        "aggregate": aggregate(per_seed),
        "per_seed": per_seed,
        "wall_time_s": time.perf_counter() - t0,
    }
    text = json.dumps(report, indent=1)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
