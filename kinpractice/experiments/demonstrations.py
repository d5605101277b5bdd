"""The teacher's demonstrations of any task into a knowledge database (resumable, in parallel).

:func:`record_demonstrations` runs :meth:`TaskSpec.demonstrate
<kinpractice.tasks.spec.TaskSpec.demonstrate>` at the task's demonstration
queries (or at given ones) on a rollout backend and adds the movements in
query order; ``kinpractice record TASK`` and the reproduction of the
structured-exploration paper both use it.
"""

from __future__ import annotations

import logging

import numpy as np

__all__ = ["record_demonstrations"]

logger = logging.getLogger(__name__)


class _Demonstrate:
    """Picklable job object: ``execute(_, query, seed)`` runs ``spec.demonstrate`` (a Movement).

    It lets a rollout backend (``map_execute``: serial, process pool or Ray)
    run the teacher's demonstrations in parallel, like rollouts.
    """

    def __init__(self, spec, task) -> None:
        self.spec, self.task, self.name = spec, task, task.name

    def execute(self, movement, query, seed: int = 0):
        return self.spec.demonstrate(self.task, query, int(seed))


def record_demonstrations(spec, task, kb, seed: int = 0, quiet: bool = True, backend="serial", queries=None,
                          progress=None) -> list[int]:
    """Add the teacher's demonstrations that ``kb`` lacks; return the ids of all, in query order.

    Parameters
    ----------
    spec : TaskSpec
        The task's spec (its ``demonstrate`` and ``demonstration_queries``).
    task
        ``spec.make_task()``.
    kb : KnowledgeBase
        Grows in place.
    seed : int
        Demonstration ``i`` (its index in ``queries``) uses seed ``seed + i``.
    quiet : bool
        No log message about how many are recorded.
    backend : str or backend object
        Where the teacher runs (``serial``, ``process``, ``ray``, or a backend
        from :func:`kinpractice.learn.make_backend`, which stays open).
    queries : array_like (n, m), optional
        Where to demonstrate; default ``spec.demonstration_queries(task)``.
        With the default, demonstrations at other queries already in ``kb``
        (recorded with another task configuration) are refused with
        ValueError; with given queries they are kept.
    progress : callable, optional
        ``progress(done, total)`` after every committed batch.

    Notes
    -----
    A query already demonstrated (same point within 1e-9 of its range) is
    skipped, so an interrupted recording continues where it stopped. The
    demonstrations run in batches of the backend's width, each committed at
    once.
    """
    from kinpractice.learn import make_backend

    strict = queries is None
    queries = np.atleast_2d(np.asarray(spec.demonstration_queries(task) if strict else queries, dtype=float))
    span = np.asarray(task.query_space.high) - np.asarray(task.query_space.low)
    have = kb.movements(task.name, "demonstration", with_trajectory=False)

    def existing(q):
        return next((mv.id for mv in have if np.all(np.abs(mv.query - q) <= 1e-9 * span)), None)

    if strict:
        foreign = [mv.query.tolist() for mv in have
                   if not np.any(np.all(np.abs(queries - mv.query) <= 1e-9 * span, axis=1))]
        if foreign:
            raise ValueError(
                f"{kb.path} holds demonstrations of {task.name!r} at {len(foreign)} queries the task does not "
                f"demonstrate at (e.g. {np.round(foreign[0], 6).tolist()}): its configuration changed since they "
                "were recorded; use a new database or report folder"
            )
    missing = [(i, q) for i, q in enumerate(queries) if existing(q) is None]
    if missing:
        if not quiet:
            logger.info("the teacher demonstrates %s at %d of %d queries", task.name, len(missing), len(queries))
        own = isinstance(backend, str)
        runner = make_backend(backend) if own else backend
        width = max(1, int(getattr(runner, "max_workers", 1) or 1))
        try:
            for lo in range(0, len(missing), width):
                chunk = missing[lo: lo + width]
                kb.add_many(runner.map_execute(_Demonstrate(spec, task), [(None, q, int(seed) + i) for i, q in chunk]))
                if progress is not None:
                    progress(min(lo + width, len(missing)), len(missing))
        finally:
            if own:
                runner.close()
    have = kb.movements(task.name, "demonstration", with_trajectory=False)
    return [existing(q) for q in queries]
