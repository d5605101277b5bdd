"""The autoencoder paper's protocol as a benchmark: roll-out database, Fig. 3 study, tuned latent vs CDMP space; prints JSON.

For every seed, :func:`kinpractice.experiments.latent_reproduction.reproduce_latent`
(the protocol ``kinpractice reproduce TASK`` runs): collect a roll-out database
(PoWER at many targets, every roll-out kept), the reconstruction study (test
throws from held-out targets, several training seeds, PCA and the mean throw as
baselines), the comparison autoencoder, both spaces' exploration steps tuned by the
same grid and budget on tuning targets and the tuning seed 100 + seed, then the
evaluation at fresh targets: latent and CDMP space at their tuned steps and latent
space at the step matched to the CDMP landing spread, per reward system. The
baseline measured in the same run is PoWER in parameter space (the paper's CDMP
space). Reported per seed: the summary's collection, study findings, tuning and
per case x reward the mean / std / runs with a hit / failed throws, and the wall
time of each stage; over the seeds, the paired latent - CDMP differences of all
runs pooled (same target and run seed within a seed) with a 95 % t-interval.

Usage::

    python benchmarks/bench_latent.py --quick                 # synthetic task, QUICK sizes
    python benchmarks/bench_latent.py --task throwing --quick # pybullet task, QUICK sizes
    nice -n 10 python benchmarks/bench_latent.py --task throwing --seeds 1   # FULL sizes
    python benchmarks/bench_latent.py --task throwing --reuse DIR --cdmp-exploration generic

``--reuse DIR`` takes the database, comparison model and test targets of a finished
``kinpractice reproduce throwing --out DIR`` and runs parameter-space PoWER only, with
another exploration (``--cdmp-exploration``): ``generic`` -- the task's generic Gaussian
exploration, ``wide`` -- the arm modes at twice their size, ``collection`` -- as collected.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

from kinpractice.experiments import latent_collect as C  # noqa: E402
from kinpractice.experiments.latent_learn import LearningConfig  # noqa: E402
from kinpractice.experiments.latent_reproduction import FULL, QUICK, reproduce_latent  # noqa: E402
from kinpractice.experiments.latent_tasks import latent_setup, latent_task_names  # noqa: E402
from kinpractice.knowledge import KnowledgeBase  # noqa: E402
from kinpractice.latent.paired import censored_first_hits, paired_difference  # noqa: E402
from kinpractice.learn.backends import make_backend  # noqa: E402


def one_seed(args, seed: int, sizes) -> dict:
    setup = latent_setup(args.task)
    with tempfile.TemporaryDirectory() as tmp, make_backend(args.backend, args.workers) as backend:
        out = os.path.join(args.keep, f"seed{seed}") if args.keep else tmp
        t0 = time.perf_counter()
        summary = reproduce_latent(setup, out, sizes, collect=C.CollectConfig(seed=seed),
                                   learning=LearningConfig(seed=seed), backend=backend)
        wall = time.perf_counter() - t0
        cases = {}
        for name in summary["learning"]:
            for reward in summary["learning"][name]:
                with open(os.path.join(out, "learning", f"{name}_{reward}.json")) as fh:
                    rec = json.load(fh)["record"]
                cases.setdefault(name, {})[reward] = rec["first_hit"]
    keep = ("collection", "study", "tuning", "steps", "learning", "paired_differences", "times_s")
    col = {k: v for k, v in summary["collection"].items() if k != "per_target"}
    return {"seed": seed, **{k: summary[k] for k in keep if k != "collection"}, "collection": col,
            "first_hits": cases, "wall_time_s": wall}


def pooled_differences(per_seed: list[dict], budget: int) -> dict:
    """Latent-minus-CDMP over all seeds' runs (pairs stay within a seed), with a 95 % t-interval."""
    out = {}
    for name in per_seed[0]["first_hits"]:
        if name == "cdmp":
            continue
        for reward in per_seed[0]["first_hits"][name]:
            a = np.concatenate([censored_first_hits(p["first_hits"][name][reward], budget) for p in per_seed])
            b = np.concatenate([censored_first_hits(p["first_hits"]["cdmp"][reward], budget) for p in per_seed])
            out.setdefault(reward, {})[f"{name}_minus_cdmp"] = paired_difference(a, b)
    return out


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
    """Per case x reward over the seeds: mean of the per-seed means (misses as budget + 1), their spread,
    runs with a hit and failed throws summed."""
    out = {}
    key = "mean_throws_to_first_hit_misses_as_budget_plus_1"
    for name in per_seed[0]["learning"]:
        for reward in per_seed[0]["learning"][name]:
            cases = [p["learning"][name][reward] for p in per_seed]
            means = [c[key] for c in cases]
            out.setdefault(name, {})[reward] = {
                key: float(np.mean(means)), "std_over_seeds": float(np.std(means)),
                "runs_with_hit": int(sum(c["runs_with_hit"] for c in cases)), "runs": int(sum(c["runs"] for c in cases)),
                "failed_throws": int(sum(c["failed_throws"] for c in cases)),
            }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", choices=latent_task_names(), default="synthetic")
    ap.add_argument("--quick", action="store_true", help="the QUICK sizes of `kinpractice reproduce --quick`")
    ap.add_argument("--seeds", type=int, default=1, help="seeds 0..N-1 (default 1)")
    ap.add_argument("--n-runs", dest="n_runs", type=int, default=None, help="evaluation runs per case")
    ap.add_argument("--n-iterations", dest="n_iterations", type=int, default=None, help="roll-outs per run")
    ap.add_argument("--n-targets", dest="n_targets", type=int, default=None, help="targets of the collection")
    ap.add_argument("--keep", default=None, help="keep each seed's reproduction folder under this directory")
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
    sizes = QUICK if args.quick else FULL
    overrides = {k: getattr(args, k) for k in ("n_runs", "n_iterations", "n_targets") if getattr(args, k) is not None}
    sizes = replace(sizes, **overrides)
    t0 = time.perf_counter()
    per_seed = [one_seed(args, s, sizes) for s in range(args.seeds)]
    report = {
        "benchmark": "the autoencoder paper's protocol: PoWER in latent space vs parameter space (baseline), steps "
                     "tuned by one grid on disjoint tuning targets and seeds",
        "settings": {"task": args.task, "seeds": args.seeds, "quick": bool(args.quick), "backend": args.backend,
                     "sizes": {k: v for k, v in sizes.__dict__.items() if k != "training"},
                     "training": sizes.training},
        "aggregate": aggregate(per_seed),
        "paired_differences_pooled_over_seeds": pooled_differences(per_seed, sizes.n_iterations),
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
