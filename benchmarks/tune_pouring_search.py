"""Step sizes of the pouring search, chosen on tuning seeds only; prints JSON.

For every tuning seed (>= 100, never an evaluation seed) the report folder of a finished
``kinpractice reproduce pouring --seed S`` run gives a database: its demonstrations and the first
``--practised`` movements its expansion accepted are the examples of ``G`` (GPR), and the next
``--queries`` design points of that expansion (which those examples do not contain) are the
targets. At every target each candidate configuration runs one structured search from the same
``G``, with the same seed, budget, threshold and acceptance (the task's, the paper's order);
candidates differ in the rollouts per epoch ``K``, PoWER's ``h``, the exploration's scaling by
the GPR's predictive std, and a factor on every exploration std (query, goal, duration, weights; ``bench_practice.scaled``). A search that is not accepted counts the whole budget.

Reported per candidate: mean executions, successes, and the paired difference to the task's
current configuration with a 95 % t-interval over the (seed, target) pairs.

Usage::

    python benchmarks/tune_pouring_search.py RUN_DIR [RUN_DIR ...] --practised 10 --queries 12
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from bench_practice import scaled

from kinpractice.experiments.pipeline import DATABASE_NAME, RUN
from kinpractice.generalize import GPRGeneralizer
from kinpractice.knowledge import KnowledgeBase
from kinpractice.latent.paired import paired_difference
from kinpractice.learn import dmp_from_movement, make_backend, rollout_seed, structured_search
from kinpractice.tasks.pouring.spec import PouringSpec

#: name: (overrides of the task's search configuration, factor on every exploration std); the first
#: one chosen is the reference of the paired differences.
CANDIDATES = {
    "K4": ({"n_rollouts": 4}, 1.0),
    "K3": ({"n_rollouts": 3}, 1.0),
    "K2": ({"n_rollouts": 2}, 1.0),
    "K3-half": ({"n_rollouts": 3}, 0.5),
    "K3-double": ({"n_rollouts": 3}, 2.0),
    "K4-h3": ({"n_rollouts": 4, "power_h": 3.0}, 1.0),
    "K2-h3": ({"n_rollouts": 2, "power_h": 3.0}, 1.0),
    "K2-double": ({"n_rollouts": 2}, 2.0),
    "K4-unc": ({"n_rollouts": 4, "uncertainty_scaled": True}, 1.0),
    "K2-unc": ({"n_rollouts": 2, "uncertainty_scaled": True}, 1.0),
    "K4-query-only": ({"n_rollouts": 4, "goal_noise": 0.0, "duration_noise": 0.0}, 1.0),
    "K2-query-only": ({"n_rollouts": 2, "goal_noise": 0.0, "duration_noise": 0.0}, 1.0),
    "K4-goal-half": ({"n_rollouts": 4, "goal_noise": 0.005}, 1.0),
}
DEFAULT_CANDIDATES = ("K4", "K3", "K2", "K3-half", "K3-double")


def examples_and_targets(run_dir: Path, task_name: str, n_practised: int, n_queries: int):
    with KnowledgeBase(run_dir / DATABASE_NAME, readonly=True) as kb:
        state = kb.get_state(f"{RUN}:{task_name}")
        if state is None:
            raise SystemExit(f"{run_dir} holds no expansion run; run `kinpractice reproduce pouring` into it first")
        demos = kb.movements(task_name, "demonstration", with_trajectory=False)
        practised = sorted((mv for mv in kb.movements(task_name, "practice", with_trajectory=False)
                            if mv.extra.get("run") == RUN), key=lambda mv: mv.id)
        seed = int(state["seed"])
    history = state["history"]
    used = practised[:n_practised]
    used_index = {mv.extra["design_index"] for mv in used}
    last = max((i for i, e in enumerate(history) if e["index"] in used_index), default=-1)
    targets = [np.array(e["query"]) for e in history[last + 1:]][:n_queries]
    if len(targets) < n_queries:
        raise SystemExit(f"{run_dir}: only {len(targets)} design points after the first {n_practised} accepted")
    examples = demos + used
    return seed, examples, targets


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="report folders of reproduce runs on tuning seeds (>= 100)")
    ap.add_argument("--practised", type=int, default=10, help="accepted movements of each run used as examples")
    ap.add_argument("--queries", type=int, default=12, help="design points after them used as targets")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    ap.add_argument("--candidates", nargs="+", choices=sorted(CANDIDATES), default=list(DEFAULT_CANDIDATES),
                    help="configurations to compare; the first is the reference (default: %(default)s)")
    args = ap.parse_args(argv)
    chosen = {name: CANDIDATES[name] for name in args.candidates}
    reference = args.candidates[0]
    spec = PouringSpec()
    task = spec.make_task()
    base = spec.search_config()
    t0 = time.perf_counter()
    runner = make_backend("process", args.workers)
    executions = {name: [] for name in chosen}
    accepted = {name: 0 for name in chosen}
    try:
        for run_dir in args.runs:
            seed, examples, targets = examples_and_targets(run_dir, task.name, args.practised, args.queries)
            if seed < 100:
                raise SystemExit(f"{run_dir} is a run of seed {seed}; tune on seeds >= 100 only")
            gen = GPRGeneralizer(**spec.generalizer_options("gpr")).fit(np.array([mv.query for mv in examples]),
                                       [dmp_from_movement(mv) for mv in examples])
            for j, q in enumerate(targets):
                for name, (overrides, factor) in chosen.items():
                    cfg = scaled(replace(base, **overrides), factor)
                    res = structured_search(task, gen, q, config=cfg, seed=rollout_seed(seed, 7000 + j),
                                            backend=runner)
                    executions[name].append(res.executions if res.accepted else cfg.max_executions)
                    accepted[name] += int(res.accepted)
                print(f"seed {seed} target {j}: " + ", ".join(f"{n} {executions[n][-1]}" for n in chosen),
                      file=sys.stderr, flush=True)
    finally:
        runner.close()
    ref = np.array(executions[reference], dtype=float)
    out = {"benchmark": "tune_pouring_search", "runs": [str(r) for r in args.runs], "practised": args.practised,
           "queries_per_run": args.queries, "budget": base.max_executions, "threshold": base.threshold,
           "acceptance": base.acceptance, "sensors": spec.sensors, "candidates": {}}
    for name, (overrides, factor) in chosen.items():
        x = np.array(executions[name], dtype=float)
        d = paired_difference(x, ref)
        out["candidates"][name] = {
            "overrides": overrides, "exploration_factor": factor, "executions": x.tolist(),
            "mean": float(x.mean()), "std": float(x.std(ddof=1)), "accepted": accepted[name], "searches": len(x),
            "minus_" + reference: {"mean": d["mean"], "ci95": [d["ci_low"], d["ci_high"]]},
        }
    out["wall_time_s"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(out, indent=1)
    if args.out is not None:
        args.out.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
