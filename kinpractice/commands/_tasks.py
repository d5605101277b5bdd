"""The task argument every per-task command shares: any name of :mod:`kinpractice.tasks.registry`."""

from __future__ import annotations

import argparse


def add_task_argument(parser: argparse.ArgumentParser, verb: str) -> None:
    """Add the positional ``task``: a registered name or ``pkg.module:name`` (checked when the command runs)."""
    from kinpractice.tasks.registry import task_names

    parser.add_argument("task", metavar="TASK",
                        help=f"task to {verb}: {', '.join(task_names())}, or MODULE:NAME of a module that "
                        "registers a task (imported first)")


def spec_of(args: argparse.Namespace):
    """The :class:`~kinpractice.tasks.spec.TaskSpec` named by ``args.task`` (ValueError for an unknown name)."""
    from kinpractice.tasks.registry import get_spec

    return get_spec(args.task)


def check_workers(args: argparse.Namespace) -> None:
    """ValueError unless ``--workers`` is absent or a positive integer."""
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise ValueError(f"--workers must be a positive integer, got {args.workers}")


def add_backend_options(parser: argparse.ArgumentParser, default: str = "process") -> None:
    """``--backend`` and ``--workers``: where rollouts run."""
    parser.add_argument("--backend", choices=("serial", "process", "ray"), default=default,
                        help=f"where rollouts run (default: {default})")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")


def parse_query(text: str, task) -> "np.ndarray":  # noqa: F821
    """``"A,B,..."`` (the task's query units) -> a query validated by the task (``check_query`` if it has one)."""
    import numpy as np

    space = task.query_space
    parts = str(text).split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) != space.dim:
        form = ",".join(n.upper() for n in space.names)
        units = ", ".join(space.units)
        raise ValueError(f"--query must be {form} ({space.dim} numbers: {units}), got {text!r}")
    check = getattr(task, "check_query", None) or space.validate
    return np.asarray(check(values), dtype=float)
