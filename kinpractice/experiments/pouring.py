"""Kept for existing imports: the pouring task's spec lives in :mod:`kinpractice.tasks.pouring.spec`."""

from kinpractice.tasks.pouring.spec import PouringExperiment, PouringSpec

__all__ = ["PouringSpec", "PouringExperiment"]
