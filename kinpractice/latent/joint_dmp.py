"""A :class:`~kinpractice.latent.setup.LatentSetup` for any task whose movements are joint-space DMPs.

The structured-exploration paper's tasks (pouring, and any task registered the
same way) store joint DMPs ``[w (DoF-major), tau, g]`` with the start pose in
the layout (:func:`kinpractice.knowledge.dmp_layout`). For them the
autoencoder paper's pipeline needs nothing task-specific beyond the task
itself:

- the start movement at a query is the GPR generalization of the database's
  demonstrated and practised movements (:class:`GeneralizedStart`), so a
  database from ``kinpractice record`` or ``kinpractice practice`` is the place
  to start; given a teacher (``demonstrate``), an empty database is filled with
  demonstrations first;
- one reward system, ``exact``: the task's own reward; success is
  ``R >= success_reward``;
- exploration: a generic Gaussian over the whole vector, each joint's weights
  scaled by its largest |weight| (correlated over neighbouring basis
  functions), the duration in seconds, the goal joint angles in radians;
- the reconstruction study compares tool paths at ``samples + 1`` points of
  the normalized time t / tau (:class:`JointDMPPath`), so movements of
  different duration are compared phase by phase; the tool path is the task's
  forward kinematics when given (positions and orientations), else the joint
  angles themselves (the first three as "positions", no orientation).

Nothing here imports a simulator or a task.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from kinpractice.latent.setup import ExplorationConfig, LatentSetup, RewardSystem, StartMovement, VectorBlock

logger = logging.getLogger(__name__)

__all__ = ["joint_dmp_latent_setup", "joint_dmp_from_vector", "joint_dmp_blocks", "GeneralizedStart", "JointDMPPath",
           "JOINT_DMP_EXPLORATION", "RewardMeasured"]

#: Generic Gaussian exploration of a joint DMP: 1 % of each joint's largest |weight|, 0.01 rad on each
#: goal joint angle, 0.05 s on the duration (measured on pouring: kinpractice.tasks.pouring.latent).
JOINT_DMP_EXPLORATION = ExplorationConfig(sigma={"weights": 0.01, "goal_joints": 0.01, "duration": 0.05})
#: Intervals of the normalized time the reconstruction study compares.
STUDY_SAMPLES = 200


def joint_dmp_from_vector(theta, layout: dict):
    """The :class:`~kinpractice.primitives.DMP` of vector ``theta`` with the JSON ``layout`` of :func:`dmp_layout`."""
    from kinpractice.primitives import DMP

    if layout.get("kind") != "dmp" or "n_basis" not in layout or "y0" not in layout:
        raise ValueError(f"a joint DMP needs a layout with 'kind': 'dmp', 'n_basis' and 'y0', got {layout}")
    gains = {k: layout[k] for k in ("alpha_z", "beta_z", "alpha_x") if k in layout}
    return DMP.from_vector(np.asarray(theta, dtype=float), np.asarray(layout["y0"], dtype=float),
                           int(layout["n_basis"]), **gains)


def joint_dmp_blocks(theta0, layout: dict) -> list[VectorBlock]:
    """Blocks of a joint DMP vector: each joint's weights (scale: its largest |weight|, floored at
    1 % of the largest over all joints), the duration (s) and the goal joint angles (rad)."""
    from kinpractice.primitives import dmp_vector_layout

    n, dof = int(layout["n_basis"]), int(layout.get("dof", len(layout["y0"])))
    lay = dmp_vector_layout(n, dof)
    theta0 = np.asarray(theta0, dtype=float)
    w = np.abs(theta0[lay["weights"]].reshape(dof, n)).max(axis=1)
    w = np.maximum(w, 0.01 * max(w.max(), 1e-12))
    blocks = [VectorBlock(f"weights_joint_{d + 1}", "weights", slice(d * n, (d + 1) * n), float(w[d]),
                          correlated=True) for d in range(dof)]
    return blocks + [VectorBlock("duration", "duration", lay["tau"], 1.0),
                     VectorBlock("goal", "goal_joints", lay["goal"], 1.0)]


class JointDMPPath:
    """``decode_rollout`` of the study: joint DMP vector -> tool positions (T, 3) and quaternions (T, 4).

    The DMP is rolled out from ``layout["y0"]`` at ``dt = tau / samples`` (``samples + 1``
    points of the normalized time). ``tool_path(q (T, dof)) -> (positions (T, 3) m,
    quaternions (T, 4))`` maps the joint path to the tool (the task's forward kinematics);
    without it the first three joint angles stand for the position (radians) and the
    orientation is the identity.
    """

    def __init__(self, layout: dict, tool_path: Callable[[np.ndarray], tuple] | None = None,
                 samples: int = STUDY_SAMPLES) -> None:
        self.layout = dict(layout)
        self.tool_path = tool_path
        self.samples = int(samples)

    def joint_path(self, theta) -> np.ndarray:
        dmp = joint_dmp_from_vector(theta, self.layout)
        if not (np.isfinite(dmp.tau) and dmp.tau > 0):
            raise ValueError(f"a movement's duration must be positive seconds, got {dmp.tau}")
        q = np.asarray(dmp.rollout(dt=dmp.tau / self.samples, duration=dmp.tau).y)[: self.samples + 1]
        if len(q) < self.samples + 1:  # rounding of the last step
            q = np.concatenate([q, np.repeat(q[-1:], self.samples + 1 - len(q), axis=0)])
        return q

    def __call__(self, theta) -> tuple[np.ndarray, np.ndarray]:
        q = self.joint_path(theta)
        if self.tool_path is not None:
            p, o = self.tool_path(q)
            return np.asarray(p, dtype=float), np.asarray(o, dtype=float)
        p = np.zeros((len(q), 3))
        p[:, : min(3, q.shape[1])] = q[:, :3]
        o = np.zeros((len(q), 4))
        o[:, 0] = 1.0
        return p, o


class GeneralizedStart:
    """The start movement at a query: GPR of the database's example movements (fitted once per database state).

    Parameters
    ----------
    task : Task
    demonstrate : callable or None
        ``demonstrate(task, query, seed) -> Movement`` (source ``demonstration``) to fill an
        empty database at ``demonstration_queries``; None: an empty database is an error.
    demonstration_queries : array_like (n, m) or None
    """

    def __init__(self, task, demonstrate=None, demonstration_queries=None) -> None:
        self.task = task
        self.demonstrate = demonstrate
        self.demonstration_queries = demonstration_queries
        self._fits: dict[Any, Any] = {}

    def _examples(self, kb) -> list:
        from kinpractice.learn.expansion import EXAMPLE_SOURCES

        return [mv for mv in kb.movements(self.task.name, with_trajectory=False) if mv.source in EXAMPLE_SOURCES]

    def _check(self, query) -> np.ndarray:
        check = getattr(self.task, "check_query", None)
        return np.asarray(check(query) if check is not None else self.task.query_space.validate(query), dtype=float)

    def __call__(self, kb, query=None, seed: int = 0) -> StartMovement:
        from kinpractice.generalize import GPRGeneralizer
        from kinpractice.knowledge import dmp_layout
        from kinpractice.learn.expansion import fit_generalizer

        examples = self._examples(kb)
        if not examples:
            if self.demonstrate is None or self.demonstration_queries is None:
                raise ValueError(f"{kb.path} holds no demonstrated {self.task.name!r} movements to start from; "
                                 f"record them first (kinpractice record {self.task.name})")
            logger.info("%s holds no %s demonstrations: the teacher records %d", kb.path, self.task.name,
                        len(self.demonstration_queries))
            for i, q in enumerate(np.asarray(self.demonstration_queries, dtype=float)):
                kb.add(self.demonstrate(self.task, q, seed + i))
            examples = self._examples(kb)
        key = (str(kb.path), tuple(sorted(m.id for m in examples)))
        if key not in self._fits:
            self._fits = {key: fit_generalizer(GPRGeneralizer(), kb, self.task.name)}
        qs = self.task.query_space
        q = qs.denormalize(np.full(qs.dim, 0.5)) if query is None else self._check(query)
        dmp = self._fits[key].predict(q)
        return StartMovement(dmp.to_vector(), dmp_layout(dmp), None)


@dataclass
class RewardMeasured:
    """The task, with each outcome's reward also among its measurements (``"reward"``), so the
    learning curves can show ``1 - R`` for a task without an error measurement of its own (picklable)."""

    task: Any

    def execute(self, movement, query, seed: int = 0):
        outcome = self.task.execute(movement, query, seed=seed)
        measurements = {**outcome.measurements, "reward": float(outcome.reward)}
        try:
            return replace(outcome, measurements=measurements)
        except TypeError:  # an Outcome that is not a dataclass
            outcome.measurements = measurements
            return outcome


def _one_minus_reward(meas: dict) -> float | None:
    r = meas.get("reward")
    return None if r is None else 1.0 - float(r)


def joint_dmp_latent_setup(task, *, demonstrate=None, demonstration_queries=None, success_reward: float = 0.95,
                           tool_path: Callable[[np.ndarray], tuple] | None = None,
                           exploration: ExplorationConfig = JOINT_DMP_EXPLORATION,
                           error: Callable[[dict], float | None] | None = None, error_name: str = "1 - reward",
                           error_unit: str = "1", description: str = "") -> LatentSetup:
    """The :class:`LatentSetup` of a task whose movements are joint DMPs (module docstring).

    ``error(measurements)`` is the task error the learning curves show; by default
    ``1 - R`` of the roll-out (a reward in [0, 1]).
    """
    if not np.isfinite(success_reward):
        raise ValueError(f"success_reward must be a finite reward, got {success_reward!r}")
    return LatentSetup(
        task=task,
        to_vector=lambda movement: movement.to_vector(),
        from_vector=joint_dmp_from_vector,
        start=GeneralizedStart(task, demonstrate, demonstration_queries),
        rewards={"exact": RewardSystem("exact", RewardMeasured(task), None, "the task's reward")},
        blocks=joint_dmp_blocks,
        trajectory=lambda layout: JointDMPPath(layout, tool_path),
        exploration_defaults=exploration,
        success=lambda reward, meas: float(reward) >= success_reward,
        error=error if error is not None else _one_minus_reward,
        error_name=error_name if error is not None else "1 - reward",
        error_unit=error_unit if error is not None else "1",
        learning_defaults={"min_separation": 0.1, "min_start_error": 0.0, "max_reach": None},
        description=description or f"joint DMP vector of {task.name}: weights per joint, tau, goal angles",
    )
