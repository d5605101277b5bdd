"""How often an accepted pouring movement reaches the threshold again, and what that costs any search; prints JSON.

A movement is accepted on one execution, under trial-to-trial variation (the glass's position,
the liquid in the bottle, the grasp) and noisy sensors. For every movement practised in a
finished ``kinpractice reproduce pouring`` folder this re-executes it ``--trials`` times at its
own query, with trial seeds no run has used, and reports its mean reward, the reward's std over
the trials, and its pass rate ``p`` (the fraction of trials with ``R >= threshold``).

The pass rate bounds what a search can do under the paper's acceptance, where only step 1 and
the step-5 evaluations can accept: even a search whose first movement ``G(q)`` were already this
accepted movement would need on average ``1 + (K + 1) (1 - p) / p`` executions (step 1, then
epochs of ``K`` rollouts and one evaluation, each evaluation passing with probability ``p``),
and one whose evaluations always executed it from the first epoch on, ``p + (1 - p)(1 + (K + 1) / p)``
(the same thing). Reported per folder: the pass rates, their mean, and that oracle bound averaged
over the movements, beside the executions per accepted movement the expansion needed.

Usage::

    python scenarios/pouring_pass_rate.py RUN_DIR [RUN_DIR ...] --trials 8 --workers 2
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from kinpractice.experiments.pipeline import DATABASE_NAME, RUN, SUMMARY_NAME
from kinpractice.knowledge import KnowledgeBase
from kinpractice.learn import dmp_from_movement, make_backend, rollout_seed
from kinpractice.tasks.pouring.spec import PouringSpec

#: Trial seeds derive from (run seed, this, movement id, trial): a stream no search or evaluation draws from.
TRIAL_STREAM = 910_000


def oracle_executions(p: float, k: int) -> float:
    """Mean executions to acceptance when every evaluation (step 1 and step 5) passes with probability ``p``."""
    if p <= 0.0:
        return float("inf")
    return 1.0 + (k + 1) * (1.0 - p) / p


def pass_rates(folder: Path, trials: int, backend) -> dict:
    spec = PouringSpec()
    task = spec.make_task()
    summary = json.loads((folder / SUMMARY_NAME).read_text())
    threshold, k = float(summary["search"]["threshold"]), int(summary["search"]["n_rollouts"])
    seed = int(summary["seed"])
    with KnowledgeBase(folder / DATABASE_NAME, readonly=True) as kb:
        practised = sorted((mv for mv in kb.movements(task.name, "practice", with_trajectory=False)
                            if mv.extra.get("run") == RUN), key=lambda mv: mv.id)
    if not practised:
        raise SystemExit(f"{folder} holds no practised movements; run `kinpractice reproduce pouring` into it first")
    jobs = [(dmp_from_movement(mv), np.asarray(mv.query, dtype=float), rollout_seed(seed, TRIAL_STREAM, mv.id, j))
            for mv in practised for j in range(trials)]
    outcomes = backend.map_execute(task, jobs)
    r = np.array([o.reward for o in outcomes]).reshape(len(practised), trials)
    glass = np.array([o.measurements.get("glass_l_true", np.nan) for o in outcomes]).reshape(len(practised), trials)
    p = np.mean(r >= threshold, axis=1)
    bound = np.array([oracle_executions(x, k) for x in p])
    return {
        "folder": str(folder), "seed": seed, "threshold": threshold, "n_rollouts": k, "trials": trials,
        "movements": len(practised),
        "executions_per_accepted": summary["expansion"]["executions_per_accepted"],
        "pass_rate": {"mean": float(p.mean()), "per_movement": p.tolist()},
        "reward_mean": r.mean(axis=1).tolist(), "reward_std_over_trials": r.std(axis=1, ddof=1).tolist(),
        "glass_l_true_std_over_trials": np.nanstd(glass, axis=1, ddof=1).tolist(),
        "mean_reward_std_over_trials": float(r.std(axis=1, ddof=1).mean()),
        "mean_glass_l_true_std_over_trials": float(np.nanmean(np.nanstd(glass, axis=1, ddof=1))),
        "oracle_executions_per_accepted": float(np.mean(bound)) if np.all(np.isfinite(bound)) else None,
        "movements_never_passing_again": int(np.sum(p == 0)),
        "queries": [list(map(float, mv.query)) for mv in practised],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="finished `kinpractice reproduce pouring` folders")
    ap.add_argument("--trials", type=int, default=8, help="re-executions per movement")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    if args.trials < 2:
        print(f"error: --trials must be at least 2 (a std needs two), got {args.trials}", file=sys.stderr)
        return 2
    for folder in args.runs:
        if not (folder / SUMMARY_NAME).is_file():
            print(f"error: {folder} has no {SUMMARY_NAME}; run `kinpractice reproduce pouring` into it first",
                  file=sys.stderr)
            return 2
    t0 = time.perf_counter()
    backend = make_backend("process", workers=args.workers)
    try:
        rows = []
        for folder in args.runs:
            rows.append(pass_rates(folder, args.trials, backend))
            row = rows[-1]
            print(f"{folder}: pass rate {row['pass_rate']['mean']:.2f}, oracle bound "
                  f"{row['oracle_executions_per_accepted']} vs {row['executions_per_accepted']:.2f} executions "
                  "per accepted", file=sys.stderr, flush=True)
    finally:
        backend.close()
    out = {"what": "pass rate of accepted pouring movements over fresh trials",
           "command": "python scenarios/pouring_pass_rate.py " + " ".join(sys.argv[1:] if argv is None else argv),
           "sensors": PouringSpec.sensors, "runs": rows, "wall_time_s": round(time.perf_counter() - t0, 1)}
    text = json.dumps(out, indent=1)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
