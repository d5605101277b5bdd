"""Whole pouring expansions on tuning seeds, one per candidate search configuration; prints JSON.

Single searches from a fixed database do not show what an expansion does (the design points an
expansion leaves for last, where the GPR is least certain, are the ones a narrower search fails
at), so candidates are compared here on the quantity the README reports: a whole
``kinpractice reproduce pouring --seed S --add N`` run per (candidate, tuning seed), each with
its own report folder ``OUT/CANDIDATE/seed-S``. A folder that holds a finished run is resumed
(nothing is redone), so the script can be run once per seed in parallel and once more to
collect everything.

Reported per candidate and seed: accepted movements, executions per accepted movement, and the
GPR's and LWR's fill error and spill at the test queries (simulator's truth) before and after
the expansion; per candidate the mean over the seeds and, against the first candidate named,
the paired difference of executions per accepted movement (95 % t-interval over the seeds).

Usage::

    python benchmarks/tune_pouring_expansion.py --out-dir runs/tune-expansion --seeds 102 103 \
        --add 24 --candidates n-best-10 n-best-5 [--demos-dir runs/tune]
    python benchmarks/tune_pouring_expansion.py --out-dir runs/tune-expansion --seeds 100 101 102 103 \
        --candidates n-best-10 n-best-5 ... --collect   # only read the finished folders
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from kinpractice.experiments.pipeline import DATABASE_NAME, reproduce_structured
from kinpractice.latent.paired import paired_difference
from kinpractice.tasks.pouring.spec import PouringSpec

#: name: overrides of the task's search configuration (``PouringSpec.search_config``). Every
#: candidate names PoWER's kept rollouts and the query's exploration (0.05 unless it says otherwise,
#: below), so a name means the same search whatever the task's default.
CANDIDATES = {
    "n-best-10": {"n_best": 10},
    "n-best-5": {"n_best": 5},
    "n-best-3": {"n_best": 3},
    "threshold-0.92": {"n_best": 10, "threshold": 0.92},
    "threshold-0.90": {"n_best": 10, "threshold": 0.90},
    "h-30": {"n_best": 10, "power_h": 30.0},
    "residual-0.1": {"n_best": 10, "exploration_residual": 0.1},
    "residual-0.2": {"n_best": 10, "exploration_residual": 0.2},
    "query-xy-0.1": {"n_best": 10, "query_noise": (0.1, 0.1, 0.05)},
    "query-xy-0.1-v-0.03": {"n_best": 10, "query_noise": (0.1, 0.1, 0.03)},
    "query-xy-0.025": {"n_best": 10, "query_noise": (0.025, 0.025, 0.05)},
    "query-xy-0": {"n_best": 10, "query_noise": (0.0, 0.0, 0.05)},
    "close-2-0.05": {"n_best": 5, "n_rollouts_close": 2, "close_margin": 0.05},
    "close-2-0.10": {"n_best": 5, "n_rollouts_close": 2, "close_margin": 0.10},
    "K3": {"n_best": 5, "n_rollouts": 3},
    "query-x-0.02": {"n_best": 5, "query_noise": (0.02, 0.05, 0.05)},
    "query-x-0.02-close-2": {"n_best": 5, "query_noise": (0.02, 0.05, 0.05), "n_rollouts_close": 2,
                             "close_margin": 0.05},
    "reward-model": {"n_best": 5, "evaluation": "reward-model"},
    "threshold-0.92-n-best-5": {"n_best": 5, "threshold": 0.92},
    "threshold-0.90-n-best-5": {"n_best": 5, "threshold": 0.90},
    "threshold-0.88-n-best-5": {"n_best": 5, "threshold": 0.88},
    "threshold-0.85-n-best-5": {"n_best": 5, "threshold": 0.85},
    "threshold-0.90-query-v-0.1": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1)},
    "threshold-0.90-query-0.1": {"n_best": 5, "threshold": 0.90, "query_noise": (0.1, 0.1, 0.1)},
    "threshold-0.90-spill-0.005": {"n_best": 5, "threshold": 0.90, "reading_limits": {"spill_l": 0.005}},
    "query-v-0.1-close-2-0.05": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                 "n_rollouts_close": 2, "close_margin": 0.05},
    "query-v-0.1-spill-0.005": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                "reading_limits": {"spill_l": 0.005}},
    "query-v-0.15": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.15)},
    "query-v-0.1-gpr-floor-0.01": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                   "gpr": {"noise_level_bounds": (0.01, 1.0)}},
    "query-v-0.1-gpr-floor-0.03": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                   "gpr": {"noise_level_bounds": (0.03, 1.0)}},
    "query-v-0.1-close-2-0.05-gpr-floor-0.01": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                                "n_rollouts_close": 2, "close_margin": 0.05,
                                                "gpr": {"noise_level_bounds": (0.01, 1.0)}},
    "close-2-floor-0.01-memory-6": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                    "n_rollouts_close": 2, "close_margin": 0.05, "power_memory": 6,
                                    "gpr": {"noise_level_bounds": (0.01, 1.0)}},
    "close-2-floor-0.01-memory-12": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                     "n_rollouts_close": 2, "close_margin": 0.05, "power_memory": 12,
                                     "gpr": {"noise_level_bounds": (0.01, 1.0)}},
    "close-2-floor-0.01-residual-0.2-cap-1": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                              "n_rollouts_close": 2, "close_margin": 0.05, "exploration_residual": 0.2,
                                              "uncertainty_cap": 1.0, "gpr": {"noise_level_bounds": (0.01, 1.0)}},
    "close-2-floor-0.01-residual-0.3-cap-1": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                              "n_rollouts_close": 2, "close_margin": 0.05, "exploration_residual": 0.3,
                                              "uncertainty_cap": 1.0, "gpr": {"noise_level_bounds": (0.01, 1.0)}},
    "close-2-floor-0.01-spill-0.005": {"n_best": 5, "threshold": 0.90, "query_noise": (0.05, 0.05, 0.1),
                                       "n_rollouts_close": 2, "close_margin": 0.05, "reading_limits": {"spill_l": 0.005},
                                       "gpr": {"noise_level_bounds": (0.01, 1.0)}},
}
CANDIDATES = {name: {"query_noise": 0.05, **overrides} for name, overrides in CANDIDATES.items()}
#: Where a candidate names no "gpr" options, GPR has the floor 0.1 every candidate before the floor's
#: own tuning ran with, so a name means the same generalizer whatever the task's default.
_GPR_DEFAULT = {"noise_level_bounds": (0.1, 1.0)}


class _CandidateSpec(PouringSpec):
    """The pouring experiment with a candidate's GPR options."""

    def __init__(self, gpr_options: dict) -> None:
        self._gpr_options = dict(gpr_options)

    def generalizer_options(self, method: str) -> dict:
        return dict(self._gpr_options) if method == "gpr" else super().generalizer_options(method)
EVALUATION_SEEDS = range(100)


def _metrics(ev: dict) -> dict:
    return {k: ev["mean"].get(k) for k in ("fill_error_l_true", "spill_l_true", "reward")}


def run_one(name: str, seed: int, out_dir: Path, n_new: int, workers: int, demos: Path | None) -> dict:
    overrides = dict(CANDIDATES[name])
    spec = _CandidateSpec(overrides.pop("gpr", _GPR_DEFAULT))
    cfg = spec.search_config(**overrides)
    folder = out_dir / name / f"seed-{seed}"
    folder.parent.mkdir(parents=True, exist_ok=True)
    summary = reproduce_structured(spec, folder, n_new=n_new, seed=seed, method="gpr", config=cfg,
                                   backend="process", workers=workers, demos_from=demos, quiet=True)
    return row(name, seed, folder, summary)


def row(name: str, seed: int, folder: Path, summary: dict) -> dict:
    e = summary["expansion"]
    lwr = summary["other_generalizers"]["lwr"]
    return {
        "candidate": name, "seed": seed, "overrides": CANDIDATES[name], "folder": str(folder),
        "accepted": e["accepted"], "design_points": e["design_points"],
        "total_executions": e["total_executions"], "executions_per_accepted": e["executions_per_accepted"],
        "executions": [h["executions"] for h in e["history"]],
        "test_queries": summary["sizes"]["test_queries"],
        "gpr": {"before": _metrics(summary["before"]), "after": _metrics(summary["after"])},
        "lwr": {"before": _metrics(lwr["before"]), "after": _metrics(lwr["after"])},
        "search": summary["search"],
        "wall_time_s": summary["wall_time_s"],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", type=Path, required=True, help="folder of the report folders (created)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[102, 103], help="tuning seeds (>= 100)")
    ap.add_argument("--add", type=int, default=24, help="new movements per expansion")
    ap.add_argument("--candidates", nargs="+", choices=list(CANDIDATES), default=["n-best-10", "n-best-5"])
    ap.add_argument("--demos-dir", type=Path, default=None,
                    help="folder with tS/knowledge.db per seed S whose demonstrations are copied (saves recording)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    ap.add_argument("--collect", action="store_true",
                    help="run nothing; report the finished (candidate, seed) folders under --out-dir")
    args = ap.parse_args(argv)
    if any(s in EVALUATION_SEEDS for s in args.seeds):
        print(f"error: tuning seeds must be >= 100 (0-99 are evaluation seeds), got {args.seeds}", file=sys.stderr)
        return 2
    args.out_dir.mkdir(parents=True, exist_ok=True)
    runs = []
    for name in args.candidates:
        for seed in args.seeds:
            folder = args.out_dir / name / f"seed-{seed}"
            if args.collect:
                if (folder / "summary.json").is_file():
                    runs.append(row(name, seed, folder, json.loads((folder / "summary.json").read_text())))
                continue
            demos = None
            if args.demos_dir is not None and (args.demos_dir / f"t{seed}" / DATABASE_NAME).is_file():
                demos = args.demos_dir / f"t{seed}" / DATABASE_NAME
            runs.append(run_one(name, seed, args.out_dir, args.add, args.workers, demos))
            r = runs[-1]
            print(f"{name} seed {seed}: {r['accepted']}/{r['design_points']} accepted, "
                  f"{r['executions_per_accepted']:.2f} executions per accepted, GPR after "
                  f"{r['gpr']['after']['fill_error_l_true']:.4f} l / {r['gpr']['after']['spill_l_true']:.4f} l",
                  file=sys.stderr)
    per = {}
    ref = args.candidates[0]
    for name in args.candidates:
        rs = [r for r in runs if r["candidate"] == name]
        if not rs:
            continue
        epa = np.array([r["executions_per_accepted"] for r in rs])
        per[name] = {
            "executions_per_accepted": {"mean": float(epa.mean()), "std": float(epa.std(ddof=1)) if len(epa) > 1 else 0.0,
                                        "per_seed": epa.tolist()},
            "accepted": [r["accepted"] for r in rs],
            "gpr_after_fill_error_l_true": [r["gpr"]["after"]["fill_error_l_true"] for r in rs],
            "gpr_after_spill_l_true": [r["gpr"]["after"]["spill_l_true"] for r in rs],
            "lwr_after_fill_error_l_true": [r["lwr"]["after"]["fill_error_l_true"] for r in rs],
            "lwr_after_spill_l_true": [r["lwr"]["after"]["spill_l_true"] for r in rs],
        }
        base = {r["seed"]: r["executions_per_accepted"] for r in runs if r["candidate"] == ref}
        both = [r for r in rs if r["seed"] in base]
        if name != ref and len(both) > 1:
            per[name]["paired_minus_" + ref] = {
                "seeds": [r["seed"] for r in both],
                **paired_difference([r["executions_per_accepted"] for r in both], [base[r["seed"]] for r in both])}
    out = {
        "what": "whole pouring expansions per candidate search configuration on tuning seeds",
        "command": "python benchmarks/tune_pouring_expansion.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "protocol": {"sensors": PouringSpec.sensors, "acceptance": PouringSpec().search_config().acceptance,
                     "generalizer": PouringSpec().generalizer_options("gpr"), "new_movements": args.add},
        "candidates": per,
        "runs": runs,
    }
    text = json.dumps(out, indent=1)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
