"""Does a code change keep PouringTask's rollouts bit for bit? Record on the old code, compare on the new.

``record OUT.npz`` fits the teacher's demonstration at three queries (a
1.0 l corner, a 0.3 l corner, the centre at 0.65 l) and an over-pouring
variant of the first (forcing weights x 1.3, spills most of the bottle), then
executes them at rollout seeds 0 and 7 and demonstrates once more (the
teacher's compliant mode); it stores the movements and every outcome
(reward, failure, measurements, trajectory arrays, the demonstration's
recording) as named arrays in a NumPy ``.npz`` (no pickles: loading it runs
no code). ``compare REF.npz`` runs the same movements on the code at hand
and reports every outcome that is not identical to the bit, with the largest
trajectory differences. Run ``record`` with the old code first (e.g.
``PYTHONPATH=<old checkout> python benchmarks/pouring_bit_identity.py record ref.npz``).

Usage: python benchmarks/pouring_bit_identity.py {record,compare} FILE.npz [--solver-iterations N]
"""

from __future__ import annotations

import argparse
import json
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


def _flatten(dmps, outcomes) -> dict:
    """Named arrays of the movements and the outcomes (``np.savez`` without object arrays)."""
    arrays = {}
    for i, d in enumerate(dmps):
        arrays[f"movement{i}/weights"], arrays[f"movement{i}/y0"] = np.asarray(d.weights), np.asarray(d.y0)
        arrays[f"movement{i}/goal"], arrays[f"movement{i}/tau"] = np.asarray(d.goal), np.asarray(d.tau)
        arrays[f"movement{i}/gains"] = np.array([d.alpha_z, d.beta_z, d.alpha_x])
    for key, value in outcomes.items():
        name = "demonstration" if key == "demonstration" else "case{}_{}_{}".format(*key)
        if key == "demonstration":
            recording, info = value
            arrays.update({f"{name}/recording/{k}": v for k, v in recording.items()})
            arrays[f"{name}/info"] = np.array(json.dumps(info, sort_keys=True, default=float))
            continue
        reward, failure, measurements, trajectory = value
        arrays[f"{name}/reward"] = np.array(reward, dtype=float)
        arrays[f"{name}/failure"] = np.array(json.dumps(failure))
        arrays[f"{name}/measurements"] = np.array(json.dumps(measurements, sort_keys=True, default=float))
        arrays.update({f"{name}/trajectory/{k}": v for k, v in trajectory.items()})
    return arrays


def _load(path):
    """The movements and outcomes of :func:`_flatten`, read back from ``path``."""
    from kinpractice.primitives import DMP

    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    dmps, i = [], 0
    while f"movement{i}/weights" in data:
        alpha_z, beta_z, alpha_x = (float(v) for v in data[f"movement{i}/gains"])
        dmps.append(DMP(data[f"movement{i}/weights"], data[f"movement{i}/y0"], data[f"movement{i}/goal"],
                        float(data[f"movement{i}/tau"]), alpha_z=alpha_z, beta_z=beta_z, alpha_x=alpha_x))
        i += 1
    outcomes = {}
    for k in data:
        if k.startswith("case") and k.endswith("/reward"):
            name = k[: -len("/reward")]
            key = tuple(int(v) for v in name[len("case"):].split("_"))
            prefix = f"{name}/trajectory/"
            outcomes[key] = (float(data[k]), json.loads(str(data[f"{name}/failure"])),
                             json.loads(str(data[f"{name}/measurements"])),
                             {t[len(prefix):]: data[t] for t in data if t.startswith(prefix)})
    prefix = "demonstration/recording/"
    outcomes["demonstration"] = ({t[len(prefix):]: data[t] for t in data if t.startswith(prefix)},
                                 json.loads(str(data["demonstration/info"])))
    return dmps, outcomes


def _load_roundtrip(outcomes) -> dict:
    """``outcomes`` as a file would give them back (JSON-typed measurements), to compare like with like."""
    import io

    buf = io.BytesIO()
    np.savez(buf, **_flatten([], outcomes))
    buf.seek(0)
    return _load(buf)[1]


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
            np.savez(f, **_flatten(dmps, _run(task, dmps)))
        return
    movements, ref = _load(args.file)
    new = _load_roundtrip(_run(task, movements))
    differ = [k for k in ref if not _same(ref[k], new[k])]
    for k in differ:
        old_case, new_case = ref[k], new[k]
        arrays = (old_case[0], new_case[0]) if k == "demonstration" else (old_case[3], new_case[3])
        worst = {name: float(np.max(np.abs(arrays[0][name] - arrays[1][name])))
                 for name in arrays[0] if arrays[0][name].shape == arrays[1][name].shape}
        readings = ""
        if k != "demonstration":
            moved = {m: new_case[2][m] - old_case[2][m] for m in ("glass_l", "spill_l", "glass_l_true", "spill_l_true")
                     if m in old_case[2] and m in new_case[2]}
            readings = f"; reward {new_case[0] - old_case[0]:+.3g}, " + ", ".join(f"{m} {v:+.3g}" for m, v in moved.items())
        print(f"differs: {k}{readings}; largest trajectory differences {worst}")
    print("BIT-IDENTICAL" if not differ else f"{len(differ)} of {len(ref)} outcomes differ")


if __name__ == "__main__":
    main()
