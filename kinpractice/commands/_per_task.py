"""Commands with one sub-subcommand per task (``record pouring``, ``render throwing``...)."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def register_per_task(subparsers, command: str, help: str, *, modules: tuple[str, ...], hook: str,
                      functions: dict[str, Callable], function_help: str, out_help: str, seed_help: str,
                      out_suffix: str | None = None) -> None:
    """Add ``kinpractice COMMAND TASK ...``.

    A task module in ``modules`` defines ``<hook>(subparsers) -> task name`` and
    adds its own parser (its own options). A function in ``functions`` (task
    name -> ``func(args) -> exit code``) gets the common options ``--out`` and
    ``--seed``; ``function_help`` is formatted with the task name. For every
    task, ``--out`` (an output file, whose directory must exist; with the
    suffix ``out_suffix`` for the functions) and ``--seed`` are checked before
    the task's function runs.
    """
    p = subparsers.add_parser(command, help=help)
    tasks = p.add_subparsers(dest="task", metavar="TASK")
    registered = {getattr(importlib.import_module(name), hook)(tasks) for name in modules}
    for name in registered:
        sub = tasks.choices[name]
        # The task's own parser checks its own file types (render pouring --compare also writes .png).
        sub.set_defaults(func=_checked(sub.get_default("func"), None))
    for name, func in sorted(functions.items()):
        if name in registered:
            continue
        sub = tasks.add_parser(name, help=function_help.format(task=name))
        sub.add_argument("--out", required=True, help=out_help)
        sub.add_argument("--seed", type=int, default=0, help=seed_help)
        sub.set_defaults(func=_checked(func, out_suffix))

    def no_task(args) -> int:
        p.print_help()
        return 2

    p.set_defaults(func=no_task)


def _checked(func: Callable, out_suffix: str | None) -> Callable:
    """``func`` after the checks of the common options, so a bad one is refused before any work."""
    from kinpractice.commands._output import check_seed, output_file

    def run(args) -> int:
        if getattr(args, "out", None) is not None:
            output_file(args.out, suffix=out_suffix)
        if getattr(args, "seed", None) is not None:
            check_seed(args.seed)
        return func(args)

    run.__wrapped__ = func
    return run
