"""The structured-exploration paper's learning efficiency: four searches on the same queries and seeds, fairly tuned; prints JSON.

For every evaluation seed:

1. a knowledge database with the teacher's demonstrations recorded with that seed (each seed its
   own demonstrations; or copied from ``--demos``);
2. generalization alone at the in-between test queries (Fig. 5) with the demonstrations only,
   kept at least 0.1 (normalized) from every demonstrated and practised query;
3. the expansion by ``--add`` practised movements (section III; ``expand_database``) with the
   task's search configuration: executions per accepted movement, and the accepted movements'
   RMS joint distance to the reference ``G(q)`` of the demonstrations;
4. generalization again at the same test queries;
5. at the first ``--search-queries`` design points of this seed, four searches, all started from
   ``G(q)`` of the demonstrations-only database, with the same budget, threshold and acceptance:

   - ``structured``: the task's structured search (``search_config`` with
     ``SEARCH_VARIANTS["informed"]``): PoWER weighs its kept rollouts by exponentiated rewards
     (``power_h = 10``); its expansion practises the design points where the GPR's predictive
     std is smallest first;
   - ``structured_plain``: the structured search as the paper writes it, raw rewards as PoWER's
     weights, the design's order, the library's default exploration (``SEARCH_VARIANTS["plain"]``:
     K = 4, query, goal, duration and weights explored);
   - ``power_pi2_full``: PoWER + PI^2 without the structure: no query-point exploration
     (``query_noise = 0``), no reference term of eq. 6 (``kappa = 0``), the weights explored
     with ``--baseline-weight-noise`` of each DoF's RMS weight;
   - ``cmaes``: CMA-ES (the ``cmaes`` package, ask/tell, default population ``4 + 3 ln n``)
     over the DMP parameters ``[w, tau, g]`` as offsets from ``G(q)``, scaled per parameter by
     the exploration of ``power_pi2_full``, minimizing ``1 - R``; a generation runs in
     parallel, its executions counted up to the first one reaching the threshold.

Fair step sizes: before any evaluation seed, every method's exploration is multiplied by each of
``--tune-factors`` (default 0.5, 1, 2) and run at the same ``--tune-queries`` queries of each of
the ``--tune-seeds`` tuning seeds (100, 101, ...: their own demonstrations, design points from
another design seed, never an evaluation seed or query); the factor with the fewest executions on
average (a failure counts the whole budget, ties to the smaller factor) is used on the evaluation
seeds. Same procedure, same budget, for every method.

Reported per method: success rate, executions to acceptance (failures count the whole budget;
``executions_successful`` averages only the successes), RMS distance to ``G(q)`` of the best
movement, wall time; and over all (seed, query) pairs the paired difference of executions
``structured - other`` with a 95 % confidence interval (Student t).

Usage::

    python benchmarks/bench_practice.py --quick                    # pouring, 1 seed, small
    python benchmarks/bench_practice.py --seeds 5 --add 40         # pouring, hours
    python benchmarks/bench_practice.py --task reach3 --seeds 5    # synthetic numpy task, minutes
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy import stats

from kinpractice.experiments import get_experiment
from kinpractice.experiments.evaluation import evaluate_generalization
from kinpractice.experiments.pipeline import fit_on_sources, record_demonstrations
from kinpractice.experiments.practice import practice
from kinpractice.knowledge import KnowledgeBase
from kinpractice.learn import (design_queries, dmp_from_movement, make_backend, planned_design, rollout_seed,
                               structured_search)
from kinpractice.learn.structured import SEARCH_VARIANTS

N_GRID = 50
METHODS = ("structured", "structured_plain", "power_pi2_full", "cmaes")
#: First tuning seed: tuning never sees an evaluation seed (0, 1, ...).
TUNE_SEED0 = 100
#: Design seed of the tuning queries, offset from the tuning seed so they are not its expansion's points.
TUNE_DESIGN_OFFSET = 1000


def rms_to_reference(dmp, reference, n: int = N_GRID) -> float:
    """RMS over a normalized time grid (s_j = j / (n - 1) of each duration) of ||y(s) - y~(s)||, radians."""
    def grid(d):
        dt = d.tau / (n - 1)
        return d.rollout(dt, d.tau).y[:n]

    a, b = grid(dmp), grid(reference)
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def cmaes_search(task, generalizer, query, cfg, seed, backend, weight_noise, factor=1.0):
    """CMA-ES over [w, tau, g] offsets from G(q), scaled by ``factor`` times the baseline's exploration."""
    from cmaes import CMA

    params0, start = generalizer.predict_parameters(query)
    n_basis, dof = generalizer.n_basis_, generalizer.dof_
    w0 = params0[: n_basis * dof].reshape(dof, n_basis)
    rms_w = np.sqrt(np.mean(w0**2, axis=1))
    scale = factor * np.concatenate([np.repeat(weight_noise * np.maximum(rms_w, 1e-6), n_basis), [cfg.duration_noise],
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


def scaled(cfg, factor: float):
    """``cfg`` with every exploration standard deviation multiplied by ``factor``."""
    return replace(cfg, query_noise=np.asarray(cfg.query_noise, dtype=float) * factor,
                   goal_noise=np.asarray(cfg.goal_noise, dtype=float) * factor,
                   duration_noise=cfg.duration_noise * factor, weight_noise=cfg.weight_noise * factor)


def method_configs(cfg, weight_noise) -> dict:
    """The nominal configuration of every structured-search method (CMA-ES reads the baseline's)."""
    plain = replace(cfg, **SEARCH_VARIANTS["plain"])
    return {
        "structured": replace(cfg, **SEARCH_VARIANTS["informed"]),
        "structured_plain": plain,
        "power_pi2_full": replace(plain, query_noise=0.0, kappa=0.0, weight_noise=weight_noise),
        "cmaes": replace(plain, query_noise=0.0, kappa=0.0, weight_noise=weight_noise),
    }


def run_search(name, task, generalizer, q, cfg, seed, backend, factor) -> dict:
    reference = generalizer.predict(q)
    t0 = time.perf_counter()
    if name == "cmaes":
        res = cmaes_search(task, generalizer, q, cfg, seed, backend, cfg.weight_noise, factor)
    else:
        r = structured_search(task, generalizer, q, config=scaled(cfg, factor), seed=seed, backend=backend)
        res = {"accepted": r.accepted, "executions": r.executions, "reward": r.reward, "movement": r.movement}
    return {"query": [float(v) for v in q], "accepted": bool(res["accepted"]), "executions": int(res["executions"]),
            "reward": float(res["reward"]), "rms_to_reference_rad": rms_to_reference(res["movement"], reference),
            "wall_time_s": time.perf_counter() - t0}


def cost(rows, budget: int) -> float:
    """Mean executions, a search that was not accepted counting the whole budget."""
    return float(np.mean([r["executions"] if r["accepted"] else budget for r in rows]))


def seed_database(experiment, task, work: Path, seed: int, demos: Path | None, backend) -> Path:
    """A database with the demonstrations of ``seed`` (recorded with it, or copied from ``demos``)."""
    db = work / f"seed{seed}.db"
    with KnowledgeBase(db, create=True) as kb:
        if demos is not None:
            with KnowledgeBase(demos, readonly=True) as src:
                kb.add_many(src.movements(experiment.name, "demonstration"))
        else:
            record_demonstrations(experiment, task, kb, seed=seed, backend=backend)
    return db


def tune(experiment, task, work, args, configs, backend) -> dict:
    """Every method's exploration factor by the same procedure and budget on the tuning seeds."""
    out = {}
    tuning = []
    for j in range(args.tune_seeds):
        seed = TUNE_SEED0 + j
        db = seed_database(experiment, task, work, seed, args.demos, backend)
        with KnowledgeBase(db, readonly=True) as kb:
            gen, _ = fit_on_sources(args.method, kb, task.name, ("demonstration",),
                                    experiment.generalizer_options(args.method))
            qs = design_queries(task.query_space, args.tune_queries, kb.queries(task.name), TUNE_DESIGN_OFFSET + seed,
                                min_distance=0.1)
        tuning.append((seed, gen, qs))
    for name in METHODS:
        trials = {}
        for factor in args.tune_factors:
            rows = [run_search(name, task, gen, q, configs[name], rollout_seed(seed, 9, i), backend, factor)
                    for seed, gen, qs in tuning for i, q in enumerate(qs)]
            trials[str(factor)] = {"executions": cost(rows, configs[name].max_executions),
                                   "success_rate": float(np.mean([r["accepted"] for r in rows])), "per_query": rows}
        best = min(args.tune_factors, key=lambda f: (trials[str(f)]["executions"], f))
        out[name] = {"factor": float(best), "trials": trials}
        print(f"tuned {name}: factor {best} ({trials[str(best)]['executions']:.1f} executions)", file=sys.stderr,
              flush=True)
    return out


def compare_searches(task, generalizer, queries, configs, factors, seed, backend) -> dict:
    """The four searches at every query (seeds ``rollout_seed(seed, 7, i)``), each with its tuned factor."""
    out = {}
    for name in METHODS:
        cfg = configs[name]
        rows = [run_search(name, task, generalizer, q, cfg, rollout_seed(seed, 7, i), backend, factors[name])
                for i, q in enumerate(queries)]
        ok = [r for r in rows if r["accepted"]]
        out[name] = {
            "factor": factors[name],
            "success_rate": len(ok) / len(rows),
            "executions": cost(rows, cfg.max_executions),
            "executions_successful": float(np.mean([r["executions"] for r in ok])) if ok else None,
            "rms_to_reference_rad": float(np.mean([r["rms_to_reference_rad"] for r in rows])),
            "wall_time_s": float(sum(r["wall_time_s"] for r in rows)),
            "per_query": rows,
        }
    return out


def one_seed(experiment, work: Path, seed: int, args, cfg, configs, factors, backend) -> dict:
    task = experiment.make_task()
    t0 = time.perf_counter()
    db = seed_database(experiment, task, work, seed, args.demos, backend)
    with KnowledgeBase(db) as kb:
        gen0, _ = fit_on_sources(args.method, kb, task.name, ("demonstration",), experiment.generalizer_options(args.method))
        design = planned_design(task, kb, args.add, seed, run="bench")
        test_queries = experiment.test_queries(task, kb.queries(task.name, "demonstration"), quick=args.quick,
                                               avoid=design)
        before = evaluate_generalization(task, gen0, test_queries, metrics=experiment.metrics, seed=seed,
                                         backend=backend)
        t1 = time.perf_counter()
        expansion = None
        if args.add > 0 and not args.no_expansion:
            expansion = practice(experiment, task, kb, args.add, method=args.method, config=cfg, seed=seed,
                                 backend=backend, run="bench", progress=False)
        t2 = time.perf_counter()
        gen1, ids = fit_on_sources(args.method, kb, task.name, options=experiment.generalizer_options(args.method))
        after = evaluate_generalization(task, gen1, test_queries, metrics=experiment.metrics, seed=seed,
                                        backend=backend) if expansion is not None else before
        learned = [mv for mv in kb.movements(task.name, "practice", with_trajectory=False)]
        similarity = [rms_to_reference(dmp_from_movement(mv), gen0.predict(mv.query)) for mv in learned]
    comparison = compare_searches(task, gen0, design[: args.search_queries], configs, factors, seed, backend)
    accepted = len(expansion.added_ids) if expansion is not None else 0
    return {
        "seed": seed,
        "before": before["mean"],
        "after": after["mean"],
        "examples_after": len(ids),
        "expansion": None if expansion is None else {
            "design_points": int(expansion.design.shape[0]),
            "accepted": accepted,
            "total_executions": int(expansion.total_executions),
            "executions_per_accepted": expansion.total_executions / accepted if accepted else None,
            "rms_to_reference_rad": float(np.mean(similarity)) if similarity else None,
            "wall_time_s": t2 - t1,
            "executions_per_point": [int(e["executions"]) for e in expansion.history],
            "order": [int(e["index"]) for e in expansion.history],
        },
        "after_queries": after["queries"],
        "searches": comparison,
        "wall_time_s": time.perf_counter() - t0,
    }


def _stats(values) -> dict:
    vals = [float(v) for v in values if v is not None]
    if not vals:
        return {"mean": None, "std": None, "n": 0}
    return {"mean": float(np.mean(vals)), "std": float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0,
            "n": len(vals)}


def paired_difference(a, b) -> dict:
    """Mean of ``a - b`` over pairs with a 95 % Student-t confidence interval."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if d.size < 2:
        return {"mean": float(d.mean()) if d.size else None, "ci95": None, "n": int(d.size)}
    half = float(stats.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / np.sqrt(d.size))
    return {"mean": float(d.mean()), "ci95": [float(d.mean() - half), float(d.mean() + half)], "n": int(d.size)}


def aggregate(runs, budget: int) -> dict:
    agg = {}
    for when in ("before", "after"):
        for k in runs[0][when]:
            agg[f"{when}.{k}"] = _stats(r[when][k] for r in runs)
    if runs[0]["expansion"] is not None:
        for k in ("accepted", "executions_per_accepted", "rms_to_reference_rad", "wall_time_s"):
            agg[f"expansion.{k}"] = _stats(r["expansion"][k] for r in runs)
    per_pair = {name: [row["executions"] if row["accepted"] else budget
                       for r in runs for row in r["searches"][name]["per_query"]] for name in METHODS}
    for name in METHODS:
        agg[f"searches.{name}.executions_per_search"] = _stats(per_pair[name])
        for k in ("success_rate", "executions_successful", "rms_to_reference_rad", "wall_time_s"):
            agg[f"searches.{name}.{k}"] = _stats(r["searches"][name][k] for r in runs)
    for name in METHODS[1:]:
        agg[f"paired.structured_minus_{name}"] = paired_difference(per_pair["structured"], per_pair[name])
    return agg


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="pouring", choices=("pouring", "reach3"))
    p.add_argument("--seeds", type=int, default=None, help="evaluation seeds 0..n-1; default 5, --quick 1")
    p.add_argument("--add", type=int, default=None, help="new movements per seed; default 40, --quick 4")
    p.add_argument("--no-expansion", action="store_true", help="only the search comparison (no database expansion)")
    p.add_argument("--search-queries", type=int, default=None,
                   help="design points where the searches are compared; default 5, --quick 2")
    p.add_argument("--tune-seeds", type=int, default=None, help="tuning seeds 100..; default 2, --quick 1")
    p.add_argument("--tune-queries", type=int, default=None, help="tuning queries per tuning seed; default 3, --quick 2")
    p.add_argument("--tune-factors", type=float, nargs="+", default=[0.5, 1.0, 2.0],
                   help="exploration factors every method is tuned over")
    p.add_argument("--quick", action="store_true", help="small sizes and the quick test queries")
    p.add_argument("--method", choices=("gpr", "lwr"), default="gpr")
    p.add_argument("--threshold", type=float, default=None)
    p.add_argument("--max-executions", type=int, default=None)
    p.add_argument("--baseline-weight-noise", type=float, default=0.1)
    p.add_argument("--backend", default="process", choices=("serial", "process", "ray"))
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--demos", type=Path, default=None,
                   help="database whose demonstrations every seed copies (default: each seed records its own)")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON here")
    args = p.parse_args(argv)
    args.seeds = args.seeds if args.seeds is not None else (1 if args.quick else 5)
    args.add = args.add if args.add is not None else (4 if args.quick else 40)
    args.search_queries = args.search_queries if args.search_queries is not None else (2 if args.quick else 5)
    args.search_queries = min(args.search_queries, max(args.add, 1))
    args.tune_seeds = args.tune_seeds if args.tune_seeds is not None else (1 if args.quick else 2)
    args.tune_queries = args.tune_queries if args.tune_queries is not None else (2 if args.quick else 3)
    experiment = get_experiment(args.task)
    overrides = {k: v for k, v in (("threshold", args.threshold), ("max_executions", args.max_executions))
                 if v is not None}
    cfg = experiment.search_config(**overrides)
    configs = method_configs(cfg, args.baseline_weight_noise)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, make_backend(args.backend, args.workers) as backend:
        work = Path(tmp)
        task = experiment.make_task()
        tuned = tune(experiment, task, work, args, configs, backend)
        factors = {name: tuned[name]["factor"] for name in METHODS}
        runs = []
        for seed in range(args.seeds):
            runs.append(one_seed(experiment, work, seed, args, cfg, configs, factors, backend))
            print(f"seed {seed} done ({runs[-1]['wall_time_s']:.0f} s)", file=sys.stderr, flush=True)
    report = {
        "benchmark": "practice",
        "task": args.task,
        "sizes": {"seeds": args.seeds, "add": args.add, "search_queries": args.search_queries, "quick": args.quick,
                  "tune_seeds": args.tune_seeds, "tune_queries": args.tune_queries,
                  "tune_factors": args.tune_factors},
        "search": {"threshold": cfg.threshold, "max_executions": cfg.max_executions, "method": args.method,
                   "acceptance": cfg.acceptance, "power_h": cfg.power_h, "uncertainty_scaled": cfg.uncertainty_scaled,
                   "order": cfg.order, "n_best": cfg.n_best, "baseline_weight_noise": args.baseline_weight_noise},
        "sensors": experiment.sensor_description(experiment.make_task()),
        "tuning": tuned,
        "aggregate": aggregate(runs, cfg.max_executions),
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
