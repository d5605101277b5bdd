"""Pouring as the autoencoder paper's pipeline sees it (:class:`~kinpractice.latent.setup.LatentSetup`).

- the movement is the 7-DoF joint-space DMP of the structured-exploration paper,
  its vector ``[w (DoF-major), tau, g]`` (:func:`~kinpractice.primitives.dmp_vector_layout`:
  20 x 7 weights + 1 + 7 = 148 values), the start pose (home) in the layout;
- the start movement at a target query is the generalization (GPR) of the
  database's demonstrated and practised movements at that query: a database
  from ``kinpractice record pouring`` or ``kinpractice practice pouring``; the
  teacher's eight corner demonstrations are recorded first if it holds none;
- one reward system, ``exact``: the task's own reward (eq. 7 of the
  structured-exploration paper, from the scale and the wrist force sensor);
  success is R >= 0.95 (filling error plus spill within about 0.01 l, the
  threshold the pouring practice accepts a movement at);
- exploration: a generic Gaussian over the whole vector, the weights of each
  joint scaled by its largest |weight|, the goal joint angles in radians, the
  duration in seconds;
- the reconstruction study compares the flange's path (forward kinematics of
  the joint trajectory) at 201 points of the normalized time t / tau, so
  movements of different duration are compared phase by phase.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from kinpractice.latent.setup import ExplorationConfig, LatentSetup, RewardSystem, StartMovement, VectorBlock

logger = logging.getLogger(__name__)

__all__ = ["pouring_latent_setup", "JointDMPToolPath", "joint_dmp_blocks", "EXPLORATION_DEFAULTS",
           "SUCCESS_REWARD", "TARGET_L"]

TARGET_L = 0.2
#: A pour counts as a success at R >= 0.95, the acceptance threshold of the pouring practice.
SUCCESS_REWARD = 0.95
#: Generic Gaussian exploration of the joint DMP: 1 % of each joint's largest |weight|, 0.01 rad
#: on each goal joint angle, 0.05 s on the duration. A pour is sensitive to its tilt: with 5 %,
#: 0.02 rad and 0.1 s (6 targets x 4 roll-outs from the GPR start, seed 0) 16 of the 18 explored
#: pours fell below R = 0.5 (2 of them broke the wrist's joint limit, most others spilled 0.1-0.4 l);
#: with these values 0 of 24 broke a limit and 2 reached R >= 0.95, but the first exploration step
#: (full size) still spills in 5 of 6 targets.
EXPLORATION_DEFAULTS = ExplorationConfig(sigma={"weights": 0.01, "goal_joints": 0.01, "duration": 0.05})
#: Samples of the normalized time the reconstruction study compares.
STUDY_SAMPLES = 200


def _dmp(theta, layout):
    from kinpractice.primitives import DMP

    if layout.get("kind") != "dmp" or "n_basis" not in layout or "y0" not in layout:
        raise ValueError(f"a pour needs a joint DMP layout with 'n_basis' and 'y0', got {layout}")
    gains = {k: layout[k] for k in ("alpha_z", "beta_z", "alpha_x") if k in layout}
    return DMP.from_vector(np.asarray(theta, dtype=float), np.asarray(layout["y0"], dtype=float),
                           int(layout["n_basis"]), **gains)


def joint_dmp_blocks(theta0, layout) -> list[VectorBlock]:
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


class JointDMPToolPath:
    """``decode_rollout`` of the study: joint DMP vector -> flange positions (T, 3) m and quaternions (T, 4).

    The DMP is rolled out from ``layout["y0"]`` at ``dt = tau / samples`` (``samples + 1``
    points of the normalized time), mapped through the arm's forward kinematics.
    """

    def __init__(self, layout: dict, base_position_m=(0.0, 0.0, 1.05), samples: int = STUDY_SAMPLES) -> None:
        self.layout = dict(layout)
        self.base_position_m = tuple(float(v) for v in base_position_m)
        self.samples = int(samples)
        self._chain = None

    def __call__(self, theta) -> tuple[np.ndarray, np.ndarray]:
        from kinpractice.sim import KinematicChain, pose_matrix

        if self._chain is None:
            self._chain = KinematicChain(base_in_world=pose_matrix(self.base_position_m, (1.0, 0.0, 0.0, 0.0)))
        dmp = _dmp(theta, self.layout)
        if not (np.isfinite(dmp.tau) and dmp.tau > 0):
            raise ValueError(f"a pour's duration must be positive seconds, got {dmp.tau}")
        traj = dmp.rollout(dt=dmp.tau / self.samples, duration=dmp.tau)
        q = np.asarray(traj.y)[: self.samples + 1]
        if len(q) < self.samples + 1:
            q = np.concatenate([q, np.repeat(q[-1:], self.samples + 1 - len(q), axis=0)])
        # The vectorized product of the chain's joint transforms (one call for all samples).
        from kinpractice.sim.kinematics import fk_batch

        return fk_batch(self._chain, q)


class _GeneralizedStart:
    """The start movement at a query: GPR of the database's example movements (fitted once per database state)."""

    def __init__(self, task) -> None:
        self.task = task
        self._fits: dict[Any, Any] = {}

    def _examples(self, kb) -> list:
        from kinpractice.learn.expansion import EXAMPLE_SOURCES

        return [mv for mv in kb.movements(self.task.name, with_trajectory=False) if mv.source in EXAMPLE_SOURCES]

    def _record_demonstrations(self, kb, seed: int) -> None:
        from kinpractice.tasks.pouring.task import fit_demonstration, movement_record

        logger.info("%s holds no pouring demonstrations: the teacher records the 8 corner pours", kb.path)
        for i, query in enumerate(self.task.corner_queries()):
            recording = self.task.demonstrate(query, seed=seed + i)
            dmp = fit_demonstration(recording)
            replay = self.task.execute(dmp, query, seed=seed + i)
            kb.add(movement_record(self.task, query, dmp, recording=recording, outcome=replay, seed=seed + i,
                                   source="demonstration"))

    def __call__(self, kb, query=None, seed: int = 0) -> StartMovement:
        from kinpractice.generalize import GPRGeneralizer
        from kinpractice.knowledge import dmp_layout
        from kinpractice.learn.expansion import fit_generalizer

        examples = self._examples(kb)
        if not examples:
            self._record_demonstrations(kb, seed)
            examples = self._examples(kb)
        key = (str(kb.path), tuple(sorted(m.id for m in examples)))
        if key not in self._fits:
            self._fits = {key: fit_generalizer(GPRGeneralizer(), kb, self.task.name)}
        qs = self.task.query_space
        q = qs.denormalize(np.full(qs.dim, 0.5)) if query is None else self.task.check_query(query)
        dmp = self._fits[key].predict(q)
        return StartMovement(dmp.to_vector(), dmp_layout(dmp), None)


def _fill_error(meas: dict) -> float | None:
    glass = meas.get("glass_l")
    return None if glass is None else abs(TARGET_L - float(glass))


def pouring_latent_setup(task=None) -> LatentSetup:
    """The :class:`LatentSetup` of :class:`~kinpractice.tasks.pouring.task.PouringTask`."""
    if task is None:
        from kinpractice.tasks.pouring.task import PouringTask

        task = PouringTask()
    base = tuple(task.config.base_position_m)
    return LatentSetup(
        task=task,
        to_vector=lambda movement: movement.to_vector(),
        from_vector=_dmp,
        start=_GeneralizedStart(task),
        rewards={"exact": RewardSystem("exact", task, None, "the pouring reward (filling error and spill)")},
        blocks=joint_dmp_blocks,
        trajectory=lambda layout: JointDMPToolPath(layout, base),
        exploration_defaults=EXPLORATION_DEFAULTS,
        success=lambda reward, meas: float(reward) >= SUCCESS_REWARD,
        error=_fill_error,
        error_name="filling error",
        error_unit="l",
        learning_defaults={"min_separation": 0.1, "min_start_error": 0.0, "max_reach": None},
        description="joint DMP vector of the structured-exploration paper: 7 x 20 weights, tau, 7 goal angles",
    )
