"""``kinpractice practice TASK``: grow a knowledge database by autonomous practice (the structured-exploration paper, section III)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from kinpractice.commands._tasks import add_backend_options, add_task_argument, check_workers, spec_of

#: Names of ``kinpractice.learn.structured.SEARCH_VARIANTS`` (kept here so building the parser imports no learner).
SEARCH_VARIANT_NAMES = ("informed", "plain")

EPILOG = """\
The run is resumable: every new movement (and every rejected query point) is
committed to the database together with the run's progress. After Ctrl-C or a
crash, run the same command again: it continues where it stopped and ends with
the same database as an uninterrupted run. Rerunning a finished run does nothing.
A second, different practice run on the same database needs another --run name.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "practice",
        help="add practised movements to a knowledge database (the structured-exploration paper); resumable",
        description="Expand a knowledge database autonomously: at new, uniformly spread query points,\n"
        "generalize from the database, refine by PoWER + PI^2 in the structured space, and add\n"
        "the movements that reach the reward threshold (the structured-exploration paper, section III).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_task_argument(parser, "practise")
    parser.add_argument("--db", type=Path, required=True, help="knowledge database with the demonstrations (must exist); grows in place")
    parser.add_argument("--add", type=int, required=True, metavar="N", help="number of new query points to practise (the paper: 40)")
    add_search_options(parser)
    parser.add_argument("--run", default="practice", help="name of the run in the database (default: practice)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.set_defaults(func=run)


def add_search_options(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``practice`` and ``reproduce``: seed, backend, generalizer and search budget."""
    parser.add_argument("--seed", type=int, default=0, help="run seed (design points and every search; default 0)")
    add_backend_options(parser)
    parser.add_argument("--method", choices=("gpr", "lwr"), default="gpr",
                        help="generalization: Gaussian process regression (the paper's) or locally weighted regression")
    parser.add_argument("--max-executions", type=int, default=None, metavar="N",
                        help="budget of task executions per new movement (default: the task's, 40)")
    parser.add_argument("--threshold", type=float, default=None, metavar="R",
                        help="accept a movement whose terminal reward R reaches this (default: the task's)")
    parser.add_argument("--acceptance", choices=("paper", "any-rollout"), default=None,
                        help="which executions may be accepted: the step-5 evaluation only, in the paper's order "
                        "(default), or also an exploratory rollout that reaches the threshold")
    parser.add_argument("--search", choices=SEARCH_VARIANT_NAMES, default=None,
                        help="'plain': the structured search as the paper writes it (raw rewards as PoWER's "
                        "weights, the design's order, the library's default exploration of query, goal, duration and "
                        "weights with 4 rollouts per epoch); 'informed': exponentiated PoWER weights, practice where "
                        "the GPR's predictive std is smallest first, the task's own exploration (default: the "
                        "task's; pouring: informed, without exploring the DMP weights)")
    add_sensor_option(parser)


def add_sensor_option(parser: argparse.ArgumentParser) -> None:
    """``--ideal``: the task's sensor noise and trial-to-trial variation switched off."""
    parser.add_argument("--ideal", action="store_true",
                        help="ideal sensors and identical trials (default: the task's noisy sensor and world models)")


def apply_sensor_option(experiment, args: argparse.Namespace) -> None:
    """Switch the experiment's task to ideal sensors when ``--ideal`` was given."""
    if getattr(args, "ideal", False):
        experiment.use_ideal_sensors()


def search_config(experiment, args: argparse.Namespace):
    """The task's search configuration with the command-line overrides (validated)."""
    overrides = {}
    if args.max_executions is not None:
        overrides["max_executions"] = args.max_executions
    if args.threshold is not None:
        overrides["threshold"] = args.threshold
    if getattr(args, "acceptance", None) is not None:
        overrides["acceptance"] = args.acceptance
    if getattr(args, "search", None) is not None:
        from kinpractice.learn.structured import SEARCH_VARIANTS

        overrides.update(SEARCH_VARIANTS[args.search])
    cfg = experiment.search_config(**overrides)
    cfg.validate()
    return cfg


def run(args: argparse.Namespace, callback=None) -> int:
    """Run ``kinpractice practice``; ``callback`` receives every ExpansionProgress (tests interrupt through it)."""
    from kinpractice.experiments.console import stdout_to_stderr
    from kinpractice.experiments.practice import practice
    from kinpractice.knowledge import KnowledgeBase

    from kinpractice.commands._output import check_seed, output_file

    experiment = spec_of(args)
    apply_sensor_option(experiment, args)
    cfg = search_config(experiment, args)
    check_workers(args)
    check_seed(args.seed)
    if args.add < 1:
        raise ValueError(f"--add must be a positive number of new movements, got {args.add}")
    if not args.run.strip() or ":" in args.run:
        raise ValueError(f"--run must be a non-empty name without ':', got {args.run!r}")
    output_file(args.db, "--db", must_exist=True)
    with KnowledgeBase(args.db) as kb, stdout_to_stderr():
        task = experiment.make_task()
        result = practice(experiment, task, kb, args.add, method=args.method, config=cfg, seed=args.seed,
                          backend=args.backend, workers=args.workers, run=args.run, callback=callback)
        total = kb.count(task.name, "demonstration") + kb.count(task.name, "practice")
    accepted = len(result.added_ids)
    summary = {
        "task": task.name,
        "db": str(args.db),
        "design_points": int(result.design.shape[0]),
        "accepted": accepted,
        "total_executions": int(result.total_executions),
        "executions_per_accepted": result.total_executions / accepted if accepted else None,
        "resumed_at": int(result.resumed_at),
        "examples_in_db": total,
    }
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        per = f"{summary['executions_per_accepted']:.1f}" if accepted else "n/a"
        if result.resumed_at >= summary["design_points"]:
            resumed = " (finished before; nothing to do)"
        elif result.resumed_at:
            resumed = f" (resumed at point {result.resumed_at + 1})"
        else:
            resumed = ""
        print(f"practised {summary['design_points']} query points of {task.name}{resumed}: {accepted} movements "
              f"accepted, {summary['total_executions']} executions ({per} per accepted movement); "
              f"{args.db} now holds {total} example movements")
    return 0
