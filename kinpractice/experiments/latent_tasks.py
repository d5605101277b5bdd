"""The tasks the autoencoder paper's pipeline runs on, by name: :func:`latent_setup`.

A task offers the pipeline a :class:`~kinpractice.latent.setup.LatentSetup`
through its task spec's ``latent_setup(task)`` hook (the task registry,
:mod:`kinpractice.tasks.registry`, when present); the built-in tasks are also
known here directly, so the pipeline works before and beside the registry.
"""

from __future__ import annotations

import importlib

__all__ = ["latent_setup", "latent_task_names", "BUILTIN"]

#: Tasks with a latent pipeline that are not registered tasks: name -> "module:builder"
#: (builder(task=None) -> LatentSetup). The numpy throwing stand-in is for tests and trials.
BUILTIN = {
    "synthetic": "kinpractice.tasks.throwing.latent:synthetic_latent_setup",
    "throwing_synthetic": "kinpractice.tasks.throwing.latent:synthetic_latent_setup",
}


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
    """The :class:`~kinpractice.latent.setup.LatentSetup` of task ``name``; ValueError if it has none.

    A registered task (``kinpractice.tasks.registry``, also ``module:name`` tasks) gives it through
    its spec's ``latent_setup(task)`` hook; :data:`BUILTIN` names the rest.
    """
    if name in BUILTIN:
        module, attr = BUILTIN[name].split(":")
        return getattr(importlib.import_module(module), attr)()
    reg = _registry()
    if reg is not None:
        try:
            spec = reg.get_spec(name)
        except (KeyError, ValueError, ImportError):
            spec = None
        if spec is not None:
            setup = spec.latent_setup(spec.make_task())
            if setup is None:
                raise ValueError(f"task {name!r} has no latent pipeline (its spec's latent_setup returns None)")
            return setup
    raise ValueError(f"unknown task {name!r} for the latent pipeline; expected one of {', '.join(latent_task_names())}")
