"""The experiments, wired from the library for any registered task.

An application layer: ``learn``, ``generalize``, ``knowledge`` and ``latent``
do the work; these modules choose what to run, report it and plot it. Tasks
come from :mod:`kinpractice.tasks.registry` (each with its
:class:`~kinpractice.tasks.spec.TaskSpec`).

The structured-exploration paper (record, evaluate, practise, reproduce):

- :mod:`~kinpractice.experiments.demonstrations` -- the teacher's demonstrations into a database.
- :mod:`~kinpractice.experiments.evaluation` -- generalization alone at test queries.
- :mod:`~kinpractice.experiments.practice` -- database expansion with a progress bar, resumable.
- :mod:`~kinpractice.experiments.pipeline` -- the paper's experiment end to end into a report folder.
- :mod:`~kinpractice.experiments.figures` -- its Figs. 3-6 (matplotlib figures, PNG).

The autoencoder paper's pipeline, on any task with a
:class:`~kinpractice.latent.setup.LatentSetup` (its spec's ``latent_setup``;
:mod:`~kinpractice.experiments.latent_tasks` finds it by task name):

- :mod:`~kinpractice.experiments.latent_collect` -- the roll-out database (PoWER at many targets);
- :mod:`~kinpractice.experiments.latent_study` -- Fig. 3, the comparison autoencoder;
- :mod:`~kinpractice.experiments.latent_learn` -- Figs. 4-5, latent versus parameter space;
- :mod:`~kinpractice.experiments.latent_figures` -- their figures;
- :mod:`~kinpractice.experiments.latent_reproduction` -- all of it into a report folder.

Shared: :mod:`~kinpractice.experiments.console` keeps pybullet's C-level prints
off stdout. :mod:`~kinpractice.experiments.base`, ``pouring`` and ``synthetic``
re-export the task specs under their former names.
"""

from __future__ import annotations

__all__ = ["get_experiment"]


def get_experiment(name: str):
    """The :class:`~kinpractice.tasks.spec.TaskSpec` of task ``name`` (:func:`kinpractice.tasks.registry.get_spec`)."""
    from kinpractice.tasks.registry import get_spec

    return get_spec(name)
