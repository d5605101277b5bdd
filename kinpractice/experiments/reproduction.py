"""What a reproducible experiment offers the command line: :class:`Reproduction`.

``kinpractice reproduce TASK`` (the ``reproduce`` command module) runs the
end-to-end experiment of the paper a task's spec names; a pipeline that brings
its own options describes them with a :class:`Reproduction`.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Callable

__all__ = ["Reproduction"]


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
