"""The ``kinpractice`` command line.

Subcommands live in :mod:`kinpractice.commands`; every module there defines
``register(subparsers)`` and sets ``func`` on its parser(s). A user mistake
(``ValueError``, ``FileNotFoundError``, ``UserError``, no display for the GUI) is printed as one line
on stderr with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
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
