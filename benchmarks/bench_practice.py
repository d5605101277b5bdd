"""The structured-exploration paper's learning efficiency: structured practice vs two baselines, on the same queries and seeds; prints JSON.

For every seed:

1. a knowledge database with the teacher's demonstrations (recorded once, seed 0, shared by all
   seeds; or copied from ``--demos``);
2. generalization alone at the in-between test queries (Fig. 5) with the demonstrations only;
3. the expansion by ``--add`` practised movements (structured-exploration paper, section III; ``expand_database``):
   executions per accepted movement, and the accepted movements' RMS joint distance to the
   reference ``G(q)`` of the demonstrations (how similar they stay to what was taught);
4. generalization again at the same test queries;
5. at the first ``--search-queries`` design points of this seed, three searches, all started from
   ``G(q)`` of the demonstrations-only database, with the same budget and threshold:

   - ``structured``: the structured-exploration paper's structured search (query + goal + duration by PoWER, weights by
     PI^2 with the immediate cost of eq. 6);
   - ``power_pi2_full``: baseline (a), the same PoWER + PI^2 without query-point exploration
     (``query_noise = 0``) and without the reference term of eq. 6 (``kappa = 0``), exploring
     the weights with ``--baseline-weight-noise`` (default 0.1 of each DoF's RMS weight, 5x the
     structured search's 0.02: without the query space, the weights must carry the exploration);
   - ``cmaes``: baseline (b), CMA-ES (the ``cmaes`` package, ask/tell, default population
     ``4 + 3 ln n``) over the same DMP parameters ``[w, tau, g]`` as offsets from ``G(q)``, scaled
     per parameter by the exploration of (a) (weights: 0.1 RMS weight per DoF; tau 0.02 s; goal
     0.01 rad), initial step size 1 in those units, minimizing ``1 - R``. A generation runs in
     parallel; its executions are counted up to the first one reaching the threshold.

   Reported per method: success rate, executions to R >= threshold (failures count the whole
   budget; ``executions_successful`` averages only the successes), the RMS distance to ``G(q)``
   of the best movement, and wall time.

Aggregates are mean and standard deviation over seeds. The paper (structured-exploration paper) reports about 10
executions per new movement; mean filling error 0.08 l -> 0.02 l and spill 0.03 l -> 0 with
8 -> 8 + 40 examples.

Usage::

    python benchmarks/bench_practice.py --quick                    # pouring, 1 seed, minutes
    python benchmarks/bench_practice.py --seeds 3 --add 40         # pouring, hours
    python benchmarks/bench_practice.py --task reach3 --seeds 5    # synthetic numpy task, a minute
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from kinpractice.experiments import get_experiment
from kinpractice.experiments.evaluation import evaluate_generalization
from kinpractice.experiments.pipeline import fit_on_sources, record_demonstrations
from kinpractice.experiments.practice import practice
from kinpractice.knowledge import KnowledgeBase
from kinpractice.learn import dmp_from_movement, make_backend, planned_design, rollout_seed, structured_search

N_GRID = 50


def rms_to_reference(dmp, reference, n: int = N_GRID) -> float:
    """RMS over a normalized time grid (s_j = j / (n - 1) of each duration) of ||y(s) - y~(s)||, radians."""
    def grid(d):
        dt = d.tau / (n - 1)
        return d.rollout(dt, d.tau).y[:n]

    a, b = grid(dmp), grid(reference)
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def cmaes_search(task, generalizer, query, cfg, seed, backend, weight_noise):
    """Baseline (b): CMA-ES over [w, tau, g] offsets from G(q) (scaled); returns a result dict."""
    from cmaes import CMA

    params0, start = generalizer.predict_parameters(query)
    n_basis, dof = generalizer.n_basis_, generalizer.dof_
    w0 = params0[: n_basis * dof].reshape(dof, n_basis)
    rms_w = np.sqrt(np.mean(w0**2, axis=1))
    scale = np.concatenate([np.repeat(weight_noise * np.maximum(rms_w, 1e-6), n_basis), [cfg.duration_noise],
                            np.broadcast_to(np.asarray(cfg.goal_noise, dtype=float), (dof,))])
    opt = CMA(mean=np.zeros(params0.size), sigma=1.0, seed=int(seed) % (2**31))

    def movement(x):
        p = params0 + scale * x
        p[n_basis * dof] = max(p[n_basis * dof], cfg.min_duration)
        return generalizer.to_dmp(p, start)

    dmp0 = generalizer.to_dmp(params0, start)
    (out0,) = backend.map_execute(task, [(dmp0, query, rollout_seed(seed, 0, 0))])
    rewards, best = [float(out0.reward)], (float(out0.reward), dmp0)
    if rewards[0] >= cfg.threshold:
        return {"accepted": True, "executions": 1, "reward": rewards[0], "movement": dmp0}
    gen = 0
    while len(rewards) < cfg.max_executions:
        gen += 1
        k = min(opt.population_size, cfg.max_executions - len(rewards))
        xs = [opt.ask() for _ in range(opt.population_size)]
        dmps = [movement(x) for x in xs[:k]]
        outs = backend.map_execute(task, [(d, query, rollout_seed(seed, gen, i)) for i, d in enumerate(dmps)])
        rs = [float(o.reward) for o in outs]
        for i, (r, d) in enumerate(zip(rs, dmps)):
            rewards.append(r)
            if r > best[0]:
                best = (r, d)
            if r >= cfg.threshold:
                return {"accepted": True, "executions": len(rewards), "reward": r, "movement": d}
        if k < opt.population_size:
            break
        opt.tell([(x, 1.0 - r) for x, r in zip(xs, rs)])
    return {"accepted": False, "executions": len(rewards), "reward": best[0], "movement": best[1]}


def compare_searches(task, generalizer, queries, cfg, seed, backend, weight_noise) -> dict:
    """The three searches at every query (seeds from ``rollout_seed(seed, 7, i)``)."""
    from dataclasses import replace

    baseline_a = replace(cfg, query_noise=0.0, kappa=0.0, weight_noise=weight_noise)
    out = {}
    for name in ("structured", "power_pi2_full", "cmaes"):
        rows, t0 = [], time.perf_counter()
        for i, q in enumerate(queries):
            s = rollout_seed(seed, 7, i)
            reference = generalizer.predict(q)
            if name == "cmaes":
                res = cmaes_search(task, generalizer, q, cfg, s, backend, weight_noise)
            else:
                r = structured_search(task, generalizer, q, config=cfg if name == "structured" else baseline_a,
                                      seed=s, backend=backend)
                res = {"accepted": r.accepted, "executions": r.executions, "reward": r.reward, "movement": r.movement}
            rows.append({"query": [float(v) for v in q], "accepted": bool(res["accepted"]),
                         "executions": int(res["executions"]), "reward": float(res["reward"]),
                         "rms_to_reference_rad": rms_to_reference(res["movement"], reference)})
        ok = [r for r in rows if r["accepted"]]
        out[name] = {
            "success_rate": len(ok) / len(rows),
            "executions": float(np.mean([r["executions"] if r["accepted"] else cfg.max_executions for r in rows])),
            "executions_successful": float(np.mean([r["executions"] for r in ok])) if ok else None,
            "rms_to_reference_rad": float(np.mean([r["rms_to_reference_rad"] for r in rows])),
            "wall_time_s": time.perf_counter() - t0,
            "per_query": rows,
        }
    return out


def one_seed(experiment, demos_db: Path, work: Path, seed: int, args, cfg, backend) -> dict:
    task = experiment.make_task()
    db = work / f"seed{seed}.db"
    shutil.copy(demos_db, db)
    t0 = time.perf_counter()
    with KnowledgeBase(db) as kb:
        gen0, _ = fit_on_sources(args.method, kb, task.name, ("demonstration",))
        design = planned_design(task, kb, args.add, seed, run="bench")
        test_queries = experiment.test_queries(task, kb.queries(task.name, "demonstration"), quick=args.quick,
                                               avoid=design)
        before = evaluate_generalization(task, gen0, test_queries, metrics=experiment.metrics, seed=seed,
                                         backend=backend)
        t1 = time.perf_counter()
        expansion = practice(experiment, task, kb, args.add, method=args.method, config=cfg, seed=seed,
                             backend=backend, run="bench", progress=False)
        t2 = time.perf_counter()
        gen1, ids = fit_on_sources(args.method, kb, task.name)
        after = evaluate_generalization(task, gen1, test_queries, metrics=experiment.metrics, seed=seed,
                                        backend=backend)
        learned = [mv for mv in kb.movements(task.name, "practice", with_trajectory=False)]
        similarity = [rms_to_reference(dmp_from_movement(mv), gen0.predict(mv.query)) for mv in learned]
    accepted = len(expansion.added_ids)
    search_queries = expansion.design[: args.search_queries]
    comparison = compare_searches(task, gen0, search_queries, cfg, seed, backend, args.baseline_weight_noise)
    return {
        "seed": seed,
        "before": before["mean"],
        "after": after["mean"],
        "examples_after": len(ids),
        "expansion": {
            "design_points": int(expansion.design.shape[0]),
            "accepted": accepted,
            "total_executions": int(expansion.total_executions),
            "executions_per_accepted": expansion.total_executions / accepted if accepted else None,
            "rms_to_reference_rad": float(np.mean(similarity)) if similarity else None,
            "wall_time_s": t2 - t1,
            "executions_per_point": [int(e["executions"]) for e in expansion.history],
        },
        "after_queries": after["queries"],
        "searches": comparison,
        "wall_time_s": time.perf_counter() - t0,
    }


def _stats(values) -> dict:
    vals = [float(v) for v in values if v is not None]
    if not vals:
        return {"mean": None, "std": None, "n": 0}
    return {"mean": float(np.mean(vals)), "std": float(np.std(vals)), "n": len(vals)}


def aggregate(runs) -> dict:
    agg = {}
    for when in ("before", "after"):
        for k in runs[0][when]:
            agg[f"{when}.{k}"] = _stats(r[when][k] for r in runs)
    for k in ("accepted", "executions_per_accepted", "rms_to_reference_rad", "wall_time_s"):
        agg[f"expansion.{k}"] = _stats(r["expansion"][k] for r in runs)
    for name in runs[0]["searches"]:
        for k in ("success_rate", "executions", "executions_successful", "rms_to_reference_rad", "wall_time_s"):
            agg[f"searches.{name}.{k}"] = _stats(r["searches"][name][k] for r in runs)
    return agg


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="pouring", choices=("pouring", "reach3"))
    p.add_argument("--seeds", type=int, default=None, help="number of seeds (0..n-1); default 3, --quick 1")
    p.add_argument("--add", type=int, default=None, help="new movements per seed; default 40, --quick 4")
    p.add_argument("--search-queries", type=int, default=None,
                   help="design points where the three searches are compared; default 5, --quick 2")
    p.add_argument("--quick", action="store_true", help="small sizes (minutes) and the quick test queries")
    p.add_argument("--method", choices=("gpr", "lwr"), default="gpr")
    p.add_argument("--threshold", type=float, default=None)
    p.add_argument("--max-executions", type=int, default=None)
    p.add_argument("--baseline-weight-noise", type=float, default=0.1)
    p.add_argument("--backend", default="process", choices=("serial", "process", "ray"))
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--demos", type=Path, default=None, help="database with the demonstrations (else recorded)")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = p.parse_args(argv)
    args.seeds = args.seeds if args.seeds is not None else (1 if args.quick else 3)
    args.add = args.add if args.add is not None else (4 if args.quick else 40)
    args.search_queries = args.search_queries if args.search_queries is not None else (2 if args.quick else 5)
    args.search_queries = min(args.search_queries, args.add)
    experiment = get_experiment(args.task)
    overrides = {k: v for k, v in (("threshold", args.threshold), ("max_executions", args.max_executions))
                 if v is not None}
    cfg = experiment.search_config(**overrides)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, make_backend(args.backend, args.workers) as backend:
        work = Path(tmp)
        demos_db = work / "demos.db"
        if args.demos is not None:
            with KnowledgeBase(args.demos, readonly=True) as src, KnowledgeBase(demos_db, create=True) as dst:
                dst.add_many(src.movements(experiment.name, "demonstration"))
        else:
            with KnowledgeBase(demos_db, create=True) as kb:
                record_demonstrations(experiment, experiment.make_task(), kb, seed=0, backend=backend)
        runs = []
        for seed in range(args.seeds):
            runs.append(one_seed(experiment, demos_db, work, seed, args, cfg, backend))
            print(f"seed {seed} done ({runs[-1]['wall_time_s']:.0f} s)", file=sys.stderr, flush=True)
    report = {
        "benchmark": "practice",
        "task": args.task,
        "sizes": {"seeds": args.seeds, "add": args.add, "search_queries": args.search_queries, "quick": args.quick},
        "search": {"threshold": cfg.threshold, "max_executions": cfg.max_executions, "method": args.method,
                   "baseline_weight_noise": args.baseline_weight_noise},
        "aggregate": aggregate(runs),
        "runs": runs,
        "paper": experiment.paper,
        "wall_time_s": time.perf_counter() - t0,
    }
    text = json.dumps(report, indent=1)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
