"""The one contract between a task and the experiments: :class:`TaskSpec`.

The library (``learn``, ``generalize``, ``knowledge``, ``latent``) is
task-agnostic; the experiments of both papers add a few task-specific pieces,
bundled in one :class:`TaskSpec` subclass per task and registered by name in
:mod:`kinpractice.tasks.registry`:

- ``make_task`` -- the Task (query space, ``execute``);
- ``demonstration_queries`` and ``demonstrate`` -- where and how the teacher
  demonstrates (a :class:`~kinpractice.knowledge.Movement` per query);
- ``test_queries`` -- queries "in between" the training queries (the
  structured-exploration paper, Fig. 5);
- ``metrics`` -- task metrics reported beside the reward (for pouring the
  filling error |0.2 - m_g| and the spill m_s, litres);
- ``cartesian_path`` -- a joint trajectory in Cartesian space (Fig. 4);
- ``search_config`` -- the structured search's hyperparameters;
- ``render`` -- an animated GIF of one execution (optional);
- ``latent_setup`` -- what the autoencoder paper's pipeline needs (optional);
- ``paper`` -- the reference numbers of the paper the task reproduces.

Task packages import this module, never :mod:`kinpractice.experiments`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

__all__ = ["TaskSpec", "TaskExperiment", "in_between_queries"]


def in_between_queries(low, high, levels) -> np.ndarray:
    """Grid of query points strictly inside the box ``[low, high]``.

    Parameters
    ----------
    low, high : array_like (m,)
        Corners of the box spanned by the training queries (task units).
    levels : sequence of m sequences of float
        Fractions in (0, 1) of each dimension's range; the grid is their
        Cartesian product, first dimension varying slowest.

    Returns
    -------
    ndarray (n, m)
        ``low + f * (high - low)`` for every combination of fractions ``f``.
    """
    lo = np.asarray(low, dtype=float)
    hi = np.asarray(high, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1 or len(levels) != lo.size:
        raise ValueError(f"low {lo.shape}, high {hi.shape} and levels ({len(levels)} lists) must all have m entries")
    for f in levels:
        if len(f) == 0 or any(not (0.0 < v < 1.0) for v in f):
            raise ValueError(f"in-between levels must be fractions strictly inside (0, 1), got {list(f)}")
    mesh = np.meshgrid(*[np.asarray(f, dtype=float) for f in levels], indexing="ij")
    frac = np.stack([g.reshape(-1) for g in mesh], axis=1)
    return lo + frac * (hi - lo)


class TaskSpec(ABC):
    """Everything the experiments need to know about one task (subclass per task, registered by name).

    Attributes
    ----------
    name : str
        Task name (``Task.name``) and the CLI word (``kinpractice practice NAME``).
    description : str
        One line for ``--help``.
    metric_units : dict of str -> str
        The task metrics :meth:`metrics` returns, with their units.
    n_basis : int
        Basis functions per DoF of the demonstrations' DMPs.
    paper : dict
        Reference numbers of the paper the experiment reproduces (for the
        summary, side by side with the measured ones); empty when none.
    """

    name: str = ""
    description: str = ""
    metric_units: ClassVar[dict[str, str]] = {}
    n_basis: int = 20
    paper: ClassVar[dict[str, Any]] = {}

    @abstractmethod
    def make_task(self):
        """A fresh Task instance."""

    @abstractmethod
    def demonstration_queries(self, task) -> np.ndarray:
        """Queries (n, m) at which the teacher demonstrates."""

    @abstractmethod
    def demonstrate(self, task, query, seed: int):
        """One demonstration at ``query``: a :class:`kinpractice.knowledge.Movement` (source 'demonstration')."""

    #: Fractions of each query dimension's training range where the test queries lie (the
    #: structured-exploration paper, Fig. 5:
    #: a 3 x 3 grid of positions between the demonstrated ones, at two in-between volumes), and a
    #: smaller set for quick runs. An experiment with another query dimension sets its own.
    test_levels: ClassVar[tuple] = ((0.25, 0.5, 0.75), (0.25, 0.5, 0.75), (1 / 3, 2 / 3))
    quick_test_levels: ClassVar[tuple] = ((0.3, 0.7), (0.3, 0.7), (0.5,))

    #: Smallest distance of a test query from every training query, in query units normalized to
    #: the task's query box (0.1: a tenth of the box's side).
    test_min_distance: ClassVar[float] = 0.1

    def test_queries(self, task, training_queries: np.ndarray, quick: bool = False, avoid=None) -> np.ndarray:
        """Default test queries (n, m) situated between ``training_queries`` (structured-exploration paper, Fig. 5).

        The grid of :attr:`test_levels` inside the box of ``training_queries``,
        without the points nearer than :attr:`test_min_distance` (normalized
        to ``task.query_space``) to a training query or to a query in
        ``avoid`` (e.g. the design points practice will add), so that no test
        point is (almost) a training point. ValueError if none is left.
        """
        lo, hi = np.min(training_queries, axis=0), np.max(training_queries, axis=0)
        grid = in_between_queries(lo, hi, self.quick_test_levels if quick else self.test_levels)
        space = task.query_space
        near = np.asarray(training_queries, dtype=float).reshape(-1, space.dim)
        if avoid is not None and np.size(avoid):
            near = np.vstack([near, np.asarray(avoid, dtype=float).reshape(-1, space.dim)])
        distance = np.linalg.norm(space.normalize(grid)[:, None, :] - space.normalize(near)[None, :, :], axis=2)
        keep = grid[np.min(distance, axis=1) >= self.test_min_distance]
        if len(keep) == 0:
            raise ValueError(f"every in-between test query lies within {self.test_min_distance} (normalized) of a "
                             f"training query; use fewer new movements or more test levels")
        return keep

    def use_ideal_sensors(self) -> None:
        """Make :meth:`make_task` build tasks with ideal sensors and identical trials (``--ideal``)."""
        raise ValueError(f"task {self.name!r} has no sensor model to switch off (--ideal)")

    def sensor_description(self, task) -> dict | None:
        """The task's sensor model as plain values (for ``summary.json``), None when it has none."""
        return None

    def physics_description(self, task) -> dict | None:
        """Modelling choices a result depends on, as plain values (for ``summary.json``), None when none."""
        return None

    def metrics(self, outcome) -> dict[str, float]:
        """Task metrics of one rollout (keys of :attr:`metric_units`), from the sensor readings."""
        return {}

    def cartesian_path(self, q: np.ndarray) -> np.ndarray | None:
        """Tool positions (T, 3), metres, of a joint trajectory (T, dof), radians; None if the task has no FK."""
        return None

    #: Which paper's end-to-end experiment ``kinpractice reproduce NAME`` runs for this task:
    #: ``"structured"`` (the structured-exploration paper's record, evaluate, practise, evaluate)
    #: or ``"autoencoder"`` (the autoencoder paper's collect, study, learn in latent space).
    reproduces: str = "structured"
    #: New movements ``reproduce NAME`` practises (full run and ``--quick``).
    reproduce_new: int = 40
    reproduce_new_quick: int = 6

    def generalizer_options(self, method: str) -> dict:
        """Constructor arguments of this task's generalizer ``method`` ('gpr' or 'lwr'); {}: the library's defaults."""
        return {}

    def search_config(self, **overrides):
        """The structured-search hyperparameters used for this task (``StructuredSearchConfig``)."""
        from kinpractice.learn import StructuredSearchConfig

        return StructuredSearchConfig(**overrides)

    #: Frames per second of :meth:`render`'s GIF by default.
    render_fps: float = 10.0

    def render(self, task, query, out, seed: int = 0, fps: float = 10.0, width: int = 640,
               height: int = 480) -> dict[str, Any]:
        """Write an animated GIF (``width`` x ``height`` pixels) of one execution at ``query`` to ``out``.

        Returns a summary holding at least ``frames``; every other entry is a
        number or a string describing the execution (printed by ``kinpractice
        render``). Raises ValueError for a task without a renderer (see :attr:`can_render`).
        """
        raise ValueError(f"the task {self.name!r} has no renderer; expected a task whose spec defines render()")

    def render_compare(self, task, db_before, db_after, query, out, seed: int = 0, fps: float = 10.0,
                       width: int = 1280, height: int = 480) -> dict[str, Any]:
        """A GIF (or PNG) of the generalized movement at ``query`` before and after practice, side by side.

        ``db_after`` None: ``db_before`` is a database grown by practice, and
        "before" is generalization from its demonstrations alone. Returns a
        summary as :meth:`render` does. Raises ValueError when the task has
        no such picture.
        """
        raise ValueError(f"the task {self.name!r} has no before/after picture; expected a task whose spec defines render_compare()")

    @property
    def can_render(self) -> bool:
        """Whether this spec overrides :meth:`render`."""
        return type(self).render is not TaskSpec.render

    @property
    def can_render_compare(self) -> bool:
        """Whether this spec overrides :meth:`render_compare`."""
        return type(self).render_compare is not TaskSpec.render_compare

    def latent_setup(self, task):
        """A :class:`kinpractice.latent.setup.LatentSetup` for the autoencoder paper's pipeline, or None.

        By default a task's movements are joint-space DMPs, so the generic joint-DMP setup
        serves (:func:`kinpractice.latent.joint_dmp.joint_dmp_latent_setup`: start movements
        from the GPR of this spec's demonstrations, the task's own reward, success at the
        practice threshold). A task whose movements are something else overrides this.
        """
        from kinpractice.latent.joint_dmp import joint_dmp_latent_setup

        return joint_dmp_latent_setup(task, demonstrate=self.demonstrate,
                                      demonstration_queries=self.demonstration_queries(task),
                                      success_reward=self.search_config().threshold)


#: The name the structured-exploration experiments knew this class by.
TaskExperiment = TaskSpec
