"""Reproduce the autoencoder paper (throwing) end to end; the same as ``kinpractice reproduce throwing``.

Steps (see :mod:`kinpractice.experiments.latent_reproduction`): collect PoWER
roll-outs in CDMP space into ``OUT/rollouts.db``; the autoencoder study of
Fig. 3 into ``OUT/study``; the L = 4 autoencoder trained on 200 throws; PoWER
in latent space versus CDMP space for the exact, unsigned and signed rewards,
25 runs each (Figs. 4-5); ``OUT/summary.json``. Resumable: run it again with
the same options to continue.

Usage::

    python scenarios/reproduce_throwing.py [--quick] [--out DIR] [--task throwing|synthetic]
                                           [--backend process --workers 2] [--seed 0]

Full size on the pybullet task (measured with ``--backend process --workers 2``
on a 2-core machine shared with other jobs, load average 4-8): 900 rollouts in
2.3 min, the study's 54 autoencoder + 54 PCA fits in ~15 min, 6 x 25 x 40 = 6000
learning rollouts in 9.4 min; about 27 min in all. ``--quick``: 4.2 min on the
same loaded machine (55 s of CPU).
"""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))

from kinpractice.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main(["reproduce", "throwing", *sys.argv[1:]]))
