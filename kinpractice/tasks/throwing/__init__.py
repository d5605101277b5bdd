"""Throwing with a passive elastic spoon held by the Talos arm (the autoencoder paper's task).

``ThrowingTask`` (the Task), the reward systems (:mod:`.rewards`), the spoon
physics (:mod:`.spoon`), the arm holding it (:mod:`.arm_body`), the throw
simulation (:mod:`.scene`), the ball
flight geometry (:mod:`.flight`), the arm's joint path (:mod:`.arm_path`) and
the scripted teacher (:mod:`.teacher`).
"""

from kinpractice.tasks.throwing.rewards import (
    REWARD_SYSTEMS,
    SignedGrade,
    bracketing_proposal,
    exact_reward,
    grade,
    landing_errors,
    reward_for,
    signed_error_estimate,
    signed_grade,
    unsigned_reward,
)
from kinpractice.tasks.throwing.scene import TIMESTEP_S, SceneSpec, ThrowRecord, simulate_throw
from kinpractice.tasks.throwing.spoon import SpoonSpec
from kinpractice.tasks.throwing.task import ThrowingTask

__all__ = [
    "REWARD_SYSTEMS",
    "SceneSpec",
    "SignedGrade",
    "SpoonSpec",
    "TIMESTEP_S",
    "ThrowRecord",
    "ThrowingTask",
    "bracketing_proposal",
    "exact_reward",
    "grade",
    "landing_errors",
    "reward_for",
    "signed_error_estimate",
    "signed_grade",
    "simulate_throw",
    "unsigned_reward",
]
