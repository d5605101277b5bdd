"""Pouring as the autoencoder paper's pipeline sees it (:class:`~kinpractice.latent.setup.LatentSetup`).

The generic joint-DMP setup (:func:`kinpractice.latent.joint_dmp.joint_dmp_latent_setup`) with:

- the movement: the 7-DoF joint-space DMP of the structured-exploration paper,
  its vector ``[w (DoF-major), tau, g]`` (:func:`~kinpractice.primitives.dmp_vector_layout`:
  20 x 7 weights + 1 + 7 = 148 values), the start pose (home) in the layout;
- the start movement at a target query: the generalization (GPR) of the
  database's demonstrated and practised movements at that query (a database
  from ``kinpractice record pouring`` or ``kinpractice practice pouring``; the
  teacher's eight corner demonstrations are recorded first if it holds none);
- one reward system, ``exact``: the task's own reward (eq. 7 of the
  structured-exploration paper, from the scale and the wrist force sensor);
  success is R >= 0.95 (filling error plus spill within about 0.01 l, stricter
  than the 0.02 l the pouring practice accepts a movement at); the learning curves
  show the filling error |0.2 - m_g| in litres;
- the reconstruction study compares the flange's path (the arm's forward
  kinematics of the joint trajectory) at 201 points of the normalized time t / tau.
"""

from __future__ import annotations

import numpy as np

from kinpractice.latent.joint_dmp import JointDMPPath, joint_dmp_blocks, joint_dmp_from_vector, joint_dmp_latent_setup
from kinpractice.latent.setup import ExplorationConfig, LatentSetup

__all__ = ["pouring_latent_setup", "JointDMPToolPath", "joint_dmp_blocks", "EXPLORATION_DEFAULTS",
           "SUCCESS_REWARD", "TARGET_L", "flange_path"]

TARGET_L = 0.2
#: A pour counts as a success at R >= 0.95 (within 0.01 l; the pouring practice accepts at 0.90, 0.02 l).
SUCCESS_REWARD = 0.95
#: Generic Gaussian exploration of the joint DMP: 1 % of each joint's largest |weight|, 0.01 rad
#: on each goal joint angle, 0.05 s on the duration. A pour is sensitive to its tilt: with 5 %,
#: 0.02 rad and 0.1 s (6 targets x 4 roll-outs from the GPR start, seed 0) 16 of the 18 explored
#: pours fell below R = 0.5 (2 of them broke the wrist's joint limit, most others spilled 0.1-0.4 l);
#: with these values 0 of 24 broke a limit and 2 reached R >= 0.95, but the first exploration step
#: (full size) still spills in 5 of 6 targets.
EXPLORATION_DEFAULTS = ExplorationConfig(sigma={"weights": 0.01, "goal_joints": 0.01, "duration": 0.05})


def flange_path(base_position_m=(0.0, 0.0, 1.05)):
    """``tool_path(q (T, 7)) -> (positions (T, 3) m, quaternions (T, 4))`` of the arm's flange."""
    chain = []

    def path(q):
        from kinpractice.sim import KinematicChain, pose_matrix
        from kinpractice.sim.kinematics import fk_batch

        if not chain:  # built on first use: the URDF is parsed once per setup
            chain.append(KinematicChain(base_in_world=pose_matrix(base_position_m, (1.0, 0.0, 0.0, 0.0))))
        return fk_batch(chain[0], np.asarray(q, dtype=float))

    return path


class JointDMPToolPath(JointDMPPath):
    """``decode_rollout`` of the study: a pour's vector -> flange positions (T, 3) m and quaternions (T, 4)."""

    def __init__(self, layout: dict, base_position_m=(0.0, 0.0, 1.05), samples: int = 200) -> None:
        super().__init__(layout, flange_path(tuple(float(v) for v in base_position_m)), samples)


def _fill_error(meas: dict) -> float | None:
    glass = meas.get("glass_l")
    return None if glass is None else abs(TARGET_L - float(glass))


def _demonstrate(task, query, seed: int):
    from kinpractice.tasks.pouring.task import fit_demonstration, movement_record

    recording = task.demonstrate(query, seed=seed)
    dmp = fit_demonstration(recording)
    replay = task.execute(dmp, query, seed=seed)
    return movement_record(task, query, dmp, recording=recording, outcome=replay, seed=seed, source="demonstration")


def pouring_latent_setup(task=None) -> LatentSetup:
    """The :class:`LatentSetup` of :class:`~kinpractice.tasks.pouring.task.PouringTask`."""
    if task is None:
        from kinpractice.tasks.pouring.task import PouringTask

        task = PouringTask()
    return joint_dmp_latent_setup(
        task, demonstrate=_demonstrate, demonstration_queries=task.corner_queries(), success_reward=SUCCESS_REWARD,
        tool_path=flange_path(tuple(task.config.base_position_m)), exploration=EXPLORATION_DEFAULTS,
        error=_fill_error, error_name="filling error", error_unit="l",
        description="joint DMP vector of the structured-exploration paper: 7 x 20 weights, tau, 7 goal angles")


#: The vector of a pour back to its DMP (the generic joint-DMP reader).
pour_from_vector = joint_dmp_from_vector
