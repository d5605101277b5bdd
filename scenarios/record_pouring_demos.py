"""The structured-exploration paper's eight pouring demonstrations, their open-loop DMP replays, and how far averaging neighbours gets.

1. The scripted teacher pours 0.2 l at the four corners of the query
   rectangle with 0.3 l and 1.0 l in the bottle (structured-exploration paper, Fig. 2); each
   demonstration is fitted as a DMP with 20 basis functions and replayed open
   loop. Printed per demo: R (eq. 7, from the sensors), the scale and F/T
   readings beside the simulator's bookkeeping (the sensor errors).
2. The nonlinearity check: the DMP that averages the parameter vectors of
   neighbouring demonstrations is replayed at the in-between query
   (same corner, v = 0.65 l: average of the 0.3 l and 1.0 l demos; and the
   centre of the rectangle at 0.3 / 1.0 l: average of the four corners).
   If these replays reach R >= 0.9 the task leaves generalization and
   practice little to do; the printed ``averaged_R_mean`` says how it is.

Usage::

    python scenarios/record_pouring_demos.py [--out demos.db]

Prints one JSON object at the end.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from kinpractice.experiments.demonstrations import record_demonstrations
from kinpractice.knowledge import KnowledgeBase
from kinpractice.primitives import DMP
from kinpractice.tasks.pouring.spec import PouringSpec
from kinpractice.tasks.pouring.task import N_BASIS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="knowledge database to write (default: a temporary file)")
    args = ap.parse_args()
    spec = PouringSpec()
    task = spec.make_task()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp()) / "pouring_demos.db"
    t0 = time.time()
    with KnowledgeBase(out, create=True) as kb:
        ids = record_demonstrations(spec, task, kb, seed=0)
        movements = [kb.get(i, with_trajectory=False) for i in ids]
    demos = []
    for mv in movements:
        m = mv.measurements
        demos.append({
            "query": [round(float(v), 3) for v in mv.query], "R": round(mv.reward, 4),
            "failure": mv.extra.get("failure"),
            "glass_l": m.get("glass_l"), "glass_l_true": m.get("glass_l_true"),
            "poured_l": m.get("poured_l"), "poured_l_true": m.get("poured_l_true"),
            "spill_l": m.get("spill_l"), "spill_l_true": m.get("spill_l_true"),
            "scale_error_l": m.get("glass_error_l"), "ft_error_l": m.get("poured_error_l"),
        })
    home = task.home_joint_angles()
    vec = {tuple(np.round(mv.query, 6)): mv.parameters for mv in movements}

    def replay_average(keys, query):
        v = np.mean([vec[tuple(np.round(k, 6))] for k in keys], axis=0)
        o = task.execute(DMP.from_vector(v, home, N_BASIS), query, seed=0)
        m = o.measurements
        return {"query": [round(float(x), 3) for x in query], "R": round(o.reward, 4), "failure": o.failure,
                "glass_l": m.get("glass_l"), "spill_l": m.get("spill_l"), "glass_l_true": m.get("glass_l_true"),
                "spill_l_true": m.get("spill_l_true")}

    c = task.config
    averaged = []
    for x in c.x_range_m:
        for y in c.y_range_m:
            averaged.append(replay_average([(x, y, 0.3), (x, y, 1.0)], np.array([x, y, 0.65])))
            print("average over v:", averaged[-1], flush=True)
    xc, yc = np.mean(c.x_range_m), np.mean(c.y_range_m)
    for v in (0.3, 1.0):
        keys = [(x, y, v) for x in c.x_range_m for y in c.y_range_m]
        averaged.append(replay_average(keys, np.array([xc, yc, v])))
        print("average over corners:", averaged[-1], flush=True)
    summary = {
        "database": str(out),
        "demos": demos,
        "demo_R_min": min(d["R"] for d in demos),
        "max_abs_scale_error_l": max(abs(d["scale_error_l"] or 0.0) for d in demos),
        "max_abs_ft_error_l": max(abs(d["ft_error_l"] or 0.0) for d in demos),
        "averaged_neighbours": averaged,
        "averaged_R_mean": float(np.mean([a["R"] for a in averaged])),
        "wall_s": round(time.time() - t0, 1),
    }
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
