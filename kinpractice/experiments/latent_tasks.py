"""The tasks the autoencoder paper's pipeline runs on, by name: :func:`latent_setup`.

A task offers the pipeline a :class:`~kinpractice.latent.setup.LatentSetup`
through its task spec's ``latent_setup(task)`` hook (the task registry,
:mod:`kinpractice.tasks.registry`, when present); the built-in tasks are also
known here directly, so the pipeline works before and beside the registry.
"""

from __future__ import annotations

import importlib

__all__ = ["latent_setup", "latent_task_names", "BUILTIN"]

#: Built-in tasks with a latent pipeline: name -> "module:builder" (builder(task=None) -> LatentSetup).
BUILTIN = {
    "throwing": "kinpractice.tasks.throwing.latent:throwing_latent_setup",
    "synthetic": "kinpractice.tasks.throwing.latent:synthetic_latent_setup",
    "throwing_synthetic": "kinpractice.tasks.throwing.latent:synthetic_latent_setup",
    "pouring": "kinpractice.tasks.pouring.latent:pouring_latent_setup",
    "reach3": "kinpractice.experiments.latent_tasks:reach3_latent_setup",
}


def reach3_latent_setup(task=None):
    """The synthetic ``reach3`` task through the generic joint-DMP setup
    (:func:`kinpractice.latent.joint_dmp.joint_dmp_latent_setup`): GPR start movements, the
    task's reward, success at its practice threshold (R >= 0.85), the hand's path and pitch
    for the study, the hand's distance from the target (metres) on the learning curves."""
    import numpy as np

    from kinpractice.experiments.synthetic import Reach3Experiment, planar_fk
    from kinpractice.latent.joint_dmp import joint_dmp_latent_setup

    spec = Reach3Experiment()
    task = spec.make_task() if task is None else task

    def hand_path(q):
        hand = planar_fk(q)
        half = 0.5 * hand[:, 3]
        # The hand pitches about the y axis: q = (cos(p/2), 0, sin(p/2), 0).
        return hand[:, :3], np.stack([np.cos(half), np.zeros_like(half), np.sin(half), np.zeros_like(half)], axis=1)

    return joint_dmp_latent_setup(task, demonstrate=spec.demonstrate, demonstration_queries=spec.demonstration_queries(task),
                                  success_reward=spec.search_config().threshold, tool_path=hand_path,
                                  error=lambda meas: meas.get("distance_m"), error_name="hand distance", error_unit="m")


def _registry():
    try:
        return importlib.import_module("kinpractice.tasks.registry")
    except ImportError:
        return None


def latent_task_names() -> list[str]:
    """Names :func:`latent_setup` accepts."""
    names = set(BUILTIN)
    reg = _registry()
    if reg is not None:
        names.update(reg.task_names())
    return sorted(names)


def latent_setup(name: str):
    """The :class:`~kinpractice.latent.setup.LatentSetup` of task ``name``; ValueError if it has none."""
    if name in BUILTIN:
        module, attr = BUILTIN[name].split(":")
        return getattr(importlib.import_module(module), attr)()
    reg = _registry()
    if reg is not None and name in reg.task_names():
        spec = reg.get_spec(name)
        hook = getattr(spec, "latent_setup", None)
        setup = hook(spec.make_task()) if hook is not None else None
        if setup is None:
            raise ValueError(f"task {name!r} has no latent pipeline (its spec's latent_setup returns None)")
        return setup
    raise ValueError(f"unknown task {name!r} for the latent pipeline; expected one of {', '.join(latent_task_names())}")
