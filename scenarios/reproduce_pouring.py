"""Reproduce the structured-exploration paper's pouring experiment (section IV, Figs. 3-6) end to end.

8 demonstrations (4 glass positions x 0.3 l / 1.0 l), generalization at the in-between
test queries, autonomous practice of 40 new movements, generalization again, the figures
and summary.json in ``--out`` (default ``./reproduce-pouring``). The same as
``kinpractice reproduce pouring``; every option of that command is accepted here::

    python scenarios/reproduce_pouring.py --quick          # minutes on 2 cores
    python scenarios/reproduce_pouring.py --workers 2      # the paper's sizes (about an hour or more)

Resumable: after Ctrl-C run the same command again.
"""

import sys

from kinpractice.cli import main

if __name__ == "__main__":
    sys.exit(main(["reproduce", "pouring", *sys.argv[1:]]))
