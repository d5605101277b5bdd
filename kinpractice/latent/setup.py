"""What the autoencoder paper's pipeline needs from a task: :class:`LatentSetup`.

The pipeline (collect roll-outs by PoWER at many targets, study the autoencoder
over them, learn in its latent space against the parameter space) is the same
for every task; a task supplies

- its movement as a parameter vector and back (``to_vector``, ``from_vector``
  with the JSON ``layout`` stored beside the vector; any size);
- the start movement at a target query (``start``: for throwing the one
  demonstrated throw, for pouring the generalization of the database at that query);
- reward systems by name (:class:`RewardSystem`; a task without its own has
  ``"exact"``, the task's reward), each with an optional proposal hook;
- how PoWER explores the vector: :meth:`LatentSetup.blocks` lists the vector's
  blocks with their scales, :class:`ExplorationConfig` gives a standard deviation
  per block kind (a generic Gaussian over the whole vector), and named options
  (``exploration_options``) may add task-specific directions (``modes``);
- the trajectory a vector stands for, for the reconstruction study (``trajectory``);
- success and error of a roll-out, and where targets and outcomes lie
  (``target_point``, ``outcome_point``) so test targets can be placed away from
  the training targets.

Nothing here imports a simulator or a task; builders live in
``kinpractice/tasks/<task>/latent.py``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable, Mapping

import numpy as np

__all__ = ["VectorBlock", "ExplorationConfig", "RewardSystem", "StartMovement", "LatentSetup", "exploration_matrix",
           "task_reward_system", "RewardedTask"]

#: Block kinds of a movement vector and the unit of their exploration standard deviation.
BLOCK_KINDS = {
    "weights": "fraction of the block's scale (its DoF's largest |weight|)",
    "start_position": "m",
    "start_orientation": "rad",
    "goal_position": "m",
    "goal_orientation": "rad",
    "goal_joints": "rad",
    "duration": "s",
}


@dataclass(frozen=True)
class VectorBlock:
    """A contiguous block of a movement vector, explored with one standard deviation.

    Attributes
    ----------
    name : str
        E.g. ``"weights_x"``, ``"goal_orientation"``.
    kind : str
        Key into :attr:`ExplorationConfig.sigma` (:data:`BLOCK_KINDS`).
    index : slice
        Where the block lies in the vector.
    scale : float
        Standard deviation per unit of the kind's sigma (e.g. the largest |weight|
        of the DoF; 0.5 for quaternion components, which a small rotation by a
        changes by about a / 2).
    correlated : bool
        Neighbouring entries are basis-function weights: their noise is smooth
        (:attr:`ExplorationConfig.smoothness`).
    """

    name: str
    kind: str
    index: slice
    scale: float = 1.0
    correlated: bool = False


@dataclass(frozen=True)
class ExplorationConfig:
    """How PoWER explores a movement vector: ``theta + M eps``, eps ~ N(0, I) (:func:`exploration_matrix`).

    Attributes
    ----------
    sigma : dict of str -> float
        Standard deviation per block kind (:data:`BLOCK_KINDS`; a kind not named is not explored).
    smoothness : float
        Correlation length of the weight noise, basis functions (0: independent).
        Independent noise on neighbouring weights makes the forcing term jerky;
        correlated noise perturbs the movement smoothly (the exploration covariance
        of PoWER is a free choice, Kober & Peters 2011, section 3).
    modes : dict of str -> float
        Named task directions of the vector (:attr:`LatentSetup.mode_directions`)
        with their standard deviations, in the mode's own unit; added as extra columns of M.
    decay : float
        Exploration of iteration k is scaled by ``decay ** k`` (in (0, 1]), so PoWER settles.
    n_best : int
        Roll-outs PoWER keeps for its update. Kober's code keeps 10; with a smooth
        reward the 10 best of a few roll-outs weigh almost equally and the mean barely
        moves. On the synthetic throwing task, 40 throws to 4 targets: 3 best, decay
        0.97 -> mean final error 0.036 m; 10 best -> 0.128 m.
    """

    sigma: Mapping[str, float] = field(default_factory=lambda: {"weights": 0.1})
    smoothness: float = 3.0
    modes: Mapping[str, float] = field(default_factory=dict)
    decay: float = 0.97
    n_best: int = 3

    def validate(self) -> "ExplorationConfig":
        if isinstance(self.n_best, bool) or int(self.n_best) != self.n_best or self.n_best < 1:
            raise ValueError(f"n_best must be a positive integer, got {self.n_best!r}")
        if not (0.0 < self.decay <= 1.0):
            raise ValueError(f"decay must lie in (0, 1], got {self.decay!r}")
        if not (np.isfinite(self.smoothness) and self.smoothness >= 0):
            raise ValueError(f"smoothness must be a finite number of basis functions >= 0, got {self.smoothness!r}")
        for what, table in (("sigma", self.sigma), ("mode", self.modes)):
            for k, v in table.items():
                if what == "sigma" and k not in BLOCK_KINDS:
                    raise ValueError(f"unknown block kind {k!r} in the exploration sigma; expected one of "
                                     f"{', '.join(BLOCK_KINDS)}")
                if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                    raise ValueError(f"exploration {what} {k!r} must be a finite number >= 0, got {v!r}")
        return self

    def updated(self, sigma: Mapping[str, float | None] | None = None, **fields) -> "ExplorationConfig":
        """A copy with the non-None entries of ``sigma`` merged into :attr:`sigma` and the non-None ``fields`` set."""
        new_sigma = dict(self.sigma)
        new_sigma.update({k: float(v) for k, v in (sigma or {}).items() if v is not None})
        return replace(self, sigma=new_sigma, **{k: v for k, v in fields.items() if v is not None})

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["sigma"], d["modes"] = dict(self.sigma), dict(self.modes)
        return d


def exploration_matrix(theta0, blocks: list[VectorBlock], config: ExplorationConfig,
                       mode_directions: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
    """M (D, D + n_modes) of the exploration ``theta + M eps``: covariance ``M M^T``.

    The marginal standard deviation of entry i of block b is
    ``config.sigma[b.kind] * b.scale``; within a ``correlated`` block,
    corr(k, k') = exp(-(k - k')^2 / (2 smoothness^2)). Each named mode of
    ``config.modes`` adds the column ``sigma_mode * direction``.
    """
    theta0 = np.asarray(theta0, dtype=float)
    config.validate()
    D = theta0.size
    sigma = np.zeros(D)
    for b in blocks:
        sigma[b.index] = config.sigma.get(b.kind, 0.0) * b.scale
    M = np.diag(sigma)
    if config.smoothness > 0:
        chols: dict[int, np.ndarray] = {}
        for b in blocks:
            if not b.correlated:
                continue
            n = len(range(*b.index.indices(D)))
            if n not in chols:
                k = np.arange(n)
                corr = np.exp(-((k[:, None] - k[None, :]) ** 2) / (2.0 * config.smoothness**2)) + 1e-9 * np.eye(n)
                chol = np.linalg.cholesky(corr)
                chol /= np.linalg.norm(chol, axis=1, keepdims=True)  # unit marginal variance per weight
                chols[n] = chol
            M[b.index, b.index] = sigma[b.index][:, None] * chols[n]
    if not config.modes:
        return M
    missing = [m for m in config.modes if mode_directions is None or m not in mode_directions]
    if missing:
        raise ValueError(f"exploration modes {missing} are not offered by this task")
    cols = [config.modes[m] * np.asarray(mode_directions[m], dtype=float) for m in config.modes]
    return np.concatenate([M, np.stack(cols, axis=1)], axis=1)


@dataclass
class RewardedTask:
    """A task whose ``execute(movement, query, seed)`` reports the reward of one of its systems (picklable)."""

    task: Any
    reward: str

    def execute(self, movement, query, seed: int = 0):
        return self.task.execute(movement, query, seed=seed, reward=self.reward)


@dataclass
class RewardSystem:
    """A named reward: who executes a movement with it, and the proposal hook it may bring.

    Attributes
    ----------
    name : str
    executor : object with ``execute(movement, query, seed) -> Outcome``
        Picklable, so a parallel backend can run it.
    proposal : callable or None
        ``proposal(points (k, d), feedback (k,)) -> point or None``
        (:class:`kinpractice.latent.search.PowerSearch`); its feedback is each
        roll-out's measurements (None for a failed one).
    description : str
    """

    name: str
    executor: Any
    proposal: Callable[[np.ndarray, list], np.ndarray | None] | None = None
    description: str = ""


def task_reward_system(task) -> dict[str, RewardSystem]:
    """``{"exact": ...}``: the task's own reward, for a task without reward systems of its own."""
    return {"exact": RewardSystem("exact", task, None, "the task's reward")}


@dataclass
class StartMovement:
    """The movement a learner starts from: vector, layout, and where it landed (``outcome_point``), if known."""

    theta: np.ndarray
    layout: dict[str, Any]
    outcome_point: np.ndarray | None = None


def _hit(reward: float, measurements: dict) -> bool:
    return bool(measurements.get("hit", 0.0))


def _whole_query_space(setup: "LatentSetup", start: StartMovement | None) -> tuple[np.ndarray, np.ndarray]:
    qs = setup.task.query_space
    return np.asarray(qs.low, dtype=float), np.asarray(qs.high, dtype=float)


@dataclass
class LatentSetup:
    """A task as the autoencoder paper's pipeline sees it (module docstring).

    Attributes
    ----------
    task : Task
        ``name``, ``query_space``, ``execute``.
    to_vector : callable
        movement -> parameter vector (D,).
    from_vector : callable
        ``from_vector(theta, layout) -> movement``.
    start : callable
        ``start(kb, query, seed) -> StartMovement``: the movement learning at
        ``query`` starts from (``query`` None: the task's reference start, used
        to place the targets). It may store what it demonstrates in ``kb``.
    rewards : dict of str -> RewardSystem
        The first is the default.
    blocks : callable
        ``blocks(theta0, layout) -> list of VectorBlock`` covering the vector.
    exploration_defaults : ExplorationConfig
    exploration_options : dict of str -> dict
        Named alternatives: keyword arguments of :meth:`ExplorationConfig.updated`
        (``sigma``, ``modes``, ...) applied over the defaults.
    default_exploration_option : str or None
        The option the task's experiment explores with unless told otherwise (None: the defaults).
    mode_directions : callable or None
        ``mode_directions(theta0, layout) -> {name: (D,)}``: task directions named by ``ExplorationConfig.modes``.
    trajectory : callable
        ``trajectory(layout) -> decode_rollout`` for the reconstruction study
        (:func:`kinpractice.latent.study.reconstruction_study`): vector -> positions
        (T, 3) metres and quaternions (T, 4) of the tool.
    success : callable
        ``success(reward, measurements) -> bool`` (default: the measurement ``hit``).
    error : callable
        ``error(measurements) -> float or None``: the task error a learning curve shows.
    error_name, error_unit : str
    target_point : callable
        Queries (n, m) -> points (n, k) in which target separations are measured (``point_unit``).
    outcome_point : callable
        Measurements -> point (k,) where the roll-out's outcome lies in that space, or None.
    target_box : callable
        ``target_box(setup, start) -> (low, high)``: default box of the targets (query units).
    learning_defaults : dict
        Defaults of the learning comparison's settings for this task.
    description : str
        What the vector holds.
    """

    task: Any
    to_vector: Callable[[Any], np.ndarray]
    from_vector: Callable[[np.ndarray, dict], Any]
    start: Callable[[Any, Any, int], StartMovement]
    rewards: dict[str, RewardSystem]
    blocks: Callable[[np.ndarray, dict], list[VectorBlock]]
    trajectory: Callable[[dict], Callable]
    exploration_defaults: ExplorationConfig = field(default_factory=ExplorationConfig)
    exploration_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    default_exploration_option: str | None = None
    mode_directions: Callable[[np.ndarray, dict], dict[str, np.ndarray]] | None = None
    success: Callable[[float, dict], bool] = _hit
    error: Callable[[dict], float | None] = lambda m: m.get("error_m")
    error_name: str = "error"
    error_unit: str = "m"
    target_point: Callable[[np.ndarray], np.ndarray] | None = None
    point_unit: str = "normalized query units"
    outcome_point: Callable[[dict], np.ndarray | None] = lambda m: None
    target_box: Callable[["LatentSetup", StartMovement | None], tuple[np.ndarray, np.ndarray]] = _whole_query_space
    learning_defaults: dict[str, Any] = field(default_factory=dict)
    description: str = ""

    def __post_init__(self) -> None:
        if not self.rewards:
            raise ValueError("a LatentSetup needs at least one reward system")
        if self.target_point is None:
            qs = self.task.query_space
            self.target_point = lambda queries: qs.normalize(np.asarray(queries, dtype=float).reshape(-1, qs.dim))

    @property
    def name(self) -> str:
        return self.task.name

    def reward(self, name: str | None = None) -> RewardSystem:
        """The reward system ``name`` (None: the first); ValueError naming the choices."""
        if name is None:
            return next(iter(self.rewards.values()))
        if name not in self.rewards:
            raise ValueError(f"unknown reward system {name!r} for task {self.name!r}; expected one of "
                             f"{', '.join(self.rewards)}")
        return self.rewards[name]

    def exploration(self, option: str | None = "default", sigma: Mapping[str, float | None] | None = None,
                    **fields) -> ExplorationConfig:
        """The exploration of the named option (``"default"``: :attr:`default_exploration_option`;
        None: the generic defaults), with overrides (None values ignored)."""
        base = self.exploration_defaults
        if option == "default":
            option = self.default_exploration_option
        if option is not None:
            if option not in self.exploration_options:
                choices = ", ".join(self.exploration_options) or "none"
                raise ValueError(f"unknown exploration option {option!r} for task {self.name!r}; expected one of "
                                 f"{choices}")
            base = base.updated(**self.exploration_options[option])
        return base.updated(sigma=sigma, **fields).validate()

    def noise_matrix(self, theta0, layout: dict, config: ExplorationConfig) -> np.ndarray:
        """M of PoWER's exploration of the vector around ``theta0`` (:func:`exploration_matrix`)."""
        theta0 = np.asarray(theta0, dtype=float)
        modes = None
        if config.modes:
            if self.mode_directions is None:
                raise ValueError(f"task {self.name!r} offers no exploration modes; drop {sorted(config.modes)}")
            modes = self.mode_directions(theta0, layout)
        return exploration_matrix(theta0, self.blocks(theta0, layout), config, modes)

    def movement(self, theta, layout: dict):
        """The executable movement of vector ``theta`` (ValueError for a vector of the wrong size)."""
        return self.from_vector(np.asarray(theta, dtype=float), layout)
