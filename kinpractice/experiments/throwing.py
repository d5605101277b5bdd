"""Seed B's throwing experiment: the roll-out database, the autoencoder study and the latent model.

Pieces (the learning comparison of Figs. 4-5 is in
:mod:`~kinpractice.experiments.throwing_learning`, the whole experiment in
:mod:`~kinpractice.experiments.throwing_pipeline`):

- :func:`make_task` -- the pybullet :class:`~kinpractice.tasks.throwing.ThrowingTask`
  or the numpy :class:`~kinpractice.experiments.throwing_synthetic.SyntheticThrowingTask`;
- :func:`start_throw` -- the demonstrated throw every learner starts from,
  stored once in the database (source ``demonstration``);
- :func:`collect_rollouts` -- seed B section 4: "we applied RL to learn throwing
  at the desired spot ... we recorded all the roll-outs and used them to make
  our database". PoWER in the 164-D CDMP parameter space learns to hit targets
  drawn from a box of the floor, ``iterations_per_target`` rollouts each, all
  starting from the demonstrated throw; **every** rollout is stored. Rollout k
  of a target executes ``theta_k = mean + decay^k M eps`` (eps ~ N(0, I), the
  first at the demonstration itself) and PoWER's mean is the reward-weighted
  average of its ``n_best`` best rollouts so far (Kober & Peters 2011);
- :class:`ExplorationConfig`, :func:`exploration_noise` -- M: the exploration of
  CDMP-space PoWER: generic noise smooth over neighbouring basis functions
  (:func:`exploration_matrix`) plus two arm modes (:func:`arm_modes`);

What the database holds, and how it differs from seed B. Seed B records all
roll-outs of its CDMP-space learning and trains the autoencoder on them; so do
we (no weighting, no selection by reward or iteration). Seed B does not say how
its CDMP-space PoWER explores. Here it explores mostly along two arm modes
(shoulder yaw, elbow amplitude) with little generic weight noise, because the
generic noise of the earlier default made 65 % of the throws fail and left a
database in which PCA's first 4 components held 27 % of the variance, dominated
by exploration noise; with the arm modes, 0.7 % of the 900 collected throws
fail, 41 of 48 targets are hit, and the first 2 principal components hold 84 %
(seed 0). The price: the structure the autoencoder finds is largely the
structure this exploration put into the database.
- :func:`study_autoencoder` -- Fig. 3 through :func:`kinpractice.latent.study.reconstruction_study`;
- :func:`train_latent_model` / :func:`load_latent_model`.

Determinism and resumption of the collection. The schedule of rollouts is
fixed by the configuration alone: targets are grouped into blocks of
``batch_targets``; inside a block the targets advance in lockstep, one
iteration per round (the rollouts of a round run in parallel). Rollout ``i``
of the schedule is (block ``i // (B K)``, iteration ``(i mod B K) // B``,
target ``B block + i mod B``) for B targets per block and K iterations.
Target ``j`` is drawn from ``rollout_seed(seed, 1, j)``; its PoWER learner
draws its exploration noise from one generator seeded ``rollout_seed(seed, 2, j)``
and the rollout's task seed is ``rollout_seed(seed, 3, j, k)``. A learner's
state is a function of its target's earlier rollouts only, so on a rerun it is
rebuilt once from the database by replaying them in order (each replayed
sample is checked against the stored one). Each rollout is committed
together with the count of rollouts done (``KnowledgeBase.add(..., state=)``),
so a database interrupted at any point holds a prefix of the schedule and a
rerun continues it; collecting N rollouts in several runs gives the same
database as collecting them at once.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = [
    "CollectConfig", "ExplorationConfig", "DEFAULT_EXPLORATION", "arm_modes", "exploration_noise", "TASKS",
    "make_task", "start_throw", "exploration_sigma", "exploration_matrix", "collect_rollouts", "collected_throws",
    "collected_landings", "collection_convergence", "collect_targets", "target_box", "start_landing",
    "study_autoencoder", "study_findings", "train_latent_model", "load_latent_model", "throw_layout", "REPRODUCTION",
]

#: Task choices of the throwing commands: the pybullet task and the numpy stand-in.
TASKS = ("throwing", "synthetic")
#: Length of seed B's throw vector (eq. 11): 6 x 25 weights + start pose (7) + goal pose (7).
VECTOR_SIZE = 164
N_BASIS = 25
#: Name of the collection's entry in the database's state table and ``extra["experiment"]`` of its rollouts.
COLLECT_STATE = "throw_collect"


def make_task(name: str = "throwing"):
    """The task of ``name``: ``"throwing"`` (pybullet, Talos arm, elastic spoon) or ``"synthetic"`` (numpy)."""
    if name == "throwing":
        from kinpractice.tasks.throwing import ThrowingTask

        return ThrowingTask()
    if name == "synthetic":
        from kinpractice.experiments.throwing_synthetic import SyntheticThrowingTask

        return SyntheticThrowingTask()
    raise ValueError(f"unknown throwing task {name!r}; expected one of {', '.join(TASKS)}")


def throw_layout(tau_s: float) -> dict[str, Any]:
    """The ``Movement.layout`` of a throw vector (the same as ``kinpractice record throwing`` writes)."""
    return {"kind": "cartesian_dmp", "n_basis": N_BASIS, "tau": float(tau_s), "frame": "spoon"}


def _check_positive_int(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class ExplorationConfig:
    """How PoWER explores the 164-D CDMP space (shared by the collection and the comparison).

    The exploration noise of a throw is ``M eps``, eps ~ N(0, I), with the columns
    of M (:func:`exploration_noise`) made of

    - generic parameter noise (:func:`exploration_matrix`): the forcing weights
      (``sigma_weights``, correlated over ``smoothness`` basis functions) and the
      goal pose (``sigma_goal_m``, ``sigma_goal_rad``), the exploration of seed B;
    - two *arm modes* (:func:`arm_modes`): directions of the 164-vector along
      which the arm's own throw changes its direction (``shoulder_yaw``: the
      whole joint path turned about the vertical shoulder axis, radians) and its
      length (``elbow_amplitude``: the elbow's flexion scaled by 1 + s). They are
      CDMP parameter directions (learning stays in the 164-D space), found once
      by fitting CDMPs to the start throw's joint path changed in these two ways.

    Why the arm modes (measured on the pybullet task, 60 samples each around the
    demonstration, ``python``-probed with :func:`exploration_matrix`): the
    demonstration already drives the wrist (arm_left_7_joint) at 82 % of its
    1.76 rad/s limit and its start pose lies 2 cm from the edge of the IK's reach.
    Generic noise of 0.03 / 1 cm / 0.02 rad (the earlier default) fails 39 of 60
    throws (32 wrist velocity limit, 7 IK) and the throws that land scatter their
    direction by 1.06 rad (s.d.); weight noise of 0.03 alone fails 30 of 60; at
    0.01 only 1 of 60 fails but the landings spread 3 cm, too little to reach
    targets 0.2 m away. Along the arm modes (the defaults below) 0 of 200 throws
    failed and PoWER hit 10 of 10 targets of the default box within 20 throws; in
    the full collection (seed 0, 900 throws) 6 failed and 41 of 48 targets were hit.

    Attributes
    ----------
    sigma_weights : float
        Standard deviation of the forcing weights of each CDMP dimension, as a
        fraction of that dimension's largest |weight| in the start throw (floored
        at 1 % of the largest over all dimensions).
    sigma_goal_m : float
        Goal position, metres per axis.
    sigma_goal_rad : float
        Goal orientation, radians (half of it on each quaternion component).
    smoothness : float
        Correlation length of the weight noise, basis functions.
    sigma_shoulder_yaw_rad : float
        Arm mode ``shoulder_yaw``, radians (0: not explored).
    sigma_elbow_amplitude : float
        Arm mode ``elbow_amplitude``, fraction of the flexion (0: not explored).
    decay : float
        Exploration of iteration k is scaled by ``decay ** k`` (in (0, 1]), so PoWER settles.
    n_best : int
        Rollouts PoWER keeps for its update. Kober's code keeps 10; with a
        smooth reward (exact: exp(-e / 0.5 m)) the 10 best of a few throws weigh
        almost equally and the mean barely moves. On the synthetic task, 40 throws
        to 4 targets: 3 best, decay 0.97 -> mean final error 0.036 m; 10 best -> 0.128 m.
    """

    sigma_weights: float = 0.1
    sigma_goal_m: float = 0.01
    sigma_goal_rad: float = 0.02
    smoothness: float = 3.0
    sigma_shoulder_yaw_rad: float = 0.0
    sigma_elbow_amplitude: float = 0.0
    decay: float = 0.97
    n_best: int = 3

    @classmethod
    def for_task(cls, task_name: str, **overrides) -> "ExplorationConfig":
        """The defaults of ``task_name`` (:data:`DEFAULT_EXPLORATION`), with ``overrides`` (None values ignored)."""
        base = dict(DEFAULT_EXPLORATION.get(task_name, {}))
        base.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**base)

    @property
    def uses_arm_modes(self) -> bool:
        return self.sigma_shoulder_yaw_rad > 0 or self.sigma_elbow_amplitude > 0

    def validate(self) -> "ExplorationConfig":
        _check_positive_int(self.n_best, "n_best")
        if not (0.0 < self.decay <= 1.0):
            raise ValueError(f"decay must lie in (0, 1], got {self.decay!r}")
        for name in ("sigma_weights", "sigma_goal_m", "sigma_goal_rad", "smoothness", "sigma_shoulder_yaw_rad",
                     "sigma_elbow_amplitude"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        return self


#: Exploration per task. The pybullet throw (arm in the physics): generic Gaussian noise on
#: all six dimensions' weights (0.01 of each one's largest) and the goal pose (1 mm, 2 mrad):
#: 1.3 % of the throws fail and the landing moves by 0.43 m on average
#: (scenarios/throw_exploration_room.py, 3 x 100 throws). The hand-designed arm modes stay
#: available as the named option ``"throwing_arm_modes"``; see :class:`ExplorationConfig`.
#: The numpy stand-in has no arm, no limits and moves less per unit noise.
DEFAULT_EXPLORATION = {
    "throwing": {"sigma_weights": 0.01, "sigma_goal_m": 0.001, "sigma_goal_rad": 0.002},
    "throwing_arm_modes": {"sigma_weights": 0.005, "sigma_goal_m": 0.0, "sigma_goal_rad": 0.0,
                           "sigma_shoulder_yaw_rad": 0.08, "sigma_elbow_amplitude": 0.06},
    "throwing_synthetic": {"sigma_weights": 0.1},
    "synthetic": {"sigma_weights": 0.1},
}


@dataclass(frozen=True)
class CollectConfig:
    """Settings of the roll-out collection (stored in the database; a rerun must use the same).

    Attributes
    ----------
    seed : int
        Run seed of targets, exploration noise and rollout seeds.
    iterations_per_target : int
        PoWER rollouts per target, the first at the demonstrated throw.
    batch_targets : int
        Targets learned in lockstep; their rollouts of one iteration run in parallel.
    exploration : ExplorationConfig
        PoWER's exploration and update settings.
    distance_m, angle_rad : (float, float) or None
        Box of the targets (inside the task's query space): distance in metres,
        angle in radians; None: around where the start throw lands
        (:func:`target_box`).
    reward : str
        Reward system PoWER learns with while collecting (``exact``).
    """

    seed: int = 0
    iterations_per_target: int = 20
    batch_targets: int = 8
    exploration: ExplorationConfig = ExplorationConfig()
    distance_m: tuple[float, float] | None = None
    angle_rad: tuple[float, float] | None = None
    reward: str = "exact"

    @classmethod
    def for_task(cls, task_name: str, exploration: ExplorationConfig | None = None, **overrides) -> "CollectConfig":
        """The defaults, with the exploration of ``task_name`` (:data:`DEFAULT_EXPLORATION`) unless given."""
        return cls(exploration=exploration or ExplorationConfig.for_task(task_name), **overrides)

    def validate(self, task) -> "CollectConfig":
        """Raise ValueError naming the first bad setting (checked against ``task``'s query space)."""
        from kinpractice.tasks.throwing.rewards import check_reward_system

        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        _check_positive_int(self.iterations_per_target, "iterations per target")
        _check_positive_int(self.batch_targets, "batch of targets")
        if not isinstance(self.exploration, ExplorationConfig):
            raise ValueError(f"exploration must be an ExplorationConfig, got {type(self.exploration).__name__}")
        self.exploration.validate()
        check_reward_system(self.reward)
        check_box(task, self.distance_m, self.angle_rad)
        return self

    def to_json(self) -> dict[str, Any]:
        return config_json(self)


def config_json(config) -> dict[str, Any]:
    """A collection or learning config as JSON: its fields, the target box as plain float lists (or None)."""
    d = asdict(config)
    for k in ("distance_m", "angle_rad"):
        d[k] = None if d[k] is None else [float(v) for v in d[k]]
    return d


#: Default target box relative to the start throw's landing: distance and angle offsets (metres, radians).
DISTANCE_OFFSETS_M = (-0.15, 0.35)
ANGLE_OFFSETS_RAD = (-0.35, 0.35)


def check_box(task, distance_m, angle_rad) -> None:
    """ValueError unless each given range is finite, low < high and inside ``task``'s query space."""
    low, high = np.asarray(task.query_space.low), np.asarray(task.query_space.high)
    for i, (name, unit, box) in enumerate((("distance", "m", distance_m), ("angle", "rad", angle_rad))):
        if box is None:
            continue
        try:
            lo, hi = (float(b) for b in box)
        except (TypeError, ValueError):
            raise ValueError(f"target {name} range must be two numbers (low, high) in {unit}, got {box!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"target {name} range must be two finite numbers low < high, got {box}")
        if lo < low[i] - 1e-12 or hi > high[i] + 1e-12:
            raise ValueError(f"target {name} range [{lo:g}, {hi:g}] {unit} leaves the task's query space "
                             f"[{low[i]:g}, {high[i]:g}] {unit}")


def target_box(task, distance_m, angle_rad, landing_xy=None) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of the target box as (distance m, angle rad).

    A range given is used as it is; a range that is None is the start throw's
    landing distance + ``DISTANCE_OFFSETS_M`` (angle + ``ANGLE_OFFSETS_RAD``) cut
    to the query space, or the whole query-space range without ``landing_xy``.
    """
    check_box(task, distance_m, angle_rad)
    qlo, qhi = np.asarray(task.query_space.low, dtype=float), np.asarray(task.query_space.high, dtype=float)
    lo, hi = qlo.copy(), qhi.copy()
    if landing_xy is not None:
        centre = np.array([np.hypot(*landing_xy), np.arctan2(landing_xy[1], landing_xy[0])])
        lo = np.clip(centre + [DISTANCE_OFFSETS_M[0], ANGLE_OFFSETS_RAD[0]], qlo, qhi)
        hi = np.clip(centre + [DISTANCE_OFFSETS_M[1], ANGLE_OFFSETS_RAD[1]], qlo, qhi)
    for i, box in enumerate((distance_m, angle_rad)):
        if box is not None:
            lo[i], hi[i] = float(box[0]), float(box[1])
    if np.any(hi - lo <= 1e-6 * (qhi - qlo)):
        raise ValueError(f"the target box {lo.tolist()} / {hi.tolist()} (distance m, angle rad) is empty; the start "
                         "throw lands outside the query space: give the ranges explicitly")
    return lo, hi


# ---------------------------------------------------------------------------- start throw
def start_throw(task, kb, seed: int = 0) -> tuple[np.ndarray, float]:
    """``(theta (164,), tau seconds)`` of the demonstrated throw in ``kb``; demonstrate and store it if absent.

    The first movement of source ``demonstration`` of ``task.name`` is used
    (e.g. one written by ``kinpractice record throwing``). A new demonstration
    is replayed once; its query is where that ball landed.
    """
    demos = kb.movements(task.name, "demonstration", with_trajectory=False)
    if demos:
        mv = demos[0]
        tau = mv.layout.get("tau")
        if mv.parameters.shape != (VECTOR_SIZE,) or tau is None:
            raise ValueError(f"demonstration {mv.id} in {kb.path} is not a {VECTOR_SIZE}-parameter Cartesian DMP "
                             f"throw with a tau (layout {mv.layout})")
        return mv.parameters.copy(), float(tau)
    from kinpractice.knowledge import Movement

    demo = task.demonstrate(seed=seed)
    theta, tau = demo.dmp.to_vector(), float(demo.dmp.tau)
    query = task.query_space.denormalize(np.full(task.query_space.dim, 0.5))
    outcome = task.execute(demo.dmp, query, seed=seed)
    if outcome.failed:
        raise ValueError(f"the demonstrated throw failed on replay: {outcome.failure}")
    landed = np.array([outcome.measurements["landing_x"], outcome.measurements["landing_y"]])
    mv = Movement.from_outcome(task.name, [np.hypot(*landed), np.arctan2(landed[1], landed[0])], theta,
                               throw_layout(tau), outcome, source="demonstration", seed=seed,
                               extra={"landing_x": float(landed[0]), "landing_y": float(landed[1])})
    mv.trajectory = {}
    kb.add(mv)
    return theta, tau


def exploration_sigma(theta0, sigma_weights: float, sigma_goal_m: float, sigma_goal_rad: float) -> np.ndarray:
    """Per-parameter exploration standard deviation (164,) of PoWER in CDMP space.

    Weights of CDMP dimension d: ``sigma_weights * max(max_k |w_dk|, 0.01 max_d' max_k |w_d'k|)``
    (units of the forcing term); start pose: 0 (the arm starts at rest where it
    stands); goal position: ``sigma_goal_m``; goal quaternion components:
    ``sigma_goal_rad / 2`` (a rotation by a small angle a changes them by about a/2).
    """
    from kinpractice.primitives import cartesian_vector_layout

    theta0 = np.asarray(theta0, dtype=float)
    if theta0.shape != (VECTOR_SIZE,):
        raise ValueError(f"start throw must have {VECTOR_SIZE} parameters, got shape {theta0.shape}")
    lay = cartesian_vector_layout(N_BASIS)
    w = np.abs(theta0[lay["weights"]].reshape(6, N_BASIS)).max(axis=1)
    w = np.maximum(w, 0.01 * w.max())
    sigma = np.zeros(VECTOR_SIZE)
    sigma[lay["weights"]] = np.repeat(sigma_weights * w, N_BASIS)
    sigma[lay["goal_p"]] = sigma_goal_m
    sigma[lay["goal_o"]] = 0.5 * sigma_goal_rad
    return sigma


def exploration_matrix(theta0, sigma_weights: float, sigma_goal_m: float, sigma_goal_rad: float,
                       smoothness: float) -> np.ndarray:
    """M (164, 164) with exploration noise ``M eps``, eps ~ N(0, I): covariance ``M M^T``.

    The marginal standard deviations are :func:`exploration_sigma`. Within the
    25 weights of one CDMP dimension the noise is correlated,
    corr(k, k') = exp(-(k - k')^2 / (2 smoothness^2)) (``smoothness`` in basis
    functions; 0 = independent, plain PoWER). Independent noise on neighbouring
    weights makes the forcing term jerky and the arm exceed its joint velocity
    limits; correlated noise perturbs the throw smoothly (the exploration
    covariance of PoWER is a free choice, Kober & Peters 2011, section 3).
    """
    from kinpractice.primitives import cartesian_vector_layout

    if not (np.isfinite(smoothness) and smoothness >= 0):
        raise ValueError(f"smoothness must be a finite number of basis functions >= 0, got {smoothness!r}")
    sigma = exploration_sigma(theta0, sigma_weights, sigma_goal_m, sigma_goal_rad)
    M = np.diag(sigma)
    if smoothness > 0:
        k = np.arange(N_BASIS)
        corr = np.exp(-((k[:, None] - k[None, :]) ** 2) / (2.0 * smoothness**2)) + 1e-9 * np.eye(N_BASIS)
        chol = np.linalg.cholesky(corr)
        chol /= np.linalg.norm(chol, axis=1, keepdims=True)  # unit marginal variance per weight
        w = cartesian_vector_layout(N_BASIS)["weights"]
        for d in range(6):
            block = slice(w.start + d * N_BASIS, w.start + (d + 1) * N_BASIS)
            M[block, block] = sigma[block][:, None] * chol
    return M


#: Half-step of the central differences of :func:`arm_modes` (radians / fraction of the flexion).
ARM_MODE_STEP = 0.05


def arm_modes(task, theta0, tau_s: float) -> dict[str, np.ndarray]:
    """Directions (164,) of the throw vector per unit of the arm modes of :class:`ExplorationConfig`.

    The start throw ``theta0`` is planned into its joint path q(t) (the task's own
    IK and spline, :func:`~kinpractice.tasks.throwing.arm_path.plan_joint_path`);
    a changed joint path q_s(t) is mapped back by forward kinematics and a CDMP
    fit F (25 basis functions), and the mode is the central difference

        d = (F(q_{+h}) - F(q_{-h})) / (2 h),  h = ``ARM_MODE_STEP``,

    with ``shoulder_yaw``: q_s = q + s e_1 (arm_left_1_joint, whose axis is
    vertical: the throw turns about it, s radians), and ``elbow_amplitude``:
    q_s4(t) = q_4(0) + (1 + s)(q_4(t) - q_4(0)) (the elbow's flexion scaled). The
    differences cancel the fit's own error (a refit of q itself lands 5 cm from
    ``theta0``). Raises ValueError for a task without an arm or a start throw the
    arm cannot execute.
    """
    from kinpractice.primitives import CartesianDMP
    from kinpractice.primitives.quaternion import quaternion_continuous

    if getattr(task, "name", None) != "throwing":
        raise ValueError(f"arm modes need the pybullet arm task 'throwing', not {getattr(task, 'name', task)!r}; "
                         "set sigma_shoulder_yaw_rad = sigma_elbow_amplitude = 0")
    from kinpractice.tasks.throwing.arm_path import default_spoon_chain, fk_batch, plan_joint_path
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


def exploration_noise(task, theta0, tau_s: float, exploration: ExplorationConfig) -> np.ndarray:
    """M (164, m) of PoWER's exploration ``M eps`` in CDMP space (:class:`ExplorationConfig`).

    Columns: the 164 of :func:`exploration_matrix` (generic noise), then
    ``sigma_shoulder_yaw_rad d_yaw`` and ``sigma_elbow_amplitude d_elbow``
    (:func:`arm_modes`) when those are non-zero. Covariance ``M M^T``.
    """
    e = exploration.validate()
    M = exploration_matrix(theta0, e.sigma_weights, e.sigma_goal_m, e.sigma_goal_rad, e.smoothness)
    if not e.uses_arm_modes:
        return M
    modes = arm_modes(task, theta0, tau_s)
    cols = [e.sigma_shoulder_yaw_rad * modes["shoulder_yaw"], e.sigma_elbow_amplitude * modes["elbow_amplitude"]]
    return np.concatenate([M, np.stack(cols, axis=1)], axis=1)


# ---------------------------------------------------------------------------- collection
def collect_targets(task, config: CollectConfig, n_targets: int, landing_xy=None) -> np.ndarray:
    """Queries (n_targets, 2) of the collection's targets 0..n-1 (distance m, angle rad) in
    :func:`target_box` (``landing_xy``: where the start throw lands, metres)."""
    from kinpractice.learn.backends import rollout_seed

    lo, hi = target_box(task, config.distance_m, config.angle_rad, landing_xy)
    out = [lo + np.random.default_rng(rollout_seed(config.seed, 1, j)).uniform(size=2) * (hi - lo)
           for j in range(n_targets)]
    return np.array(out).reshape(n_targets, 2)


def _schedule(i: int, config: CollectConfig) -> tuple[int, int]:
    """(target index, iteration) of rollout ``i`` of the collection schedule (module docstring)."""
    B, K = config.batch_targets, config.iterations_per_target
    block, r = divmod(i, B * K)
    return block * B + r % B, r // B


@dataclass
class _RewardedTask:
    """A task whose ``execute(movement, query, seed)`` reports the reward of one system (picklable)."""

    task: Any
    reward: str

    def execute(self, movement, query, seed: int = 0):
        return self.task.execute(movement, query, seed=seed, reward=self.reward)


def _collected(kb, task_name: str) -> list:
    return [mv for mv in kb.movements(task_name, "rollout", with_trajectory=False)
            if mv.extra.get("experiment") == COLLECT_STATE]


def collect_rollouts(
    task,
    kb,
    n_rollouts: int,
    config: CollectConfig = CollectConfig(),
    backend=None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    keep_trajectories: bool = False,
) -> dict[str, Any]:
    """Grow the collection in ``kb`` to ``n_rollouts`` rollouts (see module docstring); resumable.

    Parameters
    ----------
    task : ThrowingTask or SyntheticThrowingTask
    kb : KnowledgeBase
        Opened for writing. Its state ``throw_collect`` holds the configuration
        and the count; a database collected with another configuration is refused.
    n_rollouts : int
        Total rollouts wanted in the database (not the number to add).
    backend : object with ``map_execute`` or None
        Where rollouts run (:func:`kinpractice.learn.make_backend`); None runs them in this process.
    progress : callable or None
        Called after each stored rollout with ``{"done", "total", "target", "iteration", "error_m", "hit"}``.
    keep_trajectories : bool
        Store the executed trajectories too (large); by default only parameters,
        target, reward and measurements (landing spot) are stored.

    Returns
    -------
    dict
        ``{"done", "added", "targets", "hits", "failures"}`` over the whole collection.
    """
    from kinpractice.knowledge import Movement
    from kinpractice.learn.backends import SerialBackend, rollout_seed
    from kinpractice.learn.power import PoWER
    from kinpractice.primitives import CartesianDMP

    n_rollouts = _check_positive_int(n_rollouts, "number of rollouts")
    config.validate(task)
    state = kb.get_state(COLLECT_STATE)
    if state is not None:
        if state.get("config") != config.to_json() or state.get("task") != task.name:
            raise ValueError(
                f"{kb.path} holds a collection of task {state.get('task')!r} made with other settings "
                f"({state.get('config')}); rerun with the same settings or use a new --db")
    theta0, tau = start_throw(task, kb, seed=config.seed)
    landing0 = start_landing(kb, task.name)
    explore = config.exploration
    noise = exploration_noise(task, theta0, tau, explore)
    done = 0 if state is None else int(state["done"])
    have = _collected(kb, task.name)
    if len(have) != done:
        raise ValueError(f"{kb.path} is inconsistent: its state counts {done} collected rollouts but it holds "
                         f"{len(have)}")
    if state is None:
        kb.set_state(COLLECT_STATE, {"task": task.name, "config": config.to_json(), "done": 0})

    def new_learner(j: int) -> PoWER:
        # One learner per target, owning the target's exploration noise; the scale after
        # k tells is decay^k, so iteration k explores with decay^k M eps.
        return PoWER(theta0, 1.0, n_best=explore.n_best, rng=np.random.default_rng(rollout_seed(config.seed, 2, j)),
                     decay=explore.decay, noise_matrix=noise)

    learners: dict[int, PoWER] = {}
    # Resumption: each target's learner is rebuilt once by replaying its stored rollouts in
    # order (ask, then tell what was executed), so its generator continues where it stopped.
    for mv in have:
        j = int(mv.extra["target_index"])
        power = learners.setdefault(j, new_learner(j))
        if power.n_told > 0 and not np.allclose(power.ask(), mv.parameters, rtol=1e-12, atol=1e-12):
            raise ValueError(f"{kb.path} is inconsistent: rollout {power.n_told} of target {j} is not the one its "
                             "configuration draws")
        power.tell(mv.parameters, float(mv.reward))
    backend = backend or SerialBackend()
    rewarded = _RewardedTask(task, config.reward)
    layout = throw_layout(tau)
    added = 0
    while done < n_rollouts:
        # One round: the remaining targets of this block at this iteration.
        j0, it = _schedule(done, config)
        round_idx = [done]
        while round_idx[-1] + 1 < n_rollouts and _schedule(round_idx[-1] + 1, config)[1] == it \
                and _schedule(round_idx[-1] + 1, config)[0] > j0:
            round_idx.append(round_idx[-1] + 1)
        targets = [_schedule(i, config)[0] for i in round_idx]
        queries = collect_targets(task, config, max(targets) + 1, landing0)
        jobs, thetas = [], []
        for j in targets:
            power = learners.setdefault(j, new_learner(j))
            if power.n_told != it:
                raise ValueError(f"{kb.path} is inconsistent: target {j} has {power.n_told} rollouts, expected {it}")
            theta = theta0.copy() if it == 0 else power.ask()
            thetas.append(theta)
            jobs.append((CartesianDMP.from_vector(theta, tau, n_basis=N_BASIS), queries[j],
                         rollout_seed(config.seed, 3, j, it)))
        outcomes = backend.map_execute(rewarded, jobs)
        for j, theta, (_, query, seed), outcome in zip(targets, thetas, jobs, outcomes):
            mv = Movement.from_outcome(
                task.name, query, theta, layout, outcome, source="rollout", seed=seed,
                extra={"experiment": COLLECT_STATE, "target_index": j, "iteration": it,
                       "reward_system": config.reward})
            if not keep_trajectories:
                mv.trajectory = {}
            done += 1
            kb.add(mv, state={COLLECT_STATE: {"task": task.name, "config": config.to_json(), "done": done}})
            added += 1
            learners[j].tell(theta, float(outcome.reward))
            if progress is not None:
                progress({"done": done, "total": n_rollouts, "target": j, "iteration": it,
                          "error_m": outcome.measurements.get("error_m"),
                          "hit": bool(outcome.measurements.get("hit", 0.0))})
    movements = _collected(kb, task.name)
    return {
        "done": done, "added": added, "targets": len({m.extra["target_index"] for m in movements}),
        "hits": int(sum(bool(m.measurements.get("hit")) for m in movements)),
        "failures": int(sum("failure" in m.extra for m in movements)),
    }


def collection_convergence(kb, task_name: str) -> dict[str, Any]:
    """How the collection's PoWER fared per target: did it learn to hit it?

    Returns ``{"targets": [{"target", "query", "rollouts", "hits", "first_hit", "hits_last_5",
    "start_error_m", "best_error_m", "last_error_m", "failures"}], "targets_with_hit",
    "targets_hit_in_last_5", "n_targets", "rollouts", "hits", "failures"}`` (errors in metres,
    None for a failed throw; ``first_hit`` 1-based).
    """
    by: dict[int, list] = {}
    for m in _collected(kb, task_name):
        by.setdefault(int(m.extra["target_index"]), []).append(m)
    rows = []
    for j, ms in sorted(by.items()):
        hits = [bool(m.measurements.get("hit")) for m in ms]
        errs = [m.measurements.get("error_m") for m in ms]
        ok = [e for e in errs if e is not None]
        rows.append({"target": j, "query": [float(v) for v in ms[0].query], "rollouts": len(ms), "hits": sum(hits),
                     "first_hit": hits.index(True) + 1 if any(hits) else None, "hits_last_5": sum(hits[-5:]),
                     "start_error_m": errs[0], "best_error_m": min(ok) if ok else None, "last_error_m": errs[-1],
                     "failures": sum("failure" in m.extra for m in ms)})
    return {"targets": rows, "n_targets": len(rows),
            "targets_with_hit": sum(r["first_hit"] is not None for r in rows),
            "targets_hit_in_last_5": sum(r["hits_last_5"] > 0 for r in rows),
            "rollouts": sum(r["rollouts"] for r in rows), "hits": sum(r["hits"] for r in rows),
            "failures": sum(r["failures"] for r in rows)}


def collected_landings(kb, task_name: str) -> np.ndarray:
    """Landing spots (n, 2), metres, of the collection in ``kb`` in schedule order (NaN where a throw failed)."""
    out = []
    for m in _collected(kb, task_name):
        x, y = m.measurements.get("landing_x"), m.measurements.get("landing_y")
        out.append([np.nan, np.nan] if x is None or y is None else [x, y])
    return np.array(out, dtype=float).reshape(-1, 2)


def start_landing(kb, task_name: str) -> np.ndarray | None:
    """Landing spot (x, y), metres, of the demonstrated throw in ``kb`` (None if not recorded)."""
    demos = kb.movements(task_name, "demonstration", with_trajectory=False)
    if not demos:
        return None
    m = demos[0].measurements
    if m.get("landing_x") is None or m.get("landing_y") is None:
        return None
    return np.array([m["landing_x"], m["landing_y"]])


def collected_throws(kb, task_name: str) -> tuple[np.ndarray, np.ndarray, float]:
    """``(thetas (n, 164), queries (n, 2), tau seconds)`` of the collection in ``kb``, in schedule order."""
    movements = _collected(kb, task_name)
    if not movements:
        raise ValueError(f"{kb.path} holds no collected {task_name!r} rollouts; run `kinpractice throw collect` first")
    taus = {m.layout.get("tau") for m in movements}
    if len(taus) != 1 or None in taus:
        raise ValueError(f"the collected rollouts in {kb.path} do not share one tau (found {sorted(map(str, taus))})")
    return (np.array([m.parameters for m in movements]), np.array([m.query for m in movements]),
            float(taus.pop()))


# ---------------------------------------------------------------------------- study and model
def study_findings(table: dict[str, Any], tolerance: float = 1.5) -> dict[str, Any]:
    """Where the reconstruction error of each model settles, read off the study table.

    For each model and error, with E(n, L) the table's error:

    - ``database_size``: the smallest n with median_L E(n, L) <= tolerance * median_L E(n_max, L);
    - ``latent_dim``: at the largest database, the smallest L with E(n_max, L) <= tolerance * min_L E(n_max, L).
    """
    out: dict[str, Any] = {"tolerance": tolerance}
    sizes, Ls = table["database_sizes"], table["latent_sizes"]
    for model in sorted({r["model"] for r in table["rows"]}):
        entry = {}
        for key in ("position_mse_m2", "orientation_mse_rad2"):
            grid = np.full((len(sizes), len(Ls)), np.nan)
            for r in table["rows"]:
                if r["model"] == model and r.get(key) is not None:
                    grid[sizes.index(r["database_size"]), Ls.index(r["latent_dim"])] = r[key]
            med = np.nanmedian(grid, axis=1) if np.isfinite(grid).any() else np.full(len(sizes), np.nan)
            last = grid[-1]
            settle_n = next((s for s, m in zip(sizes, med) if np.isfinite(m) and m <= tolerance * med[-1]), None)
            best = np.nanmin(last) if np.isfinite(last).any() else np.nan
            settle_L = next((L for L, e in zip(Ls, last) if np.isfinite(e) and e <= tolerance * best), None)
            entry[key] = {"database_size": settle_n, "latent_dim": settle_L,
                          "median_over_L_by_size": [None if not np.isfinite(m) else float(m) for m in med],
                          "largest_database_by_L": [None if not np.isfinite(e) else float(e) for e in last]}
        out[model] = entry
    return out


def _mean_throw_baseline(table: dict[str, Any], thetas: np.ndarray, tau_s: float, seed: int) -> list[dict]:
    """The L = 0 model: every held-out throw "reconstructed" as the mean of the training throws.

    Same split as :func:`~kinpractice.latent.study.reconstruction_study` (test = first
    ``n_test`` of ``default_rng(seed).permutation(n)``, training = the first
    ``database_size`` of the rest) and the same errors (m^2, rad^2). A model whose error
    is not below this keeps nothing of the throws but their mean.
    """
    from kinpractice.latent.study import cartesian_dmp_rollout
    from kinpractice.primitives.quaternion import qangle

    order = np.random.default_rng(seed).permutation(len(thetas))
    test, pool = thetas[order[: table["n_test"]]], thetas[order[table["n_test"]:]]
    rollout = cartesian_dmp_rollout(tau_s, dt=0.01, n_basis=N_BASIS)
    p, q = rollout.batch(test)
    out = []
    for size in table["database_sizes"]:
        pm, qm = rollout.batch(pool[:size].mean(axis=0, keepdims=True))
        out.append({"database_size": int(size),
                    "position_mse_m2": float(np.mean(np.sum((p - pm) ** 2, axis=-1))),
                    "orientation_mse_rad2": float(np.mean(qangle(q, np.broadcast_to(qm, q.shape)) ** 2))})
    return out


def study_autoencoder(
    thetas: np.ndarray,
    tau_s: float,
    out_dir,
    database_sizes=(25, 50, 100, 200, 400, 800),
    latent_sizes=tuple(range(2, 11)),
    n_test: int = 100,
    seed: int = 0,
    training: dict[str, Any] | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Seed B Fig. 3: run the reconstruction study, write ``study.json`` and the figures into ``out_dir``.

    Files: ``study.json`` (the table of
    :func:`~kinpractice.latent.study.reconstruction_study` plus ``findings``
    from :func:`study_findings`), ``autoencoder_position_mse.png``,
    ``autoencoder_orientation_mse.png``, ``pca_position_mse.png``,
    ``pca_orientation_mse.png`` (heat maps, database size x L) and
    ``ae_vs_pca.png`` (error against L at the largest database). Returns the table.
    """
    from kinpractice.latent.study import (cartesian_dmp_rollout, plot_ae_vs_pca, plot_study_heatmaps,
                                          reconstruction_study, save_table)

    out = Path(out_dir)
    table = reconstruction_study(thetas, cartesian_dmp_rollout(tau_s, dt=0.01, n_basis=N_BASIS),
                                 database_sizes=database_sizes, latent_sizes=latent_sizes, n_test=n_test,
                                 seed=seed, training=training, progress=progress)
    table["findings"] = study_findings(table)
    # How concentrated the database's variance is: if the first few principal axes of the
    # standardized throws hold little of it, the exploration noise dominates the database
    # and no L-dimensional code can keep what decides where a throw lands.
    from kinpractice.latent import PCABaseline

    k = int(min(10, thetas.shape[0], thetas.shape[1]))
    table["findings"]["pca_explained_variance_ratio_all_throws"] = \
        PCABaseline(latent_dim=k).fit(thetas).explained_variance_ratio_.tolist()
    table["findings"]["mean_throw_baseline"] = _mean_throw_baseline(table, thetas, tau_s, seed)
    table["tau_s"] = float(tau_s)
    out.mkdir(parents=True, exist_ok=True)
    figures = plot_study_heatmaps(table, out, "autoencoder") + plot_study_heatmaps(table, out, "pca")
    figures.append(plot_ae_vs_pca(table, out / "ae_vs_pca.png"))
    table["figures"] = [Path(f).name for f in figures]
    save_table(table, out / "study.json")
    return table


def train_latent_model(thetas: np.ndarray, latent_dim: int = 4, n_train: int = 200, seed: int = 0,
                       training: dict[str, Any] | None = None):
    """Seed B's comparison model: an autoencoder 164-100-50-L trained on the first ``n_train`` collected throws."""
    from kinpractice.latent import Autoencoder
    from kinpractice.latent.study import DEFAULT_TRAINING

    thetas = np.asarray(thetas, dtype=float)
    n_train = _check_positive_int(n_train, "training size")
    if thetas.ndim != 2 or thetas.shape[1] != VECTOR_SIZE:
        raise ValueError(f"training throws must be (n, {VECTOR_SIZE}), got shape {thetas.shape}")
    if len(thetas) < n_train:
        raise ValueError(f"the database holds {len(thetas)} collected throws, fewer than the {n_train} to train on; "
                         "collect more or pass a smaller training size")
    model = Autoencoder(latent_dim=latent_dim, input_dim=VECTOR_SIZE, seed=seed,
                        input_layout="seed B eq. 11 throw vector: 6 x 25 CDMP weights, p0, q0, g_p, g_o")
    model.fit(thetas[:n_train], **dict(DEFAULT_TRAINING if training is None else training))
    return model


def load_latent_model(path):
    """An autoencoder file for the 164-parameter throw; ValueError (one line) for a corrupt, foreign or misfit file."""
    from kinpractice.latent import Autoencoder

    return Autoencoder.load(path, expected_input_dim=VECTOR_SIZE)


def _reproduction():
    from kinpractice.experiments.reproduction import Reproduction

    def add_arguments(parser):
        from kinpractice.commands.throw import add_reproduce_arguments

        add_reproduce_arguments(parser)

    def run(args):
        from kinpractice.commands.throw import run_reproduce

        return run_reproduce(args)

    return Reproduction(
        name="throwing",
        help="seed B end to end: roll-out database, autoencoder study (Fig. 3), latent vs CDMP PoWER (Figs. 4-5)",
        add_arguments=add_arguments,
        run=run,
        description="Seed B end to end into --out: collect PoWER roll-outs into throws.db, study the autoencoder "
        "against database and latent size (with PCA), train the L=4 model on 200 throws, compare PoWER in latent "
        "and CDMP space for the exact, unsigned and signed rewards; writes summary.json and figures. Resumable: "
        "rerun the same command and the folder's database, model, study and finished cases are reused.",
    )


REPRODUCTION = _reproduction()
