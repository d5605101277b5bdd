"""The throwing task: a Talos left arm throws a ball with an elastic spoon.

Pipeline of one rollout (:meth:`ThrowingTask.execute`):

1. the Cartesian DMP of the spoon frame is rolled out at the simulation step;
2. the tool path becomes a joint path once per throw
   (:func:`~kinpractice.tasks.throwing.arm_path.plan_joint_path`: IK at 30 Hz,
   shape-preserving cubic between the IK samples, joint position and velocity
   limits of the URDF);
3. the Talos arm holding the elastic spoon (:mod:`~kinpractice.tasks.throwing.arm_body`)
   is a body of a fresh (or reset, bit-identical) pybullet world with the ball;
   its position controller follows the joint path with the URDF's effort limits
   (:func:`~kinpractice.tasks.throwing.scene.simulate_throw`); floor and basket
   are exact surfaces of the landing test;
4. release and landing are measured and the reward of the chosen system is
   computed (:mod:`~kinpractice.tasks.throwing.rewards`). A throw the arm cannot
   track (joint error above ``max_tracking_error_rad``) failed; every throw
   records its largest tracking error and its peak torque / effort.

Query: the basket centre on the floor as distance (m) and angle (rad) from
the point below the torso origin, angle 0 straight ahead (+x), positive to
the robot's left (+y).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kinpractice.tasks.base import Outcome, QuerySpace
from kinpractice.tasks.throwing import rewards as _rewards
from kinpractice.tasks.throwing import arm_path as _arm_path
from kinpractice.tasks.throwing.arm_path import default_spoon_chain, plan_joint_path
from kinpractice.tasks.throwing.scene import SceneSpec, ThrowRecord, simulate_throw
# The demonstrated throw's script lives with its teacher; re-exported here for the callers of the task.
from kinpractice.tasks.throwing.teacher import DEMO_FLICK_S, DEMO_HOLD_S, DEMO_Q_END, DEMO_Q_START, demonstrate_throw

@dataclass
class ThrowingTask:
    """Throw the ball into a basket at a query point (Task protocol; plain config, picklable).

    Parameters
    ----------
    scene : SceneSpec
        Physics constants (spoon, ball, basket, time step).
    distance_range_m : (float, float)
        Query bounds of the basket distance from the point below the torso, metres.
    angle_range_rad : (float, float)
        Query bounds of the basket direction, radians (0 ahead, + to the left).
        The defaults cover where the arm's throws land: the demonstration (with the
        arm in the physics) at 1.04-1.19 m, 0.23-0.28 rad (teacher seeds 0-4), and the
        throws of PoWER's exploration from it to either side.
    ik_rate_hz : float
        IK samples per second of the tool path.
    velocity_margin : float
        Fraction of the URDF joint velocity limits a throw may use.
    max_tracking_error_rad : float
        A throw whose arm lags its planned joint path by more than this (any
        joint, any step of the settling and the motion) failed: the arm cannot
        execute it (its motors saturate at the URDF efforts). 0.08 rad: the
        demonstrated flick saturates the elbow and lags by 0.02-0.03 rad (1-1.5 cm of
        spoon); the flicks of PoWER's exploration around it at weight noise 0.01 lag by
        up to 0.08 rad (3.5 cm) while they follow the path's shape; a faster swing lags
        more.
    """

    scene: SceneSpec = field(default_factory=SceneSpec)
    distance_range_m: tuple[float, float] = (0.3, 1.8)
    angle_range_rad: tuple[float, float] = (-0.4, 1.3)
    ik_rate_hz: float = 30.0
    velocity_margin: float = 1.0
    max_tracking_error_rad: float = 0.08
    name: str = "throwing"

    def __post_init__(self) -> None:
        self.query_space = QuerySpace(
            names=("distance", "angle"),
            units=("m", "rad"),
            low=(float(self.distance_range_m[0]), float(self.angle_range_rad[0])),
            high=(float(self.distance_range_m[1]), float(self.angle_range_rad[1])),
        )

    # ------------------------------------------------------------------ queries
    def target_xy(self, query) -> np.ndarray:
        """Basket centre (x, y) in metres for a (distance m, angle rad) query; ValueError if outside."""
        d, a = self.query_space.validate(query)
        return np.array([d * np.cos(a), d * np.sin(a)])

    def query_for_target(self, target_xy_m) -> np.ndarray:
        """The (distance, angle) query of a basket position (x, y) in metres (validated)."""
        xy = np.asarray(target_xy_m, dtype=float)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise ValueError(f"target must be 2 finite numbers (x, y) in metres, got {target_xy_m!r}")
        q = np.array([np.hypot(*xy), np.arctan2(xy[1], xy[0])])
        return self.query_space.validate(q)

    # ------------------------------------------------------------------ rollouts
    def execute(self, movement, query, seed: int = 0, reward: str = "exact") -> Outcome:
        """One throw of ``movement`` (a CartesianDMP of the spoon frame) at ``query``.

        Raises ValueError for a bad query or reward system (a caller mistake);
        everything that goes wrong in the rollout itself (DMP NaN, IK failure,
        joint limits, no landing) is an Outcome with reward 0 and ``failure``.

        Returns
        -------
        Outcome
            ``reward`` by the chosen system; ``measurements``: ``landing_x``,
            ``landing_y``, ``landing_z`` (m), ``downrange_error_m``,
            ``lateral_error_m``, ``error_m``, ``hit`` (1/0), ``release_t`` (s),
            ``release_speed_m_s``, ``flight_time_s``, ``grade``,
            ``downrange_direction``, ``lateral_direction``, ``target_x``,
            ``target_y``; ``trajectory``: ``t``, ``q``, ``qd``, ``tool_pos``,
            ``tool_quat``, ``ball_pos``, ``hinge_angle``.
        """
        target = self.target_xy(query)
        _rewards.check_reward_system(reward)
        dt = self.scene.timestep_s
        try:
            traj = movement.rollout(dt=dt)
            positions, quats = np.asarray(traj.positions), np.asarray(traj.quaternions)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            return self._failed(target, f"DMP rollout failed: {exc}")
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(quats))):
            return self._failed(target, "DMP rollout produced NaN or inf")
        return self.execute_path(np.asarray(traj.t), positions, quats, target, seed=seed, reward=reward)

    def execute_vector(self, theta, query, seed: int = 0, reward: str = "exact", tau: float | None = None) -> Outcome:
        """:meth:`execute` of ``CartesianDMP.from_vector(theta, tau)`` (tau: the demonstration's by default)."""
        from kinpractice.primitives import CartesianDMP

        theta = np.asarray(theta, dtype=float)
        if theta.shape != (164,):
            raise ValueError("theta must be the 164-parameter throw vector (the autoencoder paper's eq. 11), "
                             f"got shape {theta.shape}")
        self.query_space.validate(query)
        if not np.all(np.isfinite(theta)):
            return self._failed(self.target_xy(query), "parameter vector contains NaN or inf")
        tau = self.demo_tau_s if tau is None else float(tau)
        try:
            dmp = CartesianDMP.from_vector(theta, tau)
        except ValueError as exc:
            return self._failed(self.target_xy(query), f"invalid parameter vector: {exc}")
        return self.execute(dmp, query, seed=seed, reward=reward)

    @property
    def demo_tau_s(self) -> float:
        """tau of the demonstration's DMP: the recorded flick plus hold, seconds."""
        return float(DEMO_FLICK_S + DEMO_HOLD_S)

    def execute_path(self, t_s, positions_m, quats_wxyz, target_xy_m, seed: int = 0, reward: str = "exact",
                     q_start=None, full_physics: bool = False) -> Outcome:
        """Throw along a spoon-frame path given as samples at the simulation step.

        ``full_physics``: pybullet steps the arm, spoon and ball to the landing (see
        :func:`~kinpractice.tasks.throwing.scene.simulate_throw`; the same landing as
        the default to rounding, tested).
        """
        chain = default_spoon_chain()
        q0 = DEMO_Q_START if q_start is None else np.asarray(q_start, dtype=float)
        try:
            path = plan_joint_path(chain, t_s, positions_m, quats_wxyz, q0, ik_rate_hz=self.ik_rate_hz,
                                   velocity_margin=self.velocity_margin)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            # A wild parameter vector (e.g. from a decoder) can make the path degenerate.
            return self._failed(target_xy_m, f"joint path planning failed: {exc}")
        return self._execute_joint_path(path, target_xy_m, seed, reward, full_physics)

    def execute_joints(self, t_s, q, qd, target_xy_m, seed: int = 0, reward: str = "exact",
                       full_physics: bool = False) -> Outcome:
        """Throw along a joint path (radians and rad/s at the simulation step): the arm follows it as it is."""
        from kinpractice.tasks.throwing.arm_path import joint_path

        path = joint_path(default_spoon_chain(), t_s, q, qd, velocity_margin=self.velocity_margin)
        return self._execute_joint_path(path, target_xy_m, seed, reward, full_physics)

    def _execute_joint_path(self, path, target_xy_m, seed: int, reward: str, full_physics: bool) -> Outcome:
        if path.failure is not None:
            return self._failed(target_xy_m, path.failure)
        rec = simulate_throw(self.scene, path.positions_m, path.quats_wxyz, target_xy_m, seed=seed,
                             joint_path=(path.q, path.qd), arm_base_position_m=_arm_path.ARM_BASE_POSITION_M,
                             arm_base_quat_wxyz=_arm_path.ARM_BASE_QUAT_WXYZ, full_physics=full_physics)
        return self._outcome(rec, path, target_xy_m, reward)

    # ------------------------------------------------------------------ outcomes
    def _failed(self, target_xy_m, reason: str) -> Outcome:
        return Outcome(reward=0.0, measurements={"target_x": float(target_xy_m[0]), "target_y": float(target_xy_m[1])},
                       trajectory={}, failure=reason)

    def _outcome(self, rec: ThrowRecord, path, target_xy_m, reward: str) -> Outcome:
        n = len(rec.t_s)
        traj = {
            "t": rec.t_s,
            "q": path.q[1:n + 1] if path.q is not None else np.zeros((0, 7)),
        "q_measured": (rec.joint_positions_rad[rec.settle_steps:] if rec.joint_positions_rad is not None
                       else np.zeros((0, 7))),
            "qd": path.qd[1:n + 1] if path.qd is not None else np.zeros((0, 7)),
            "tool_pos": rec.tool_positions_m,
            "tool_quat": rec.tool_quats_wxyz,
            "ball_pos": rec.ball_positions_m,
            "hinge_angle": rec.hinge_angle_rad,
        }
        meas = {"target_x": float(target_xy_m[0]), "target_y": float(target_xy_m[1]),
                "tracking_error_m": rec.tracking_error_m,
                "tracking_error_rad": rec.tracking_error_rad,
                "peak_torque_fraction": rec.peak_torque_fraction,
                "ball_touched_arm": float(rec.ball_touched_arm),
                "ik_position_error_m": path.ik_position_error_m}
        if rec.tracking_error_rad > self.max_tracking_error_rad:
            return Outcome(reward=0.0, measurements=meas, trajectory=traj, failure=(
                f"the arm cannot track the joint path: tracking error {rec.tracking_error_rad:.3f} rad "
                f"(spoon {rec.tracking_error_m * 1000:.0f} mm) > {self.max_tracking_error_rad:g} rad, "
                f"peak torque {rec.peak_torque_fraction:.2f} of the URDF effort"))
        if not rec.landed:
            return Outcome(reward=0.0, measurements=meas, trajectory=traj, failure=rec.failure)
        landing = rec.landing_centre_m
        down, lat = _rewards.landing_errors(landing[:2], target_xy_m)
        sg = _rewards.signed_grade(down, lat, rec.hit, self.scene.basket_inner_radius_m)
        meas.update(
            landing_x=float(landing[0]), landing_y=float(landing[1]), landing_z=float(landing[2] - self.scene.ball_radius_m),
            downrange_error_m=down, lateral_error_m=lat, error_m=float(np.hypot(down, lat)), hit=float(rec.hit),
            landing_t=float(rec.landing_time_s), grade=float(sg.grade),
            downrange_direction=float(sg.downrange_direction), lateral_direction=float(sg.lateral_direction),
        )
        if rec.released:
            meas.update(release_t=float(rec.release_time_s),
                        release_speed_m_s=float(np.linalg.norm(rec.release_velocity_m_s)),
                        flight_time_s=float(rec.landing_time_s - rec.release_time_s))
            for k, axis in enumerate("xyz"):
                meas[f"release_{axis}"] = float(rec.release_position_m[k])
                meas[f"release_v{axis}"] = float(rec.release_velocity_m_s[k])
        value = _rewards.reward_for(reward, down, lat, rec.hit, self.scene.basket_inner_radius_m)
        return Outcome(reward=float(value), measurements=meas, trajectory=traj, failure=None)

    # ------------------------------------------------------------------ teacher
    def demonstrate(self, query=None, seed: int = 0):
        """The scripted teacher's kinesthetic throw (see :mod:`kinpractice.tasks.throwing.teacher`).

        ``query`` is accepted for the Task protocol and validated when given; the
        teacher always demonstrates the same flick (the throw lands where it
        lands, the learner adapts it to a target).
        """
        if query is not None:
            self.query_space.validate(query)
        return demonstrate_throw(self, seed=seed)
