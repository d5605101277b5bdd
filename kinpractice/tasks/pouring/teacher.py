"""The scripted pouring teacher: kinesthetic guiding of the arm holding the bottle, closed loop on the liquid.

The teacher's hand (:class:`kinpractice.teach.Teacher`, a spring-damper on
the flange) follows a path of the *bottle* parametrized by its tilt theta
(radians, bottle axis from the vertical) and the position of the mouth's lip
(the lowest point of the mouth, where the liquid leaves):

1. approach (``approach_s``): from the home pose (upright) the lip moves with a
   minimum-jerk profile to the pour point ``L*`` above the glass, while theta
   follows a quintic from 0 (at rest) to ``theta_lip(v) - pre_lip_rad`` arriving
   with the pour rate ``omega``;
2. pour: the bottle turns about the lip (the lip stays at ``L*``, so the
   stream leaves from one point) at the constant rate ``omega`` while the
   teacher watches the liquid;
3. stop and return (``return_s``): as soon as what the teacher sees in the
   glass and in the stream, plus what its own model of the bottle says will
   still run out while it turns back, reaches the target (0.2 l), theta
   follows a quintic from (theta_stop, omega) back to upright at rest; the
   lip stays at ``L*`` for ``lip_hold_s`` and then moves home with a
   minimum-jerk profile;
4. hold at home (``final_hold_s``).

``theta_lip(v)`` solves ``V_cap(theta) = v`` (the tilt at which the liquid
reaches the lip, :func:`kinpractice.tasks.pouring.liquid.capacity_below_lip_l`);
it is what makes the demonstrated movement depend on the fill level (about
71 deg for 1.0 l, 83 deg for 0.65 l, 91 deg for 0.3 l with the default
bottle: nearly affine in v except close to full). All demonstrations share
this shape and these durations, so they differ smoothly across queries
(structured-exploration paper, section III-B: generalization needs similar example movements).

What the teacher sees (it is the demonstrator, not the learner): the liquid
in the glass and in flight (the simulator's particle states), and its own
forward model of the bottle (:class:`~kinpractice.tasks.pouring.liquid.ReducedLiquid`
copied and stepped along the planned return). The reward of a rollout is
computed from the scale and the wrist F/T only (:mod:`kinpractice.tasks.pouring.task`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from kinpractice.primitives.quaternion import quaternion_from_matrix
from kinpractice.tasks.pouring.liquid import BottleShape, capacity_below_lip_l

#: Bottle axes expressed in the flange frame: bottle z (its axis, to the mouth)
#: = flange x, bottle x (the side it leans to) = flange y, bottle y = flange z.
BOTTLE_IN_FLANGE_ROTATION = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def bottle_in_flange_position_m(grasp_height_m: float) -> np.ndarray:
    """Bottle frame origin (inside bottom centre) in the flange frame: ``grasp_height_m`` below along the axis."""
    return np.array([-float(grasp_height_m), 0.0, 0.0])


def _rot_x(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


#: Upright bottle in the world: it leans (its +x) towards world -y, i.e. it pours
#: towards the robot's midline; its axis is world +z.
UPRIGHT_BOTTLE_ROTATION = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def bottle_rotation(theta_rad: float) -> np.ndarray:
    """World rotation of the bottle tilted by theta about world +x (axis z -> cos z - sin y)."""
    return _rot_x(theta_rad) @ UPRIGHT_BOTTLE_ROTATION


def lip_in_bottle_m(shape: BottleShape) -> np.ndarray:
    """The lowest mouth point when the bottle leans to its +x: (r_mouth, 0, z_mouth), metres."""
    return np.array([shape.mouth_radius_m, 0.0, shape.mouth_z_m])


def flange_pose_for(theta_rad: float, lip_world_m, shape: BottleShape, grasp_height_m: float):
    """Flange pose (position m, quaternion (w, x, y, z)) that puts the bottle's lip at ``lip_world_m`` at tilt theta."""
    r_wb = bottle_rotation(theta_rad)
    origin = np.asarray(lip_world_m, dtype=float) - r_wb @ lip_in_bottle_m(shape)
    flange_in_bottle = np.array([0.0, 0.0, float(grasp_height_m)])
    r_wf = r_wb @ BOTTLE_IN_FLANGE_ROTATION.T
    return origin + r_wb @ flange_in_bottle, quaternion_from_matrix(r_wf)


def lip_angle_rad(shape: BottleShape, volume_l: float) -> float:
    """theta_lip: the tilt (radians) at which ``volume_l`` litres reach the lip, ``V_cap(theta) = v``.

    ``V_cap`` falls monotonically with theta, so bisection on [0, pi] converges.
    """
    if not (0.0 < volume_l <= shape.capacity_l):
        raise ValueError(f"volume_l must be in (0, {shape.capacity_l:.3f}] litres, got {volume_l}")
    lo, hi = 0.0, np.pi
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if capacity_below_lip_l(shape, mid) > volume_l:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _min_jerk(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def _quintic(t: float, duration: float, p0: float, v0: float, p1: float, v1: float) -> float:
    """Quintic with position/velocity at both ends and zero acceleration there (Hermite), value at t in [0, T]."""
    t = min(max(t, 0.0), duration)
    T = duration
    # p(t) = p0 + v0 t + a3 t^3 + a4 t^4 + a5 t^5 with p(T)=p1, p'(T)=v1, p''(T)=0 (p''(0)=0 by construction).
    h = p1 - p0 - v0 * T
    dv = v1 - v0
    a3 = (10.0 * h - 4.0 * dv * T) / T**3
    a4 = (-15.0 * h + 7.0 * dv * T) / T**4
    a5 = (6.0 * h - 3.0 * dv * T) / T**5
    return p0 + v0 * t + a3 * t**3 + a4 * t**4 + a5 * t**5


@dataclass(frozen=True)
class PourScript:
    """Timing and rates of the teacher's pour (seconds, radians, litres).

    Attributes
    ----------
    approach_s : float
        Home -> pour point, seconds.
    pre_lip_rad : float
        The slow pour phase starts this far before theta_lip, radians.
    pour_rate_rad_s : float
        omega, the tilt rate while pouring, rad/s.
    max_pour_s : float
        Longest pour phase, seconds (a safety stop; the target is reached long before).
    return_s : float
        Back upright and home, seconds.
    lip_hold_s : float
        The lip stays over the glass this long after the stop, seconds (the stream dies down).
    final_hold_s : float
        Hold at home at the end, seconds.
    target_l : float
        What the teacher pours, litres (the structured-exploration paper: 0.2).
    predict_every : int
        The teacher re-evaluates its stop rule every this many physics steps.
    """

    approach_s: float = 2.5
    pre_lip_rad: float = np.deg2rad(5.0)
    pour_rate_rad_s: float = np.deg2rad(5.0)
    max_pour_s: float = 8.0
    return_s: float = 2.0
    lip_hold_s: float = 0.5
    final_hold_s: float = 0.5
    target_l: float = 0.2
    predict_every: int = 4


class PourPlan:
    """The hand's path (``path(t) -> (position, quaternion)`` of the flange) with a closed-loop stop.

    Parameters
    ----------
    shape : BottleShape
    volume_l : float
        What the bottle holds, litres.
    home_lip_m, pour_lip_m : array (3,)
        Lip position at home (bottle upright) and over the glass, metres.
    grasp_height_m : float
        Height of the grasp (flange origin) above the bottle's inside bottom, metres.
    script : PourScript
    """

    def __init__(self, shape: BottleShape, volume_l: float, home_lip_m, pour_lip_m, grasp_height_m: float,
                 script: PourScript):
        self.shape = shape
        self.script = script
        self.grasp_height_m = float(grasp_height_m)
        self.home_lip = np.asarray(home_lip_m, dtype=float)
        self.pour_lip = np.asarray(pour_lip_m, dtype=float)
        self.theta_lip = lip_angle_rad(shape, volume_l)
        self.theta_start = self.theta_lip - script.pre_lip_rad
        self.t_stop: float | None = None
        self.theta_stop: float | None = None

    @property
    def max_duration_s(self) -> float:
        s = self.script
        return s.approach_s + s.max_pour_s + s.return_s

    @property
    def end_s(self) -> float | None:
        """When the hand is back home (None before the stop), seconds."""
        return None if self.t_stop is None else self.t_stop + self.script.return_s

    def pour_theta(self, t: float) -> float:
        """theta of the un-stopped plan at time t (approach, then constant-rate pour)."""
        s = self.script
        if t <= s.approach_s:
            return _quintic(t, s.approach_s, 0.0, 0.0, self.theta_start, s.pour_rate_rad_s)
        return self.theta_start + s.pour_rate_rad_s * (t - s.approach_s)

    def return_theta(self, tau: float) -> float:
        """theta at ``tau`` seconds after the stop."""
        return _quintic(tau, self.script.return_s, self.theta_stop, self.script.pour_rate_rad_s, 0.0, 0.0)

    def theta(self, t: float) -> float:
        if self.t_stop is None or t <= self.t_stop:
            return self.pour_theta(t)
        return self.return_theta(t - self.t_stop)

    def lip(self, t: float) -> np.ndarray:
        s = self.script
        if self.t_stop is None or t <= self.t_stop:
            return self.home_lip + _min_jerk(t / s.approach_s) * (self.pour_lip - self.home_lip)
        u = (t - self.t_stop - s.lip_hold_s) / (s.return_s - s.lip_hold_s)
        return self.pour_lip + _min_jerk(u) * (self.home_lip - self.pour_lip)

    def __call__(self, t: float):
        return flange_pose_for(self.theta(t), self.lip(t), self.shape, self.grasp_height_m)

    def stop(self, t: float) -> None:
        """Begin the return at time ``t`` (idempotent)."""
        if self.t_stop is None:
            self.t_stop = float(max(t, self.script.approach_s))
            self.theta_stop = self.pour_theta(self.t_stop)

    def predicted_return_outflow_l(self, liquid, t: float, theta_now: float, dt: float) -> float:
        """Litres the bottle would still release if the return began now (teacher's forward model).

        Steps a copy of the reduced liquid along the return quintic, offset by
        the current lag of the real tilt behind the plan, until the flow has
        stopped for good (theta 5 degrees below the lip angle of what is left).
        """
        model = copy.deepcopy(liquid)
        units0 = model.units
        theta_stop = self.pour_theta(t)
        lag = theta_now - theta_stop
        saved = self.theta_stop
        self.theta_stop = theta_stop
        try:
            tau = 0.0
            while tau < self.script.return_s:
                th = self.return_theta(tau) + lag
                model.step(th, dt)
                tau += dt
                if th < theta_stop - np.deg2rad(8.0):
                    break
        finally:
            self.theta_stop = saved
        return (units0 - model.units) * model.unit_volume_l


class NullSpaceHold:
    """The teacher's second hand on the elbow: keeps the redundant arm's null space at the home posture.

    A wrench on the flange fixes 6 of the 7 joint coordinates; the seventh
    (the elbow's swivel) would drift. This pre-step hook adds to the arm's
    compliant-mode torques (pybullet accumulates ``TORQUE_CONTROL`` torques
    within a step) a joint spring projected on the null space of the
    flange Jacobian J::

        tau_null = (I - J^+ J)^T K (q_home - q)

    which does not push the flange statically (J (I - J^+ J) = 0).
    """

    def __init__(self, arm, q_home, stiffness_nm_rad: float = 5.0):
        self.arm = arm
        self.q_home = np.asarray(q_home, dtype=float)
        self.k = float(stiffness_nm_rad)

    def __call__(self) -> None:
        arm = self.arm
        if arm.mode != "compliant":
            return
        q, qd = arm.joint_state()
        j = arm.jacobian(q)
        null = np.eye(7) - np.linalg.pinv(j) @ j
        tau = null.T @ (self.k * (self.q_home - q))
        c = arm.world.client
        c.setJointMotorControlArray(arm.body_id, arm.joint_indices, c.TORQUE_CONTROL, forces=tau.tolist())


def guide_pour(scene, volume_l: float, glass_xy, script: PourScript, seed: int = 0):
    """Kinesthetically guide one pour in ``scene`` (a :class:`~kinpractice.tasks.pouring.task.PouringScene`).

    Returns
    -------
    Recording
        The recording of the joint trajectory (100 Hz), with ``info`` holding
        the stop time (``t_stop_s``), the tilt at the stop (``theta_stop_deg``),
        the lip angle (``theta_lip_deg``) and what the teacher expected in the glass.
    """
    from kinpractice.teach import Recorder, Teacher, guide

    cfg = scene.config
    plan = PourPlan(
        scene.bottle_shape,
        volume_l,
        scene.home_lip_m(),
        scene.pour_lip_m(glass_xy),
        cfg.grasp_height_m,
        script,
    )
    hand = Teacher(
        path=plan,
        path_duration_s=plan.max_duration_s,
        stiffness_n_m=cfg.hand_stiffness_n_m,
        damping_ns_m=cfg.hand_damping_ns_m,
        rot_stiffness_nm_rad=cfg.hand_rot_stiffness_nm_rad,
        rot_damping_nms_rad=cfg.hand_rot_damping_nms_rad,
        tremor_m=cfg.hand_tremor_m,
        final_hold_s=0.0,
        rng=np.random.default_rng(seed),
    )
    physics = scene.physics
    dt = scene.world.timestep_s
    state = {"k": 0, "expected_l": float("nan")}

    def on_step(t: float) -> bool:
        state["k"] += 1
        if scene.broken_reason() is not None:
            return True
        if plan.t_stop is None and t >= script.approach_s and state["k"] % script.predict_every == 0:
            truth = physics.ground_truth()
            seen_l = (truth.glass + truth.flight) * truth.unit_volume_l
            coming_l = plan.predicted_return_outflow_l(physics.liquid, t, physics.tilt_rad(), dt * script.predict_every)
            state["expected_l"] = seen_l + coming_l
            if seen_l + coming_l >= script.target_l or t >= script.approach_s + script.max_pour_s:
                plan.stop(t)
        return plan.end_s is not None and t >= plan.end_s + script.final_hold_s

    elbow = NullSpaceHold(scene.arm, scene.q_home, scene.config.null_space_stiffness_nm_rad)
    scene.world.add_pre_step(elbow)
    try:
        recording = guide(scene.world, scene.arm, hand, Recorder(rate_hz=100.0), on_step=on_step,
                          max_duration_s=plan.max_duration_s + script.final_hold_s)
    finally:
        scene.world.remove_pre_step(elbow)
    recording.info.update(
        {
            "t_stop_s": float("nan") if plan.t_stop is None else plan.t_stop,
            "theta_stop_deg": float("nan") if plan.theta_stop is None else float(np.degrees(plan.theta_stop)),
            "theta_lip_deg": float(np.degrees(plan.theta_lip)),
            "teacher_expected_l": state["expected_l"],
            "broken": scene.broken_reason() or "",
        }
    )
    return recording


__all__ = [
    "BOTTLE_IN_FLANGE_ROTATION",
    "PourPlan",
    "PourScript",
    "bottle_in_flange_position_m",
    "bottle_rotation",
    "flange_pose_for",
    "guide_pour",
    "lip_angle_rad",
]
