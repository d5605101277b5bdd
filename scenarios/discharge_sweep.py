"""Does the pouring learning result hinge on the flow law's discharge coefficient?

Runs the structured-exploration experiment (``kinpractice reproduce pouring``'s pipeline,
:func:`kinpractice.experiments.pipeline.reproduce_structured`) once per C_d of the bottle's
orifice law -- demonstrations recorded afresh (the teacher closes its loop on the liquid, so
its pours change with C_d), generalization before practice, practice, generalization after --
and collects fill error and spill before and after expansion into one JSON::

    nice -n 10 python scenarios/discharge_sweep.py --quick --cd 0.3 0.4 0.6 --seed 0 \\
        --work sweep-cd --out benchmarks/results/pouring_discharge_sweep_seed0_quick.json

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
    """The pouring experiment with the bottle's orifice law at a given C_d."""

    def __init__(self, discharge_coefficient: float):
        self.discharge_coefficient = float(discharge_coefficient)

    def make_task(self):
        from kinpractice.tasks.pouring.config import PouringConfig
        from kinpractice.tasks.pouring.task import PouringTask

        return PouringTask(config=PouringConfig(discharge_coefficient=self.discharge_coefficient),
                           sensors=self.sensors)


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
    ap.add_argument("--cd", type=float, nargs="+", default=[0.3, 0.4, 0.6])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--add", type=int, default=None)
    ap.add_argument("--ideal", action="store_true")
    ap.add_argument("--work", type=Path, default=Path("sweep-cd"))
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/pouring_discharge_sweep.json"))
    args = ap.parse_args(argv)
    from kinpractice.experiments.pipeline import reproduce_structured

    result = {"seed": args.seed, "quick": args.quick, "sensors": "ideal" if args.ideal else "noisy",
              "search": "main's structured search (StructuredSearchConfig defaults of PouringSpec)",
              "runs": {}, "not_run": [f"{c:g}" for c in args.cd]}
    for cd in args.cd:
        spec = DischargeSpec(cd)
        if args.ideal:
            spec.use_ideal_sensors()
        n = args.add if args.add is not None else (spec.reproduce_new_quick if args.quick else spec.reproduce_new)
        t0 = time.time()
        summary = reproduce_structured(spec, args.work / f"cd{cd:g}", n_new=n, quick=args.quick, seed=args.seed,
                                       backend="serial", workers=1)
        row = _row(summary)
        row["search"] = summary["search"]
        row["flow_law"] = {"discharge_coefficient": cd}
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
