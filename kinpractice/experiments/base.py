"""Kept for existing imports: :class:`TaskExperiment` is :class:`kinpractice.tasks.spec.TaskSpec`."""

from kinpractice.tasks.spec import TaskExperiment, TaskSpec, in_between_queries

__all__ = ["TaskExperiment", "TaskSpec", "in_between_queries"]
