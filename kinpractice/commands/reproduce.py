"""``kinpractice reproduce NAME``: reproduce a paper's experiment end to end into a report folder.

Extension point: every module of :mod:`kinpractice.experiments` that defines
``REPRODUCTION`` (a :class:`kinpractice.experiments.reproduction.Reproduction`)
is a subcommand here, found at start-up. To add ``throwing``, write
``kinpractice/experiments/NAME.py`` with ``REPRODUCTION = Reproduction(
"throwing", help, add_arguments, run)``; nothing in this file changes. Those
modules must import only light modules at their top (numpy at most), so
that ``kinpractice --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil


def reproductions() -> tuple[list, dict]:
    """The ``REPRODUCTION`` objects of the modules of :mod:`kinpractice.experiments`, by name.

    Returns ``(reproductions, broken)``: ``broken`` maps a module that failed
    to import to its error, so that one unfinished experiment module does not
    take the whole command line down with it.
    """
    import kinpractice.experiments as experiments

    found, broken = {}, {}
    for info in pkgutil.iter_modules(experiments.__path__):
        try:
            module = importlib.import_module(f"kinpractice.experiments.{info.name}")
        except Exception as exc:  # reported when that reproduction is asked for, not at every start
            broken[info.name] = f"{type(exc).__name__}: {exc}"
            continue
        rep = getattr(module, "REPRODUCTION", None)
        if rep is not None:
            if rep.name in found:
                raise RuntimeError(f"two experiment modules define the reproduction {rep.name!r}")
            found[rep.name] = rep
    # The latent pipeline's reproductions are built in the command layer (they print).
    from kinpractice.commands.latent import REPRODUCTIONS

    for rep in REPRODUCTIONS:
        if rep.name in found:
            raise RuntimeError(f"two modules define the reproduction {rep.name!r}")
        found[rep.name] = rep
    return [found[k] for k in sorted(found)], broken


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="reproduce a paper's experiment end to end (report folder with summary, database, figures)",
        description="Reproduce a paper's experiment end to end into a report folder.",
    )
    names = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT")
    parser.set_defaults(func=lambda args: _missing(parser))
    found, broken = reproductions()
    for rep in found:
        sub = names.add_parser(rep.name, help=rep.help, description=rep.description or rep.help)
        try:
            rep.add_arguments(sub)
        except Exception as exc:
            broken[rep.name] = f"{type(exc).__name__}: {exc}"
            sub.set_defaults(func=_unavailable(rep.name, broken[rep.name]))
            continue
        sub.set_defaults(func=_checked(rep.run))
    for name, error in broken.items():
        if name not in {rep.name for rep in found}:
            sub = names.add_parser(name, help=f"(unavailable: {error})", add_help=False)
            sub.set_defaults(func=_unavailable(name, error))


def _checked(run):
    """``run`` after checking the report folder (``--out``) and ``--seed``, before any work."""
    from kinpractice.commands._output import check_seed, output_directory

    def checked(args: argparse.Namespace) -> int:
        if getattr(args, "out", None) is not None:
            output_directory(args.out, "--out")
        if getattr(args, "seed", None) is not None:
            check_seed(args.seed)
        return run(args)

    return checked


def _unavailable(name: str, error: str):
    def run(args: argparse.Namespace) -> int:
        raise ValueError(f"the reproduction {name!r} cannot be set up: {error}")

    return run


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2
