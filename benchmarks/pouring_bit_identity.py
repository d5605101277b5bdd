"""Does a code change keep PouringTask's rollouts bit for bit? Record on the old code, compare on the new.

``record OUT.pkl`` fits the teacher's demonstration at three queries (a
1.0 l corner, a 0.3 l corner, the centre at 0.65 l) and an over-pouring
variant of the first (forcing weights x 1.3, spills most of the bottle), then
executes them at rollout seeds 0 and 7 and demonstrates once more (the
teacher's compliant mode); it pickles the movements and every outcome
(reward, failure, measurements, trajectory arrays, the demonstration's
recording). ``compare REF.pkl`` runs the same movements on the code at hand
and reports every outcome that is not identical to the bit, with the largest
trajectory differences. Run ``record`` with the old code first (e.g.
``PYTHONPATH=<old checkout> python benchmarks/pouring_bit_identity.py record ref.pkl``).

Usage: python benchmarks/pouring_bit_identity.py {record,compare} FILE.pkl [--solver-iterations N]
"""

from __future__ import annotations

import argparse
import pickle
import time

import numpy as np

QUERIES = (np.array([0.38, 0.10, 1.0]), np.array([0.62, 0.20, 0.3]), np.array([0.50, 0.15, 0.65]))
SEEDS = (0, 7)
RECORDING_KEYS = ("t", "y", "yd", "ydd", "tool_pos", "tool_quat")


def _task(iterations: int | None):
    from kinpractice.tasks.pouring.config import PouringConfig
    from kinpractice.tasks.pouring.task import PouringTask

    return PouringTask() if iterations is None else PouringTask(config=PouringConfig(solver_iterations=iterations))


def _movements(task):
    from kinpractice.primitives import DMP
    from kinpractice.tasks.pouring.records import fit_demonstration

    dmps = [fit_demonstration(task.demonstrate(q, seed=0)) for q in QUERIES]
    first = dmps[0]
    dmps.append(DMP(first.weights * 1.3, first.y0, first.goal, first.tau))
    return dmps


def _run(task, dmps) -> dict:
    cases = [(i, i, s) for i in range(len(QUERIES)) for s in SEEDS] + [(3, 0, s) for s in SEEDS]
    out = {}
    for movement, query, seed in cases:
        c0 = time.process_time()
        o = task.execute(dmps[movement], QUERIES[query], seed=seed)
        print(f"movement {movement} query {query} seed {seed}: R {o.reward:.6f} glass {o.measurements.get('glass_l')}"
              f" ({time.process_time() - c0:.2f} s CPU)", flush=True)
        out[(movement, query, seed)] = (o.reward, o.failure, dict(o.measurements),
                                        {k: np.asarray(v) for k, v in o.trajectory.items()})
    rec = task.demonstrate(QUERIES[1], seed=3)
    out["demonstration"] = ({k: np.asarray(getattr(rec, k)) for k in RECORDING_KEYS}, dict(rec.info))
    return out


def _same(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return a == b


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("record", "compare"))
    ap.add_argument("file")
    ap.add_argument("--solver-iterations", type=int, default=None, help="override PouringConfig.solver_iterations")
    args = ap.parse_args()
    task = _task(args.solver_iterations)
    if args.mode == "record":
        dmps = _movements(task)
        with open(args.file, "wb") as f:
            pickle.dump({"movements": dmps, "outcomes": _run(task, dmps)}, f)
        return
    with open(args.file, "rb") as f:
        ref = pickle.load(f)
    new = _run(task, ref["movements"])
    differ = [k for k in ref["outcomes"] if not _same(ref["outcomes"][k], new[k])]
    for k in differ:
        old_case, new_case = ref["outcomes"][k], new[k]
        arrays = (old_case[0], new_case[0]) if k == "demonstration" else (old_case[3], new_case[3])
        worst = {name: float(np.max(np.abs(arrays[0][name] - arrays[1][name])))
                 for name in arrays[0] if arrays[0][name].shape == arrays[1][name].shape}
        readings = ""
        if k != "demonstration":
            moved = {m: new_case[2][m] - old_case[2][m] for m in ("glass_l", "spill_l", "glass_l_true", "spill_l_true")
                     if m in old_case[2] and m in new_case[2]}
            readings = f"; reward {new_case[0] - old_case[0]:+.3g}, " + ", ".join(f"{m} {v:+.3g}" for m, v in moved.items())
        print(f"differs: {k}{readings}; largest trajectory differences {worst}")
    print("BIT-IDENTICAL" if not differ else f"{len(differ)} of {len(ref['outcomes'])} outcomes differ")


if __name__ == "__main__":
    main()
