"""``--gui`` and ``--realtime`` on the commands that run the simulation (watch a run live in the pybullet GUI).

The options are added to every leaf parser of the commands in
:data:`GUI_COMMANDS` once the parser is built, so the per-task parsers of
those commands get them without knowing. With ``--gui`` every
:class:`~kinpractice.sim.world.World` the run builds without an explicit
``gui`` argument opens in the process's one GUI connection
(:func:`~kinpractice.sim.world.set_default_gui`), so the run is forced onto
the serial backend (worker processes have no GUI, and pybullet has one GUI
per process). ``--realtime`` paces the GUI worlds to the wall clock.
"""

from __future__ import annotations

import argparse

#: Commands whose runs can be watched.
GUI_COMMANDS = ("record", "render", "evaluate", "practice", "reproduce", "latent", "throw")


def _leaf_parsers(parser: argparse.ArgumentParser):
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield parser
        return
    for action in subs:
        for child in dict.fromkeys(action.choices.values()):
            yield from _leaf_parsers(child)


def add_gui_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--gui`` and ``--realtime`` to every leaf parser under ``parser``."""
    for leaf in _leaf_parsers(parser):
        if any("--gui" in a.option_strings for a in leaf._actions):
            continue
        leaf.add_argument("--gui", action="store_true",
                          help="watch the run live in the pybullet GUI (needs a display; forces the serial backend)")
        leaf.add_argument("--realtime", action="store_true",
                          help="with --gui: run the simulation no faster than real time")


def apply_gui_options(args: argparse.Namespace) -> None:
    """Set the process's GUI default from ``--gui`` / ``--realtime``; GuiUnavailableError without a display."""
    from kinpractice.sim.world import set_default_gui

    gui = bool(getattr(args, "gui", False))
    if getattr(args, "realtime", False) and not gui:
        raise ValueError("--realtime paces the GUI; it needs --gui")
    if not gui:
        return
    set_default_gui(True, realtime=bool(args.realtime))
    if hasattr(args, "backend"):
        args.backend = "serial"
    if hasattr(args, "workers"):
        args.workers = 1
