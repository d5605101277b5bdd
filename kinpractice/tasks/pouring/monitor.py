"""Watching a rollout step by step: the bottle's tilt, and a stop as soon as the episode breaks."""

from __future__ import annotations

import numpy as np

#: Seconds between two checks that the bottle is still in the grasp during a rollout.
GRASP_CHECK_S = 0.05


class RolloutMonitor:
    """``on_step_state`` of :meth:`Arm.track` in a rollout: records the tilt, stops a broken rollout.

    Every step: the bottle tilt (radians) is appended to ``tilt``, and the
    joint state that ``track`` just read is checked (non-finite, exploding
    velocity; :meth:`PouringScene.joint_broken_reason`), so those breaks stop
    the rollout at the step they happen. Every ``GRASP_CHECK_S`` seconds (12
    steps at 240 Hz) the bottle is checked against the grasp
    (:meth:`PouringScene.grasp_broken_reason`): it reads the bottle and
    gripper poses and costs about six joint checks, and a dropped bottle
    stays dropped, so a rollout whose bottle slips out is detected at most
    ``GRASP_CHECK_S`` seconds later (it fails with R = 0 either way; only
    the recorded trajectory is up to 11 steps longer and the reported gap
    larger). None of the checks changes the simulation: they only read it.
    """

    def __init__(self, scene):
        self.scene = scene
        self.tilt: list[float] = []
        self.reason: str | None = None
        self._tilt_rad = scene.physics.tilt_rad
        self._velocity_bound = 3.0 * scene.arm.velocity_limits
        self._grasp_every = max(1, int(round(GRASP_CHECK_S / scene.world.timestep_s)))
        self._steps = 0

    def __call__(self, t: float, q: np.ndarray, qd: np.ndarray) -> bool:
        self.tilt.append(self._tilt_rad())
        self._steps += 1
        # One cheap test for the common healthy case; NaN fails "<=", so it is caught here too.
        if not (np.isfinite(q).all() and (np.abs(qd) <= self._velocity_bound).all()):
            self.reason = self.scene.joint_broken_reason(q, qd)
        elif self._steps % self._grasp_every == 0:
            self.reason = self.scene.grasp_broken_reason()
        return self.reason is not None

