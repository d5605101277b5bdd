"""Pouring movements as knowledge-database records: the demonstration's DMP and its :class:`Movement`."""

from __future__ import annotations

import numpy as np

from kinpractice.tasks.base import Outcome
from kinpractice.tasks.pouring.task import N_BASIS

__all__ = ["fit_demonstration", "movement_record"]


def fit_demonstration(recording, n_basis: int = N_BASIS):
    """Joint-space DMP (eqs. 2-5 of the structured-exploration paper, N = 20 basis functions) fitted to a recording's y, yd, ydd."""
    from kinpractice.primitives import DMP

    return DMP.fit(recording.t, recording.y, n_basis=n_basis, yd=recording.yd, ydd=recording.ydd)


def movement_record(task, query, dmp, recording=None, outcome: Outcome | None = None,
                    seed: int | None = None, source: str = "demonstration"):
    """A knowledge-database :class:`~kinpractice.knowledge.Movement` for a pouring DMP.

    ``parameters`` = ``dmp.to_vector()``; ``layout`` says how to read it back
    (``DMP.from_vector(parameters, y0, n_basis)``); ``trajectory`` is the
    recording (t, y, yd, ydd, tool pose) when given, else the executed one;
    ``reward`` and ``measurements`` come from the replay ``outcome``.
    """
    from kinpractice.knowledge import Movement, dmp_layout

    layout = {**dmp_layout(dmp), "joint_names": list(recording.joint_names) if recording is not None else []}
    if recording is not None:
        trajectory = {"t": recording.t, "y": recording.y, "yd": recording.yd, "ydd": recording.ydd,
                      "tool_pos": recording.tool_pos, "tool_quat": recording.tool_quat}
    elif outcome is not None:
        trajectory = {k: np.asarray(v) for k, v in outcome.trajectory.items()}
    else:
        trajectory = {}
    extra = {}
    if recording is not None:
        extra["teacher"] = {k: (v if isinstance(v, (str, int)) else float(v)) for k, v in recording.info.items()}
    if outcome is not None and outcome.failure:
        extra["failure"] = outcome.failure
    return Movement(
        task=task.name,
        query=np.asarray(query, dtype=float),
        parameters=dmp.to_vector(),
        layout=layout,
        trajectory=trajectory,
        source=source,
        reward=None if outcome is None else float(outcome.reward),
        measurements={} if outcome is None else dict(outcome.measurements),
        seed=seed,
        extra=extra,
    )
