"""Kept for existing imports: the ``reach3`` task lives in :mod:`kinpractice.tasks.reach3`."""

from kinpractice.tasks.reach3 import Reach3Experiment, Reach3Spec, Reach3Task, planar_fk, planar_ik

__all__ = ["Reach3Task", "Reach3Spec", "Reach3Experiment", "planar_fk", "planar_ik"]
