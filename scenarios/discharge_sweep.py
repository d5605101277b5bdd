"""Does the pouring learning result hinge on the flow law's discharge coefficient?

Runs the structured-exploration experiment (``kinpractice reproduce pouring``'s pipeline,
:func:`kinpractice.experiments.pipeline.reproduce_structured`) once per C_1 of the bottle's
flow law C_d(V) = C_1 (V / 1 l)^k (k kept at the task's, or ``--exponent``) -- demonstrations
recorded afresh (the teacher closes its loop on the liquid, so its pours change with the law),
generalization before practice, practice, generalization after -- and collects fill error and
spill before and after expansion into one JSON::

    nice -n 10 python scenarios/discharge_sweep.py --cd 0.35 0.7 --seed 1 --add 40 \\
        --work sweep-cd --out benchmarks/results/pouring_discharge_sweep_seed1_add40.json

Each C_d gets its own report folder under ``--work`` (resumable: run the same command
again). The JSON is rewritten after every finished C_d, so a partial sweep is reported as
such (``not_run`` lists the rest).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from kinpractice.tasks.pouring.spec import PouringSpec

KEYS = ("fill_error_l", "spill_l", "fill_error_l_true", "spill_l_true")


class DischargeSpec(PouringSpec):
    """The pouring experiment with the bottle's flow law at a given C_1 and k."""

    def __init__(self, discharge_coefficient: float, volume_exponent: float):
        self.discharge_coefficient = float(discharge_coefficient)
        self.volume_exponent = float(volume_exponent)

    def make_task(self):
        from kinpractice.tasks.pouring.config import PouringConfig
        from kinpractice.tasks.pouring.task import PouringTask

        config = PouringConfig(discharge_coefficient=self.discharge_coefficient,
                               discharge_volume_exponent=self.volume_exponent)
        return PouringTask(config=config, sensors=self.sensors)


def _row(summary: dict) -> dict:
    e = summary["expansion"]
    row = {
        "accepted": e["accepted"], "design_points": e["design_points"],
        "executions_per_accepted": e["executions_per_accepted"], "total_executions": e["total_executions"],
        "test_queries": summary["sizes"]["test_queries"], "wall_time_s": summary["wall_time_s"],
        summary["method"]: {w: {k: summary[w]["mean"].get(k) for k in KEYS} for w in ("before", "after")},
    }
    for m, ev in (summary.get("other_generalizers") or {}).items():
        row[m] = {w: {k: ev[w]["mean"].get(k) for k in KEYS} for w in ("before", "after")}
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cd", type=float, nargs="+", default=[0.35, 0.47, 0.7],
                    help="C_1 of the flow law (the task's: 0.47; 0.75x and 1.5x of it by default)")
    ap.add_argument("--exponent", type=float, default=None, help="k of the flow law (default: the task's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--add", type=int, default=None)
    ap.add_argument("--ideal", action="store_true")
    ap.add_argument("--work", type=Path, default=Path("sweep-cd"))
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/pouring_discharge_sweep.json"))
    args = ap.parse_args(argv)
    from kinpractice.experiments.pipeline import reproduce_structured
    from kinpractice.tasks.pouring.config import PouringConfig

    exponent = PouringConfig().discharge_volume_exponent if args.exponent is None else args.exponent

    result = {"seed": args.seed, "quick": args.quick, "sensors": "ideal" if args.ideal else "noisy",
              "search": "main's structured search (StructuredSearchConfig defaults of PouringSpec)",
              "runs": {}, "not_run": [f"{c:g}" for c in args.cd]}
    for cd in args.cd:
        spec = DischargeSpec(cd, exponent)
        if args.ideal:
            spec.use_ideal_sensors()
        n = args.add if args.add is not None else (spec.reproduce_new_quick if args.quick else spec.reproduce_new)
        t0 = time.time()
        summary = reproduce_structured(spec, args.work / f"cd{cd:g}", n_new=n, quick=args.quick, seed=args.seed,
                                       backend="serial", workers=1)
        row = _row(summary)
        row["search"] = summary["search"]
        row["flow_law"] = {"discharge_coefficient": cd, "volume_exponent": exponent}
        row["elapsed_s"] = time.time() - t0
        result["runs"][f"{cd:g}"] = row
        result["not_run"].remove(f"{cd:g}")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(result, indent=1) + "\n")
        tmp.replace(args.out)
        print(f"C_d {cd:g}: {json.dumps(row)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
