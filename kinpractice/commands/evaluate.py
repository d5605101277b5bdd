"""``kinpractice evaluate TASK``: generalization alone (no learning) at test queries (the structured-exploration paper, Fig. 5)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from kinpractice.commands._tasks import add_backend_options, add_task_argument, check_workers, spec_of
from kinpractice.commands.practice import add_sensor_option


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "evaluate",
        help="execute the generalized movement G(q) at test queries and report reward and task errors",
        description="Fit the generalizer to the database and execute G(q) once at every test query, "
        "without any learning. By default the test queries lie between the training queries "
        "(the structured-exploration paper, Fig. 5).",
    )
    add_task_argument(parser, "evaluate")
    parser.add_argument("--db", type=Path, required=True, help="knowledge database (read only)")
    parser.add_argument("--queries", type=Path, default=None, metavar="FILE",
                        help="JSON list of test queries, e.g. [[x, y, v], ...] in the task's units")
    parser.add_argument("--quick", action="store_true", help="fewer default test queries")
    parser.add_argument("--method", choices=("gpr", "lwr"), default="gpr", help="generalization method (default gpr)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the rollouts (default 0)")
    parser.add_argument("--trials", type=int, default=1,
                        help="execute every query in this many trials, trial k with the seed SEED + k, and "
                        "report the mean and std over the trials (default 1)")
    add_backend_options(parser)
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    add_sensor_option(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from kinpractice.experiments.console import stdout_to_stderr
    from kinpractice.experiments.evaluation import (
        evaluate_generalization,
        evaluate_trials,
        load_queries_file,
        make_generalizer,
    )
    from kinpractice.knowledge import KnowledgeBase
    from kinpractice.learn import fit_generalizer, make_backend

    from kinpractice.commands.practice import apply_sensor_option

    experiment = spec_of(args)
    apply_sensor_option(experiment, args)
    check_workers(args)
    if args.trials < 1:
        raise ValueError(f"--trials must be at least 1, got {args.trials}")
    task = experiment.make_task()
    queries = None
    if args.queries is not None:
        queries = load_queries_file(args.queries, task.query_space, check=getattr(task, "check_query", None))
    with KnowledgeBase(args.db, readonly=True) as kb:
        generalizer = fit_generalizer(make_generalizer(args.method, experiment.generalizer_options(args.method)), kb,
                                      task.name)
        n_examples = int(generalizer.queries_.shape[0])
        if queries is None:
            # Away from every movement the generalizer was fitted to (demonstrated and practised).
            queries = experiment.test_queries(task, kb.queries(task.name, "demonstration"), quick=args.quick,
                                              avoid=kb.queries(task.name))
    with stdout_to_stderr(), make_backend(args.backend, args.workers) as backend:
        if args.trials == 1:
            result = evaluate_generalization(task, generalizer, queries, metrics=experiment.metrics, seed=args.seed,
                                             backend=backend)
        else:
            result = evaluate_trials(task, generalizer, queries, seeds=range(args.seed, args.seed + args.trials),
                                     metrics=experiment.metrics, backend=backend)
    report = {"task": task.name, "db": str(args.db), "method": args.method, "examples": n_examples,
              "units": {"reward": "1", **experiment.metric_units}, **result}
    if args.json:
        print(json.dumps(report, indent=1))
    elif args.trials == 1:
        print(format_evaluation(report, task.query_space))
    else:
        print(format_trials(report))
    return 0


def format_trials(report: dict) -> str:
    """One line per trial with its means, then the mean and std over the trials."""
    units = {k: ("" if u == "1" else u) for k, u in report["units"].items()}
    over = report["over_trials"]
    n_queries = report["trials"][0]["rollouts"]

    def cells(mean):
        return ", ".join(f"{k} {v:.4f} {units.get(k, '')}".rstrip() if v is not None else f"{k} -"
                         for k, v in mean.items())

    lines = [f"{report['task']}: generalization ({report['method']}, {report['examples']} examples) at "
             f"{n_queries} test queries in {len(report['trials'])} trials"]
    lines += [f"  seed {t['seed']}: {cells(t['mean'])}" for t in report["trials"]]
    lines.append(f"  mean over trials: {cells(over['mean'])}")
    lines.append(f"  std over trials:  {cells(over['std'])}")
    return "\n".join(lines)


def format_evaluation(report: dict, query_space) -> str:
    """A small table: one line per query, then the means."""
    metric_names = [k for k in report["mean"] if k != "reward"]
    # Dimensionless quantities (the reward, a hit count) carry no unit word.
    units = {k: ("" if u == "1" else u) for k, u in report["units"].items()}
    head = [f"{n} ({u})" for n, u in zip(query_space.names, query_space.units)] + ["R"] + [
        f"{k} ({units[k]})" if units.get(k) else k for k in metric_names]
    lines = [f"{report['task']}: generalization ({report['method']}, {report['examples']} examples) at "
             f"{report['rollouts']} test queries", "  " + "  ".join(f"{h:>14}" for h in head)]

    def fmt(v):
        return f"{v:14.4f}" if isinstance(v, float) else f"{'-':>14}"

    for row in report["queries"]:
        cells = [fmt(v) for v in row["query"]] + [fmt(row["reward"])] + [fmt(row[k]) for k in metric_names]
        lines.append("  " + "  ".join(cells) + (f"  failed: {row['failure']}" if row["failure"] else ""))
    mean = report["mean"]
    lines.append("  mean " + ", ".join([f"R {mean['reward']:.4f}"] + [
        f"{k} {mean[k]:.4f} {units.get(k, '')}".rstrip() if mean[k] is not None else f"{k} -" for k in metric_names]))
    return "\n".join(lines)
