"""How the pouring readings move with the constraint solver's iteration count (the speed/accuracy knob).

For each of the eight corner queries the teacher demonstrates once (seed 0,
at the first iteration count given) and the fitted DMP is executed with
every rollout seed at every iteration count, default (noisy) sensors and,
with ``--ideal``, ideal ones. Prints JSON: every rollout's reward and
readings, and per iteration count the differences to the first one (mean,
max |.|, how many rollouts moved by one sensor digit, 0.001 l, or more),
beside the seed-to-seed spread of the first (what trial variation and
sensor noise alone give), plus the CPU seconds the rollouts took.

Usage: python benchmarks/pouring_solver_iterations.py [--iterations 50 20] [--seeds 3] [--ideal]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from kinpractice.tasks.pouring.config import PouringConfig
from kinpractice.tasks.pouring.records import fit_demonstration
from kinpractice.tasks.pouring.task import PouringTask

KEYS = ("glass_l", "spill_l", "poured_l", "glass_l_true", "spill_l_true", "poured_l_true", "max_tracking_error_rad")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, nargs="+", default=[50, 20], help="solver iterations; the first is the reference")
    ap.add_argument("--seeds", type=int, default=3, help="rollout seeds 0..n-1 per corner")
    ap.add_argument("--ideal", action="store_true", help="ideal sensors instead of the default noisy ones")
    args = ap.parse_args()
    if args.seeds < 1 or any(i < 1 for i in args.iterations):
        raise SystemExit("--seeds and every --iterations value must be >= 1")
    json_out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sensors = "ideal" if args.ideal else "noisy"
    reference = PouringTask(config=PouringConfig(solver_iterations=args.iterations[0]), sensors=sensors)
    corners = reference.corner_queries()
    dmps = [fit_demonstration(reference.demonstrate(q, seed=0)) for q in corners]
    runs = {}
    for it in args.iterations:
        task = PouringTask(config=PouringConfig(solver_iterations=it), sensors=sensors)
        rows, cpu = [], 0.0
        for q, dmp in zip(corners, dmps):
            for seed in range(args.seeds):
                c0 = time.process_time()
                o = task.execute(dmp, q, seed=seed)
                cpu += time.process_time() - c0
                rows.append({"query": q.tolist(), "seed": seed, "reward": o.reward, "failure": o.failure,
                             **{k: o.measurements.get(k) for k in KEYS}})
        runs[it] = {"solver_iterations": it, "cpu_s": round(cpu, 2), "rollouts": rows}
    ref = runs[args.iterations[0]]["rollouts"]
    spread = {}
    for k in ("reward", "glass_l", "spill_l"):
        per_corner = [[r[k] for r in ref if r["query"] == q.tolist()] for q in corners]
        spread[k] = float(np.mean([np.std(v) for v in per_corner]))
    for it in args.iterations[1:]:
        diffs = {}
        for k in ("reward", *KEYS):
            d = np.array([n[k] - r[k] for n, r in zip(runs[it]["rollouts"], ref)], dtype=float)
            diffs[k] = {"mean": float(d.mean()), "max_abs": float(np.abs(d).max()),
                        "n_moved_0.001_or_more": int(np.sum(np.abs(d) >= 0.001 - 1e-12))}
        runs[it]["difference_to_reference"] = diffs
    print(json.dumps({"sensors": sensors, "reference_iterations": args.iterations[0],
                      "reference_seed_to_seed_std": spread, "n_rollouts_per_setting": len(ref),
                      "settings": list(runs.values())}, indent=1), file=json_out, flush=True)


if __name__ == "__main__":
    main()
