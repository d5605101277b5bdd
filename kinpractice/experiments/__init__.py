"""The experiments of seed A, wired from the library: evaluation, practice, reproduction, figures.

An application layer: ``learn``, ``generalize`` and ``knowledge`` do the work;
these modules choose what to run, report it and plot it.

- :mod:`~kinpractice.experiments.base` -- :class:`TaskExperiment`: the task-specific
  pieces of an experiment (demonstration queries, in-between test queries,
  task metrics, forward kinematics for Fig. 4).
- :mod:`~kinpractice.experiments.evaluation` -- generalization alone at test queries.
- :mod:`~kinpractice.experiments.practice` -- database expansion with a progress bar, resumable.
- :mod:`~kinpractice.experiments.pipeline` -- seed A end to end into a report folder.
- :mod:`~kinpractice.experiments.figures` -- Figs. 3-6 of seed A (matplotlib, Agg, PNG).
- :mod:`~kinpractice.experiments.reproduction` -- what ``kinpractice reproduce NAME`` needs.
- :mod:`~kinpractice.experiments.console` -- keeps pybullet's C-level prints off stdout.
- :mod:`~kinpractice.experiments.pouring` -- the pouring experiment (seed A, section IV).
- :mod:`~kinpractice.experiments.synthetic` -- ``reach3``, a numpy task for trying the pipeline in seconds.

The autoencoder paper's pipeline, on any task with a
:class:`~kinpractice.latent.setup.LatentSetup` (:mod:`~kinpractice.experiments.latent_tasks`):

- :mod:`~kinpractice.experiments.latent_collect` -- the roll-out database (PoWER at many targets);
- :mod:`~kinpractice.experiments.latent_study` -- Fig. 3, the comparison autoencoder;
- :mod:`~kinpractice.experiments.latent_learn` -- Figs. 4-5, latent versus parameter space;
- :mod:`~kinpractice.experiments.latent_figures` -- their figures;
- :mod:`~kinpractice.experiments.latent_reproduction` -- all of it into a report folder.

Experiments by task name are in :data:`EXPERIMENTS`; :func:`get_experiment`
imports one. A module here that defines ``REPRODUCTION`` (a
:class:`~kinpractice.experiments.reproduction.Reproduction`) becomes a
``kinpractice reproduce NAME`` subcommand.
"""

from __future__ import annotations

import importlib

__all__ = ["EXPERIMENTS", "get_experiment"]

#: Task name -> "module:class" of its TaskExperiment (imported on demand, so --help stays fast).
EXPERIMENTS = {
    "pouring": "kinpractice.experiments.pouring:PouringExperiment",
    "reach3": "kinpractice.experiments.synthetic:Reach3Experiment",
}


def get_experiment(name: str):
    """The :class:`~kinpractice.experiments.base.TaskExperiment` of task ``name``."""
    target = EXPERIMENTS.get(name)
    if target is None:
        raise ValueError(f"no experiment for task {name!r}; expected one of {', '.join(sorted(EXPERIMENTS))}")
    module, cls = target.split(":")
    return getattr(importlib.import_module(module), cls)()
