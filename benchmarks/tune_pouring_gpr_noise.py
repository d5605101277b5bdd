"""The noise floor of pouring's GPR, chosen on tuning seeds only; prints JSON.

For every tuning seed (>= 100, never an evaluation seed) the report folder of a finished
``kinpractice reproduce pouring --seed S`` run gives a database and its test queries (kept at least
0.1 from every training query). For each noise floor ``f`` (the lower bound of the GPR's
WhiteKernel variance, standardized outputs; upper bound ``max(10 f, 1)``) a GPR is fitted to the
demonstrations alone and to the demonstrations and practised movements, and its movement is
executed at every test query in ``--trials`` trials (noisy sensors and trial variation, the task's
defaults). Reported per floor and seed: fill error and spill from the simulator's truth, mean R,
and the fraction of pours that reach the task's acceptance threshold (``hit_threshold``); floor 0 is the library's
default bounds (1e-10, 1e-3). LWR on the same examples and pours is reported beside them.

Usage::

    python benchmarks/tune_pouring_gpr_noise.py RUN_DIR [RUN_DIR ...] --floors 0 0.01 0.03 0.1 0.3
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from kinpractice.experiments.evaluation import evaluate_generalization
from kinpractice.experiments.pipeline import DATABASE_NAME, SUMMARY_NAME, fit_on_sources
from kinpractice.knowledge import KnowledgeBase
from kinpractice.learn import make_backend
from kinpractice.tasks.pouring.spec import PouringSpec

SOURCES = {"before": ("demonstration",), "after": ("demonstration", "practice")}


def floor_options(floor: float) -> dict:
    return {} if floor == 0 else {"noise_level_bounds": (floor, max(10.0 * floor, 1.0))}


def fitted_noise(gen) -> float:
    """The WhiteKernel variance the marginal likelihood chose (standardized outputs)."""
    (value,) = [v for k, v in gen.gp_.kernel_.get_params().items() if k.endswith("noise_level")]
    return float(value)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="report folders of reproduce runs on tuning seeds (>= 100)")
    ap.add_argument("--floors", nargs="+", type=float, default=[0.0, 0.01, 0.03, 0.1, 0.3])
    ap.add_argument("--trials", type=int, default=3, help="executions of each generalized movement (default 3)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    if any(f < 0 for f in args.floors) or args.trials < 1:
        raise SystemExit("floors must be >= 0 and --trials >= 1")
    spec = PouringSpec()
    hit_threshold = spec.search_config().threshold
    task = spec.make_task()
    t0 = time.perf_counter()
    rows = []
    runner = make_backend("process", args.workers)
    try:
        for run_dir in args.runs:
            summary = json.loads((run_dir / SUMMARY_NAME).read_text())
            if int(summary["seed"]) < 100:
                raise SystemExit(f"{run_dir} is a run of seed {summary['seed']}; tune on seeds >= 100 only")
            queries = np.array([r["query"] for r in summary["test_queries"]["before"]])
            with KnowledgeBase(run_dir / DATABASE_NAME, readonly=True) as kb:
                for stage, sources in SOURCES.items():
                    for floor in [*args.floors, None]:
                        if floor is None:  # LWR on the same examples, for reference
                            gen, ids = fit_on_sources("lwr", kb, task.name, sources)
                        else:
                            gen, ids = fit_on_sources("gpr", kb, task.name, sources, floor_options(floor))
                        pours = []
                        for trial in range(args.trials):
                            ev = evaluate_generalization(task, gen, queries, metrics=spec.metrics,
                                                         seed=9000 + trial, backend=runner)
                            pours += ev["queries"]
                        # A failed rollout has no readings: it counts as the whole target missed.
                        fill = [p["fill_error_l_true"] if p["fill_error_l_true"] is not None else 0.2 for p in pours]
                        spill = [p["spill_l_true"] if p["spill_l_true"] is not None else 0.2 for p in pours]
                        rewards = np.array([p["reward"] for p in pours])
                        row = {"seed": int(summary["seed"]), "stage": stage,
                               "method": "lwr" if floor is None else "gpr", "floor": floor, "examples": len(ids),
                               "pours": len(pours), "fill_error_l": float(np.mean(fill)),
                               "spill_l": float(np.mean(spill)), "reward": float(rewards.mean()),
                               "hit_rate": float(np.mean(rewards >= hit_threshold)),
                               "noise_level": None if floor is None else fitted_noise(gen)}
                        rows.append(row)
                        print(json.dumps(row), file=sys.stderr, flush=True)
    finally:
        runner.close()
    means = {}
    for stage in SOURCES:
        for floor in [*args.floors, None]:
            sel = [r for r in rows if r["stage"] == stage and r["floor"] == floor]
            name = "lwr" if floor is None else f"gpr {floor:g}"
            means[f"{stage}: {name}"] = {k: float(np.mean([r[k] for r in sel]))
                                           for k in ("fill_error_l", "spill_l", "reward", "hit_rate")}
    out = {"benchmark": "tune_pouring_gpr_noise", "runs": [str(r) for r in args.runs], "trials": args.trials,
           "hit_threshold": hit_threshold,
           "sensors": spec.sensors, "rows": rows, "mean_over_seeds": means,
           "wall_time_s": round(time.perf_counter() - t0, 1)}
    text = json.dumps(out, indent=1)
    if args.out is not None:
        args.out.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
