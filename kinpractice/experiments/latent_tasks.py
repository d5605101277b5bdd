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
