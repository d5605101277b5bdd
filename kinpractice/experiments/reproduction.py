"""``kinpractice reproduce NAME``: what a reproducible experiment offers the command line.

A module of :mod:`kinpractice.experiments` that defines ``REPRODUCTION`` (a
:class:`Reproduction`) becomes the subcommand ``kinpractice reproduce NAME``
(``kinpractice/commands/reproduce.py`` finds it). :func:`seed_a_reproduction`
builds the one of a seed-A style experiment (demonstrate, evaluate, practise,
evaluate, figures) for any :class:`~kinpractice.experiments.base.TaskExperiment`;
an experiment of another shape (e.g. seed B's throwing study) gives its own
``add_arguments`` and ``run``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

__all__ = ["Reproduction", "seed_a_reproduction", "format_summary"]


@dataclass(frozen=True)
class Reproduction:
    """One ``kinpractice reproduce NAME`` subcommand.

    Attributes
    ----------
    name : str
        The subcommand word.
    help : str
        One line for ``kinpractice reproduce --help``.
    add_arguments : callable
        ``add_arguments(parser)`` adds the options.
    run : callable
        ``run(args) -> int`` (exit status); user mistakes raise ValueError.
    description : str
        Longer text for ``kinpractice reproduce NAME --help``.
    """

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    description: str = ""


def _fmt(v, unit: str = "") -> str:
    unit = "" if unit == "1" else unit  # dimensionless quantities (the reward) carry no unit word
    return "n/a" if v is None else (f"{v:.3f} {unit}".rstrip())


def format_summary(summary: dict, out: Path) -> str:
    """A few human lines from a seed-A ``summary.json``."""
    b, a, e = summary["before"]["mean"], summary["after"]["mean"], summary["expansion"]
    units = summary["units"]
    lines = [f"{summary['task']}: {summary['sizes']['demonstrations']} demonstrations + {e['accepted']} of "
             f"{e['design_points']} practised movements accepted ({e['total_executions']} executions, "
             f"{_fmt(e['executions_per_accepted'])} per accepted movement)"]
    lines.append(f"  generalization at {summary['sizes']['test_queries']} in-between test queries "
                 f"(before -> after):")
    for k in b:
        lines.append(f"    mean {k:<18} {_fmt(b[k], units.get(k, '')):>12} -> {_fmt(a.get(k), units.get(k, ''))}")
    for m, ev in (summary.get("other_generalizers") or {}).items():
        ob, oa = ev["before"]["mean"], ev["after"]["mean"]
        lines.append(f"  with {m} instead of {summary['method']}:")
        for k in ob:
            lines.append(f"    mean {k:<18} {_fmt(ob[k], units.get(k, '')):>12} -> {_fmt(oa.get(k), units.get(k, ''))}")
    paper = summary.get("paper") or {}
    if paper:
        lines.append("  the paper (seed A, real robot):")
    for k in ("fill_error_l", "spill_l"):
        if k in paper:
            lines.append(f"    mean {k:<18} {paper[k]['before']:>10.3f} l -> {paper[k]['after']:.3f} l")
    if "executions_per_new_movement" in paper:
        lines.append(f"    about {paper['executions_per_new_movement']} executions per new movement")
    lines.append(f"  report: {out / 'report.html'}; summary: {out / 'summary.json'}; database: {out / summary['database']}")
    lines.append("  figures: " + ", ".join(str(out / p) for p in summary["figures"].values()))
    lines.append(f"  wall time {summary['wall_time_s']:.0f} s")
    return "\n".join(lines)


def seed_a_reproduction(experiment_name: str, help: str, n_new: int, n_new_quick: int) -> Reproduction:
    """The ``reproduce`` subcommand of a seed-A experiment (see :func:`~kinpractice.experiments.pipeline.reproduce_seed_a`)."""

    def add_arguments(parser: argparse.ArgumentParser) -> None:
        from kinpractice.commands.practice import add_search_options

        parser.add_argument("--quick", action="store_true",
                            help=f"{n_new_quick} new movements instead of {n_new} and fewer test queries "
                            "(minutes on 2 cores)")
        parser.add_argument("--out", type=Path, default=Path(f"reproduce-{experiment_name}"),
                            help=f"report folder (default: ./reproduce-{experiment_name}; created if missing, its parent "
                            "directory must exist); a rerun continues in it")
        parser.add_argument("--add", type=int, default=None, metavar="N",
                            help=f"new movements to practise (default {n_new}, with --quick {n_new_quick})")
        parser.add_argument("--demos", type=Path, default=None, metavar="DB",
                            help="copy the demonstrations from this knowledge database (e.g. written by "
                            "`kinpractice record`) instead of recording them")
        add_search_options(parser)
        parser.add_argument("--json", action="store_true", help="print summary.json instead of the short summary")

    def run(args: argparse.Namespace) -> int:
        import json

        from kinpractice.commands.practice import apply_sensor_option, check_workers, search_config
        from kinpractice.experiments import get_experiment
        from kinpractice.experiments.console import stdout_to_stderr
        from kinpractice.experiments.pipeline import reproduce_seed_a

        experiment = get_experiment(experiment_name)
        apply_sensor_option(experiment, args)
        cfg = search_config(experiment, args)
        check_workers(args)
        if args.demos is not None and not args.demos.is_file():
            raise FileNotFoundError(f"--demos {args.demos} does not exist")
        n = args.add if args.add is not None else (n_new_quick if args.quick else n_new)
        if n < 1:
            raise ValueError(f"--add must be a positive number of new movements, got {n}")
        with stdout_to_stderr():
            summary = reproduce_seed_a(experiment, args.out, n_new=n, quick=args.quick, seed=args.seed,
                                       method=args.method, config=cfg, backend=args.backend, workers=args.workers,
                                       demos_from=args.demos)
        print(json.dumps(summary, indent=1) if args.json else format_summary(summary, args.out))
        return 0

    return Reproduction(
        name=experiment_name,
        help=help,
        add_arguments=add_arguments,
        run=run,
        description=help + ". Writes summary.json, knowledge.db and figures/ into --out. Resumable: after "
        "Ctrl-C run the same command again; recorded demonstrations, the practice state and finished "
        "evaluations in the folder's database are reused.",
    )
