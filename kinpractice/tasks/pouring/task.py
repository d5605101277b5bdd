"""The pouring task of the structured-exploration paper (section IV): pour 0.2 l into a glass on a scale.

Scene (world frame, metres; the arm's torso_2_link at ``base_position_m``):
a table, a kitchen scale at the query position (x, y) with a glass on it, and
the Talos left arm holding a bottle with v litres upright at a fixed home
pose. Query ``q = [x, y, v]``: the glass position over the rectangle whose
corners are the demonstrated positions (as in the structured-exploration paper, Fig. 2) and the volume
in the bottle, 0.3 to 1.0 l.

Reward (structured-exploration paper, eq. 7), from the sensors only::

    m_g = scale reading after the pour (litres, water 1 kg/l)
    m_p = (F_before - F_after) . (-g_hat) / g   (static wrist F/T, world frame, at home, at rest)
    m_s = max(0, m_p - m_g)
    R   = 5 (0.2 - |0.2 - m_g| - m_s)  clipped to [0, 1]

The simulator's bookkeeping of every liquid unit is reported beside the
readings (keys ending in ``_true``) and never enters R.

By default the readings come through a noisy
:class:`~kinpractice.tasks.pouring.sensors.SensorModel` (a kitchen scale
with 1 g resolution that settles, a wrist F/T with noise, resolution and a
drifting bias) and every trial's world varies a little (glass position,
liquid, grasp), all drawn from the rollout seed; ``sensors="ideal"`` reads
the simulator as it is, with identical trials.

A :class:`PouringTask` holds plain configuration (picklable); every
:meth:`PouringTask.execute` and :meth:`PouringTask.demonstrate` builds a
fresh :class:`~kinpractice.tasks.pouring.rig.PouringScene` (its own pybullet
client) in the calling process. The pieces live in their own modules
(``config``, ``rig``, ``monitor``, ``reward``, ``sensors``); this module
re-exports them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kinpractice.tasks.base import Outcome, QuerySpace
from kinpractice.tasks.pouring.config import N_BASIS, TARGET_L, PouringConfig
from kinpractice.tasks.pouring.monitor import GRASP_CHECK_S, RolloutMonitor
from kinpractice.tasks.pouring.reward import reward_eq7
from kinpractice.tasks.pouring.rig import PouringScene, _home_joint_angles
from kinpractice.tasks.pouring.sensors import SensorModel, resolve_sensor_model

#: The monitor's former private name (kept for callers that import it from here).
_RolloutMonitor = RolloutMonitor


@dataclass
class PouringTask:
    """Pour 0.2 l into the glass at (x, y) from a bottle holding v litres (Task protocol; picklable).

    Parameters
    ----------
    config : PouringConfig
    sensors : {"noisy", "ideal"} or SensorModel, default "noisy"
        How the scale and the wrist F/T read, and how much each trial's
        world varies (:mod:`~kinpractice.tasks.pouring.sensors`).
    """

    config: PouringConfig = field(default_factory=PouringConfig)
    name: str = "pouring"
    sensors: Any = "noisy"

    def __post_init__(self) -> None:
        self.sensor_model: SensorModel = resolve_sensor_model(self.sensors)
        c = self.config
        self.query_space = QuerySpace(
            names=("x", "y", "v"),
            units=("m", "m", "l"),
            low=(c.x_range_m[0], c.y_range_m[0], c.volume_range_l[0]),
            high=(c.x_range_m[1], c.y_range_m[1], c.volume_range_l[1]),
        )

    # ------------------------------------------------------------------ queries
    @property
    def bottle_capacity_l(self) -> float:
        from kinpractice.tasks.pouring.liquid import BottleShape

        return BottleShape().capacity_l

    def corner_queries(self) -> np.ndarray:
        """The structured-exploration paper's eight demonstrations: the four corners of the rectangle x {0.3, 1.0} l, shape (8, 3)."""
        c = self.config
        return np.array([[x, y, v] for v in c.volume_range_l for x in c.x_range_m for y in c.y_range_m])

    def check_query(self, query) -> np.ndarray:
        """The query as a (3,) array, or ValueError (volume above the bottle's capacity, outside the bounds)."""
        q = np.asarray(query, dtype=float)
        if q.shape == (3,) and np.isfinite(q[2]) and q[2] > self.bottle_capacity_l:
            raise ValueError(
                f"volume v={q[2]:g} l is above the bottle's capacity of {self.bottle_capacity_l:.3f} l"
            )
        return self.query_space.validate(q)

    def home_joint_angles(self) -> np.ndarray:
        """The fixed start and end pose (radians): bottle upright at ``home_flange_m``."""
        return np.array(_home_joint_angles(self.config))

    # ------------------------------------------------------------------ teacher
    def demonstrate(self, query, seed: int = 0):
        """The scripted teacher pours at ``query`` by kinesthetic guiding; returns the Recording."""
        from kinpractice.tasks.pouring.teacher import guide_pour

        q = self.check_query(query)
        with PouringScene(self.config, q[:2], q[2], seed, sensors=self.sensor_model) as scene:
            scene.settle_and_tare()
            # The teacher sees where the glass really stands (trial variation), not the query.
            recording = guide_pour(scene, q[2], scene.glass_xy_m, self.config.script, seed)
            scene.settle_liquid()
            recording.info.update({f"{k}_after_demo": v for k, v in scene.truth_l().items()})
            recording.info["scale_l_after_demo"] = scene.scale_l()
        if recording.info.get("broken"):
            raise ValueError(f"the teacher's demonstration at {q.tolist()} broke: {recording.info['broken']}")
        return recording

    # ------------------------------------------------------------------ rollout
    def execute(self, movement, query, seed: int = 0) -> Outcome:
        """Execute a joint-space DMP at ``query`` in a fresh world; never raises for a broken rollout.

        The DMP is rolled out from the home pose (its own ``y0`` is replaced by
        the task's start pose), checked against the joint position and velocity
        limits (a violation is reported as a failure, nothing is executed),
        tracked with the arm's position controller, then the arm holds until
        the liquid is at rest. R uses the scale and the static wrist force
        before and after, both at rest (module docstring).

        A rollout that breaks ends with R = 0 and a reason: a non-finite or
        exploding joint state stops it at the step it appears; a bottle
        slipping out of the grasp is checked every ``GRASP_CHECK_S`` = 50 ms
        and at the end of the movement, so it is detected at most 50 ms
        after it happens (see :class:`_RolloutMonitor`).
        """
        import pybullet

        q = self.check_query(query)
        try:
            return self._execute(movement, q, seed)
        # What a wild movement can make the simulation or the numerics raise is a failed rollout;
        # anything else (TypeError, AttributeError...) is a bug and propagates.
        except (pybullet.error, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            return Outcome(0.0, {}, {}, f"rollout broke: {type(exc).__name__}: {exc}")

    def _execute(self, movement, q: np.ndarray, seed: int) -> Outcome:
        from kinpractice.sim import KinematicChain, urdf
        from kinpractice.sim.arm import joint_limit_violation

        cfg = self.config
        home = self.home_joint_angles()
        if getattr(movement, "dof", 7) != 7:
            return Outcome(0.0, {}, {}, f"the movement has {movement.dof} DoFs; the arm has 7")
        traj = movement.rollout(dt=cfg.dmp_dt_s, duration=movement.tau, y0=home)
        chain = KinematicChain()
        # Tolerance 0: a command at the very limit is accepted, one beyond it is refused.
        reason = joint_limit_violation(
            traj.y, traj.yd, chain.lower, chain.upper, chain.velocity_limits, urdf.ARM_JOINTS, tolerance_rad=0.0
        )
        if reason is not None:
            return Outcome(0.0, {}, {"t": traj.t, "q_des": traj.y}, "joint limits: " + reason)
        # No camera looks at a rollout: build it without the renderer (faster, same physics).
        with PouringScene(cfg, q[:2], q[2], seed, renderable=False, sensors=self.sensor_model) as scene:
            scene.settle_and_tare()
            force_before = scene.static_force_n()
            monitor = RolloutMonitor(scene)
            result = scene.arm.track(traj.t, traj.y, traj.yd, on_step_state=monitor)
            if monitor.reason is None and not result.stopped_early:
                # The last grasp check may be up to GRASP_CHECK_S old.
                monitor.reason = scene.grasp_broken_reason()
            trajectory = {"t": result.t, "q": result.q, "q_des": result.q_des, "tilt_rad": np.asarray(monitor.tilt)}
            if monitor.reason is not None:
                return Outcome(0.0, {}, trajectory, monitor.reason)
            scene.settle_liquid()
            reason = scene.broken_reason()
            if reason is not None:
                return Outcome(0.0, {}, trajectory, reason)
            force_after = scene.static_force_n()
            glass_l = scene.scale_l()
            truth = scene.truth_l()
        from kinpractice.tasks.pouring.scene import liquid_left_from_forces_l

        poured_l = liquid_left_from_forces_l(force_before, force_after)
        spill_l = poured_l - glass_l
        measurements = {
            "glass_l": glass_l,
            "spill_l": spill_l,
            "poured_l": poured_l,
            "glass_l_true": truth["glass_l"],
            "spill_l_true": truth["spilled_l"],
            "poured_l_true": truth["initial_l"] - truth["bottle_l"],
            "in_flight_l_true": truth["flight_l"],
            "spill_on_pan_l_true": truth["spilled_on_pan_l"],
            "glass_error_l": glass_l - truth["glass_l"],
            "poured_error_l": poured_l - (truth["initial_l"] - truth["bottle_l"]),
            "max_tracking_error_rad": result.max_error_rad,
        }
        for k, v in measurements.items():
            if not math.isfinite(v):
                return Outcome(0.0, measurements, trajectory, f"non-finite reading {k}")
        return Outcome(reward_eq7(glass_l, spill_l), measurements, trajectory, None)


__all__ = [
    "N_BASIS",
    "TARGET_L",
    "PouringConfig",
    "PouringScene",
    "PouringTask",
    "GRASP_CHECK_S",
    "RolloutMonitor",
    "SensorModel",
    "reward_eq7",
]


def __getattr__(name: str):
    # The movement records and the renderer live in their own modules; old imports keep working.
    if name in ("fit_demonstration", "movement_record"):
        from kinpractice.tasks.pouring import records

        return getattr(records, name)
    if name == "render_pour":
        from kinpractice.tasks.pouring.render import render_pour

        return render_pour
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
