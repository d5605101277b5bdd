"""The throwing tasks as the autoencoder paper's pipeline sees them (:class:`~kinpractice.latent.setup.LatentSetup`).

- the movement is the Cartesian DMP of the spoon frame, the paper's eq. 11 vector
  ``[w_x, w_y, w_z, w_u1, w_u2, w_u3, p0, q0, g_p, g_o]`` (6 x 25 weights + 14 =
  164 values), with ``tau`` in the layout;
- every learner starts from the demonstrated throw (:func:`start_throw`, stored
  once in the database with source ``demonstration``);
- reward systems ``exact``, ``unsigned`` and ``signed``
  (:mod:`kinpractice.tasks.throwing.rewards`); the signed one brings the
  bracketing proposal (:func:`signed_proposal`);
- exploration: a generic Gaussian over the whole vector (weights per CDMP
  dimension scaled by its largest |weight|, start and goal pose in metres and
  radians), and the named option ``arm_modes``: two directions of the vector
  along which the arm's own throw turns (shoulder yaw) and lengthens (elbow
  amplitude) (:func:`arm_modes`). :data:`DEFAULT_OPTION` says which the
  throwing experiment uses by default;
- targets: (distance m, angle rad) of the basket, drawn around where the start
  throw lands (:func:`throw_target_box`); target separations are measured on the floor (x, y), metres.

:func:`throwing_latent_setup` is the pybullet task's, :func:`synthetic_latent_setup`
the numpy stand-in's (:class:`~kinpractice.tasks.throwing.synthetic.SyntheticThrowingTask`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kinpractice.latent.setup import (ExplorationConfig, LatentSetup, RewardedTask, RewardSystem, StartMovement,
                                      VectorBlock)

__all__ = ["throwing_latent_setup", "synthetic_latent_setup", "start_throw", "throw_layout", "throw_blocks",
           "arm_modes", "signed_proposal", "signed_feedback_proposal", "throw_target_box", "floor_xy",
           "EXPLORATION_DEFAULTS", "EXPLORATION_OPTIONS", "DEFAULT_OPTION", "N_BASIS"]

N_BASIS = 25

#: Generic Gaussian exploration over the whole throw vector (weights as a fraction of each CDMP
#: dimension's largest |weight|; goal pose in metres / radians; the start pose stays where the
#: arm stands). With the arm in the physics, 0.01 / 1 mm / 2 mrad make 1.3 % of the throws fail
#: and move the landing by 0.43 m on average (scenarios/throw_exploration_room.py, 3 x 100 throws).
EXPLORATION_DEFAULTS = ExplorationConfig(sigma={"weights": 0.01, "goal_position": 0.001,
                                                "goal_orientation": 0.002})
#: Named alternatives over the defaults. ``arm_modes``: the arm's two modes (on the kinematic arm,
#: 0.08 rad of shoulder yaw turned the landing by 0.06-0.16 rad, 0.06 of elbow amplitude moved it
#: by ~0.1 m) plus weight noise of 0.005.
EXPLORATION_OPTIONS = {
    "arm_modes": {"sigma": {"weights": 0.005, "goal_position": 0.0, "goal_orientation": 0.0},
                  "modes": {"shoulder_yaw": 0.08, "elbow_amplitude": 0.06}},
}
#: The option the pybullet throwing experiment explores with unless told otherwise (None: the defaults).
DEFAULT_OPTION = None
#: The numpy stand-in has no arm, no limits and moves less per unit noise.
SYNTHETIC_EXPLORATION = ExplorationConfig(sigma={"weights": 0.1, "goal_position": 0.01, "goal_orientation": 0.02})

#: Default target box relative to the start throw's landing: distance and angle offsets (metres, radians).
DISTANCE_OFFSETS_M = (-0.15, 0.35)
ANGLE_OFFSETS_RAD = (-0.35, 0.35)
#: Half-step of the central differences of :func:`arm_modes` (radians / fraction of the flexion).
ARM_MODE_STEP = 0.05


def throw_layout(tau_s: float, n_basis: int = N_BASIS) -> dict[str, Any]:
    """The ``Movement.layout`` of a throw vector (the same as ``kinpractice record throwing`` writes)."""
    return {"kind": "cartesian_dmp", "n_basis": int(n_basis), "tau": float(tau_s), "frame": "spoon"}


def _dmp(theta, layout):
    from kinpractice.primitives import CartesianDMP

    if layout.get("kind") != "cartesian_dmp" or layout.get("tau") is None:
        raise ValueError(f"a throw needs a Cartesian DMP layout with a tau, got {layout}")
    n = int(layout.get("n_basis", N_BASIS))
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (6 * n + 14,):
        raise ValueError(f"a throw vector with {n} basis functions has {6 * n + 14} values, got shape {theta.shape}")
    return CartesianDMP.from_vector(theta, float(layout["tau"]), n_basis=n)


def floor_xy(queries) -> np.ndarray:
    """Floor positions (n, 2), metres, of (distance m, angle rad) queries."""
    q = np.asarray(queries, dtype=float).reshape(-1, 2)
    return np.stack([q[:, 0] * np.cos(q[:, 1]), q[:, 0] * np.sin(q[:, 1])], axis=1)


def _landing(meas: dict) -> np.ndarray | None:
    x, y = meas.get("landing_x"), meas.get("landing_y")
    return None if x is None or y is None else np.array([float(x), float(y)])


def start_throw(task, kb, seed: int = 0) -> StartMovement:
    """The demonstrated throw in ``kb``; demonstrated, replayed once and stored if absent.

    The first movement of source ``demonstration`` of ``task.name`` is used
    (e.g. one written by ``kinpractice record throwing``). A new demonstration
    is replayed at the query-space centre; its query is where that ball landed.
    """
    from kinpractice.knowledge import Movement

    demos = kb.movements(task.name, "demonstration", with_trajectory=False)
    if demos:
        mv = demos[0]
        tau = mv.layout.get("tau")
        n = int(mv.layout.get("n_basis", N_BASIS))
        if mv.parameters.shape != (6 * n + 14,) or tau is None:
            raise ValueError(f"demonstration {mv.id} in {kb.path} is not a Cartesian DMP throw vector with a tau "
                             f"(layout {mv.layout})")
        return StartMovement(mv.parameters.copy(), throw_layout(float(tau), n), _landing(mv.measurements))
    demo = task.demonstrate(seed=seed)
    theta, tau = demo.dmp.to_vector(), float(demo.dmp.tau)
    query = task.query_space.denormalize(np.full(task.query_space.dim, 0.5))
    outcome = task.execute(demo.dmp, query, seed=seed)
    if outcome.failed:
        raise ValueError(f"the demonstrated throw failed on replay: {outcome.failure}")
    landed = _landing(outcome.measurements)
    mv = Movement.from_outcome(task.name, [np.hypot(*landed), np.arctan2(landed[1], landed[0])], theta,
                               throw_layout(tau), outcome, source="demonstration", seed=seed,
                               extra={"landing_x": float(landed[0]), "landing_y": float(landed[1])})
    mv.trajectory = {}
    kb.add(mv)
    return StartMovement(theta, throw_layout(tau), landed)


def throw_blocks(theta0, layout) -> list[VectorBlock]:
    """Blocks of the throw vector: the weights of each CDMP dimension (scale: its largest |weight|,
    floored at 1 % of the largest over all dimensions), start and goal position (m), start and
    goal quaternion (scale 1/2: a rotation by a small angle a changes the components by about a/2)."""
    from kinpractice.primitives import cartesian_vector_layout

    n = int(layout.get("n_basis", N_BASIS))
    lay = cartesian_vector_layout(n)
    theta0 = np.asarray(theta0, dtype=float)
    w = np.abs(theta0[lay["weights"]].reshape(6, n)).max(axis=1)
    w = np.maximum(w, 0.01 * w.max())
    start = lay["weights"].start
    names = ("x", "y", "z", "u1", "u2", "u3")
    blocks = [VectorBlock(f"weights_{names[d]}", "weights", slice(start + d * n, start + (d + 1) * n), float(w[d]),
                          correlated=True) for d in range(6)]
    return blocks + [VectorBlock("start_position", "start_position", lay["p0"], 1.0),
                     VectorBlock("start_orientation", "start_orientation", lay["q0"], 0.5),
                     VectorBlock("goal_position", "goal_position", lay["goal_p"], 1.0),
                     VectorBlock("goal_orientation", "goal_orientation", lay["goal_o"], 0.5)]


def arm_modes(task, theta0, tau_s: float) -> dict[str, np.ndarray]:
    """Directions (164,) of the throw vector per unit of the arm modes ``shoulder_yaw`` and ``elbow_amplitude``.

    The start throw ``theta0`` is planned into its joint path q(t) (the task's own
    IK and spline, :func:`~kinpractice.tasks.throwing.arm_path.plan_joint_path`);
    a changed joint path q_s(t) is mapped back by forward kinematics and a CDMP
    fit F (25 basis functions), and the mode is the central difference

        d = (F(q_{+h}) - F(q_{-h})) / (2 h),  h = ``ARM_MODE_STEP``,

    with ``shoulder_yaw``: q_s = q + s e_1 (arm_left_1_joint, whose axis is the
    torso's vertical: the throw turns about it, s radians), and ``elbow_amplitude``:
    q_s4(t) = q_4(0) + (1 + s)(q_4(t) - q_4(0)) (the elbow's flexion scaled). The
    differences cancel the fit's own error (a refit of q itself lands 5 cm from
    ``theta0``). Raises ValueError for a task without an arm or a start throw the
    arm cannot execute.
    """
    from kinpractice.primitives import CartesianDMP
    from kinpractice.primitives.quaternion import quaternion_continuous

    if getattr(task, "name", None) != "throwing":
        raise ValueError(f"arm modes need the pybullet arm task 'throwing', not {getattr(task, 'name', task)!r}; "
                         "explore without the arm_modes option")
    from kinpractice.sim.kinematics import fk_batch
    from kinpractice.tasks.throwing.arm_path import default_spoon_chain, plan_joint_path
    from kinpractice.tasks.throwing.task import DEMO_Q_START

    dmp = CartesianDMP.from_vector(np.asarray(theta0, dtype=float), tau_s, n_basis=N_BASIS)
    traj = dmp.rollout(dt=task.scene.timestep_s)
    t = np.asarray(traj.t)
    chain = default_spoon_chain()
    path = plan_joint_path(chain, t, np.asarray(traj.positions), np.asarray(traj.quaternions), DEMO_Q_START,
                           ik_rate_hz=task.ik_rate_hz, velocity_margin=task.velocity_margin)
    if path.failure is not None or path.q is None:
        raise ValueError(f"the start throw cannot be executed by the arm ({path.failure}); no arm modes")
    q = path.q

    def fit(qs):
        pos, quat = fk_batch(chain, qs)
        return CartesianDMP.fit(t, pos, quaternion_continuous(quat), n_basis=N_BASIS).to_vector()

    def yaw(s):
        out = q.copy()
        out[:, 0] += s
        return out

    def elbow(s):
        out = q.copy()
        out[:, 3] = q[0, 3] + (1.0 + s) * (q[:, 3] - q[0, 3])
        return out

    h = ARM_MODE_STEP
    return {name: (fit(change(h)) - fit(change(-h))) / (2.0 * h)
            for name, change in (("shoulder_yaw", yaw), ("elbow_amplitude", elbow))}


def signed_proposal(points: np.ndarray, grades: list) -> np.ndarray | None:
    """Next point suggested by the signed grades of past throws, or None.

    1. Both a too-short and a too-long throw seen: the regula-falsi point between
       the best of each (:func:`~kinpractice.tasks.throwing.rewards.bracketing_proposal`;
       Nemec, Vuga and Ude 2013, ref. [9] of the autoencoder paper).
    2. Otherwise, two throws missing on the same side with different grades: the
       secant step beyond the better one, x* = x_b + (x_b - x_w) |d_b| / (|d_w| - |d_b|),
       d the downrange errors estimated from the grades
       (:func:`~kinpractice.tasks.throwing.rewards.signed_error_estimate`), i.e. the
       point where the line through both would land on the target.
    """
    from kinpractice.tasks.throwing.rewards import bracketing_proposal, signed_error_estimate

    points = np.asarray(points, dtype=float)
    prop = bracketing_proposal(points, grades)
    if prop is not None:
        return prop
    for side in (-1, 1):
        idx = [i for i, g in enumerate(grades) if g.downrange_direction == side]
        if len(idx) < 2:
            continue
        # best and worst grade on this side; the later throw on ties
        best = max(idx, key=lambda i: (grades[i].grade, i))
        worse = [i for i in idx if grades[i].grade < grades[best].grade]
        if not worse:
            continue
        w = max(worse, key=lambda i: (grades[i].grade, i))
        d_b = abs(signed_error_estimate(grades[best])[0])
        d_w = abs(signed_error_estimate(grades[w])[0])
        if d_w > d_b:
            return points[best] + (points[best] - points[w]) * d_b / (d_w - d_b)
    return None


def _signed_grade(meas):
    from kinpractice.tasks.throwing.rewards import SignedGrade

    if meas is None or meas.get("grade") is None:
        return None
    return SignedGrade(int(meas["grade"]), int(meas.get("downrange_direction", 0)),
                       int(meas.get("lateral_direction", 0)))


def signed_feedback_proposal(points, feedback) -> np.ndarray | None:
    """The proposal hook of the signed reward: :func:`signed_proposal` over the throws that were graded.

    ``feedback`` holds each throw's measurements (None for a failed throw).
    """
    grades = [_signed_grade(f) for f in feedback]
    idx = [i for i, g in enumerate(grades) if g is not None]
    if not idx:
        return None
    return signed_proposal(np.asarray(points, dtype=float)[idx], [grades[i] for i in idx])


def throw_target_box(setup: LatentSetup, start: StartMovement | None) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` (distance m, angle rad): the start throw's landing distance + ``DISTANCE_OFFSETS_M``
    (angle + ``ANGLE_OFFSETS_RAD``) cut to the query space, or the whole query space without a landing."""
    qs = setup.task.query_space
    qlo, qhi = np.asarray(qs.low, dtype=float), np.asarray(qs.high, dtype=float)
    if start is None or start.outcome_point is None:
        return qlo, qhi
    landing = start.outcome_point
    centre = np.array([np.hypot(*landing), np.arctan2(landing[1], landing[0])])
    lo = np.clip(centre + [DISTANCE_OFFSETS_M[0], ANGLE_OFFSETS_RAD[0]], qlo, qhi)
    hi = np.clip(centre + [DISTANCE_OFFSETS_M[1], ANGLE_OFFSETS_RAD[1]], qlo, qhi)
    return lo, hi


def _trajectory(layout):
    from kinpractice.latent.study import cartesian_dmp_rollout

    return cartesian_dmp_rollout(float(layout["tau"]), dt=0.01, n_basis=int(layout.get("n_basis", N_BASIS)))


def _rewards(task) -> dict[str, RewardSystem]:
    return {
        "exact": RewardSystem("exact", RewardedTask(task, "exact"), None, "exp(-landing error / 0.5 m)"),
        "unsigned": RewardSystem("unsigned", RewardedTask(task, "unsigned"), None, "grade of the miss / 4"),
        "signed": RewardSystem("signed", RewardedTask(task, "signed"), signed_feedback_proposal,
                               "grade / 4 and the miss's direction (bracketing proposal)"),
    }


def _setup(task, exploration: ExplorationConfig, options: dict, default_option, mode_directions,
           learning_defaults: dict) -> LatentSetup:
    return LatentSetup(
        task=task,
        to_vector=lambda movement: movement.to_vector(),
        from_vector=_dmp,
        start=lambda kb, query=None, seed=0: start_throw(task, kb, seed=seed),
        rewards=_rewards(task),
        blocks=throw_blocks,
        trajectory=_trajectory,
        exploration_defaults=exploration,
        exploration_options=options,
        default_exploration_option=default_option,
        mode_directions=mode_directions,
        error=lambda m: m.get("error_m"),
        error_name="landing error",
        error_unit="m",
        target_point=floor_xy,
        point_unit="m",
        outcome_point=_landing,
        target_box=throw_target_box,
        learning_defaults=learning_defaults,
        description="the autoencoder paper's eq. 11 throw vector: 6 x 25 CDMP weights, p0, q0, g_p, g_o",
    )


def throwing_latent_setup(task=None) -> LatentSetup:
    """The :class:`LatentSetup` of the pybullet :class:`~kinpractice.tasks.throwing.ThrowingTask`."""
    if task is None:
        from kinpractice.tasks.throwing.task import ThrowingTask

        task = ThrowingTask()

    def modes(theta0, layout):
        return arm_modes(task, theta0, float(layout["tau"]))

    return _setup(task, EXPLORATION_DEFAULTS, EXPLORATION_OPTIONS, DEFAULT_OPTION, modes,
                  {"max_reach": 0.05, "min_separation": 0.05, "min_start_error": 0.2})


def synthetic_latent_setup(task=None) -> LatentSetup:
    """The :class:`LatentSetup` of the numpy stand-in; it has no arm whose reach could leave part
    of the box unreachable, so its test targets are not checked against the collected landings."""
    if task is None:
        from kinpractice.tasks.throwing.synthetic import SyntheticThrowingTask

        task = SyntheticThrowingTask()
    return _setup(task, SYNTHETIC_EXPLORATION, {}, None, None,
                  {"max_reach": None, "min_separation": 0.05, "min_start_error": 0.2})
