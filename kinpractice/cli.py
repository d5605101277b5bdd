"""The ``kinpractice`` command line.

Subcommands live in :mod:`kinpractice.commands`; every module there defines
``register(subparsers)`` and sets ``func`` on its parser(s). A user mistake
(``ValueError``, ``FileNotFoundError``, ``UserError``, no display for the GUI) is printed as one line
on stderr with exit status 2, never as a traceback.

The library reports progress through :mod:`logging`; the command line shows
its INFO messages on stderr (``--verbose``: DEBUG too, ``--quiet``: warnings
and errors only) and selects matplotlib's Agg backend, which needs no display.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys

from kinpractice import __version__
from kinpractice.sim.world import GuiUnavailableError


class UserError(Exception):
    """A mistake in what the user asked for: printed as one line, exit 2."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kinpractice",
        description="Teach a Talos-like arm by kinesthetic guiding, then let it practice.",
    )
    parser.add_argument("--version", action="version", version=f"kinpractice {__version__}")
    level = parser.add_mutually_exclusive_group()
    level.add_argument("-v", "--verbose", action="store_true", help="also show the library's debug messages")
    level.add_argument("-q", "--quiet", dest="quiet_log", action="store_true",
                       help="show only the library's warnings and errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    import kinpractice.commands as commands

    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):  # helpers shared by commands, not commands
            continue
        module = importlib.import_module(f"kinpractice.commands.{info.name}")
        module.register(subparsers)
    from kinpractice.commands._gui import GUI_COMMANDS, add_gui_options

    for name in GUI_COMMANDS:
        if name in subparsers.choices:
            add_gui_options(subparsers.choices[name])
    return parser


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a message is emitted (tests and tqdm replace it)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def setup_logging(verbose: bool = False, quiet: bool = False) -> None:
    """Show the library's log messages on stderr as ``kinpractice: message`` (INFO; DEBUG or WARNING)."""
    logger = logging.getLogger("kinpractice")
    logger.setLevel(logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO)
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("kinpractice: %(message)s"))
        logger.addHandler(handler)


def _select_agg_backend() -> None:
    # Through the environment, so matplotlib is imported only by commands that draw
    # (and worker processes inherit the choice); a user's own MPLBACKEND wins.
    import os

    os.environ.setdefault("MPLBACKEND", "Agg")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    setup_logging(args.verbose, args.quiet_log)
    _select_agg_backend()
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from kinpractice.commands._gui import apply_gui_options
    from kinpractice.progress import send_progress_to_stderr
    from kinpractice.sim.world import close_gui, set_default_gui

    send_progress_to_stderr()
    try:
        apply_gui_options(args)
        result = args.func(args)
    except (UserError, ValueError, FileNotFoundError, IsADirectoryError, PermissionError, GuiUnavailableError) as exc:
        # One line whatever the message holds (a file name or a quoted value may contain newlines).
        message = " ".join(str(exc).split())
        print(f"kinpractice {args.command}: error: {message}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        # Rollouts a cluster lost: one line, not a user mistake (exit 1); the run resumes when rerun.
        backends = sys.modules.get("kinpractice.learn.backends")
        if backends is None or not isinstance(exc, backends.BackendError):
            raise
        print(f"kinpractice {args.command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    except BrokenPipeError:
        # The reader of our output (e.g. `| head`) went away: not an error of ours.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"kinpractice {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        close_gui()
        set_default_gui(False)
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
