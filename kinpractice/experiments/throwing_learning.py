"""Seed B Figs. 4-5: PoWER in the latent space of the autoencoder versus PoWER in CDMP space.

For each search space (``latent``: PoWER over the L latent variables, every
sample decoded by h to a 164-parameter CDMP, seed B eq. 12; ``cdmp``: PoWER
over the 164 parameters) and each reward system (``exact``, ``unsigned``,
``signed``; :mod:`kinpractice.tasks.throwing.rewards`), ``n_runs`` runs learn
to hit one test target each, all starting from the demonstrated throw. The
same targets, drawn away from every target of the collection, serve every
case, so the cases are compared pairwise.

One run (``n_iterations`` rollouts)::

    iteration 0: execute the start point (z0 = g(theta_0), or theta_0)
    iteration k: x_k = mean + decay^k M eps, eps ~ N(0, I), clipped to the latent box;
                 execute h(x_k) (or x_k); PoWER.tell(x_k, R_k)

PoWER (Kober & Peters 2011; :class:`kinpractice.learn.power.PoWER`) keeps the
``n_best`` (3) best rollouts so far and moves its mean to their reward-weighted
average; it draws the exploration noise itself (``noise_matrix`` M).

The signed reward adds the direction of the miss to the grade (too short /
too long). PoWER still weighs by the grade (G/4, non-negative), and the
direction is used the way a person would (:func:`signed_proposal`): with both a
too-short and a too-long throw seen, the learner executes the regula-falsi
point between the best of each (Nemec, Vuga and Ude 2013, ref. [9] of seed B);
with two misses on one side, the secant step beyond the better one; each such
point once, when it changed, instead of a PoWER sample. (E's :func:`kinpractice.latent.search.latent_power`
runs the exact/unsigned loop but has no place for this, and evaluates one rollout
at a time; here all runs of a case advance together so one iteration's
rollouts run in parallel.)

Measured per run: the landing error (metres, distance from the basket
centre; NaN when the throw failed) of every rollout, whether it hit, the
number of throws until the first hit (1-based; ``None`` when no hit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

__all__ = ["LearningConfig", "SPACES", "draw_test_targets", "signed_proposal", "run_case", "summarize_case", "compare_spaces", "latent_coverage"]

#: Search spaces of the comparison.
SPACES = ("latent", "cdmp")
#: Version of the learners in :func:`run_case`; part of the key of cached results
#: (``throwing_pipeline``), so a changed learner never reuses old records.
LEARNER_VERSION = 3


@dataclass(frozen=True)
class LearningConfig:
    """Settings of the learning comparison.

    Attributes
    ----------
    n_runs : int
        Runs per case (seed B: 25), one test target each.
    n_iterations : int
        Rollouts per run, the first at the start throw.
    sigma_latent : float
        Exploration in latent space, as a fraction of the range of each latent
        variable over the training throws. 0.35: on the pybullet task (seed 0
        database, L = 4 on 200 throws, 10 runs x 30 throws, exact reward) 0.08 /
        0.15 / 0.25 / 0.35 / 0.5 gave a mean first hit after 15.3 (4 of 10 runs
        hit) / 18.0 / 11.6 / 9.6 / 8.9 throws, with 0 / 0 / 2 / 4 / 8 failed throws.
    latent_margin : float
        The latent search box is the training range widened by this fraction
        on each side (then cut to the tanh range [-1, 1]).
    exploration : ExplorationConfig
        Exploration of CDMP-space PoWER (:class:`kinpractice.experiments.throwing.ExplorationConfig`;
        by default the one the collection used, so the CDMP learner is the
        learner that made the database); its ``decay`` and ``n_best`` apply in
        both spaces.
    seed : int
        Seed of targets and exploration noise.
    distance_m, angle_rad : (float, float) or None
        Box of the test targets (metres, radians); None: around the start
        throw's landing (:func:`kinpractice.experiments.throwing.target_box`).
    min_separation_m : float
        Every test target is at least this far from every target of the collection.
    min_start_error_m : float
        ... and at least this far from where the start throw lands, so every run has to learn.
    max_reach_m : float or None
        ... and at most this far from a landing spot of the collected throws, so the
        arm can reach every test target (the box's corners far and to the left are
        beyond its throws: no collected throw lands there). None: no such check.
    """

    n_runs: int = 25
    n_iterations: int = 40
    sigma_latent: float = 0.35
    latent_margin: float = 0.1
    exploration: Any = None
    seed: int = 0
    distance_m: tuple[float, float] | None = None
    angle_rad: tuple[float, float] | None = None
    min_separation_m: float = 0.05
    min_start_error_m: float = 0.2
    max_reach_m: float | None = 0.05

    def __post_init__(self) -> None:
        if self.exploration is None:
            from kinpractice.experiments.throwing import ExplorationConfig

            object.__setattr__(self, "exploration", ExplorationConfig())

    @classmethod
    def for_task(cls, task_name: str, exploration=None, **overrides) -> "LearningConfig":
        """The defaults, with the CDMP exploration of ``task_name``
        (:data:`kinpractice.experiments.throwing.DEFAULT_EXPLORATION`) unless given.

        The numpy stand-in has no arm whose reach could leave part of the box
        unreachable, so its test targets are not checked against the collected
        landings (``max_reach_m`` None): its few tiny-test landings would not cover the box.
        """
        from kinpractice.experiments.throwing import ExplorationConfig

        if task_name != "throwing":
            overrides.setdefault("max_reach_m", None)
        return cls(exploration=exploration or ExplorationConfig.for_task(task_name), **overrides)

    @property
    def decay(self) -> float:
        return self.exploration.decay

    @property
    def n_best(self) -> int:
        return self.exploration.n_best

    def validate(self) -> "LearningConfig":
        from kinpractice.experiments.throwing import ExplorationConfig

        for name in ("n_runs", "n_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not isinstance(self.exploration, ExplorationConfig):
            raise ValueError(f"exploration must be an ExplorationConfig, got {type(self.exploration).__name__}")
        self.exploration.validate()
        if self.max_reach_m is not None and not (np.isfinite(self.max_reach_m) and self.max_reach_m > 0):
            raise ValueError(f"max_reach_m must be a positive number of metres or None, got {self.max_reach_m!r}")
        for name in ("sigma_latent", "latent_margin", "min_separation_m", "min_start_error_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        return self

    def to_json(self) -> dict[str, Any]:
        from kinpractice.experiments.throwing import config_json

        return config_json(self)


def _xy(queries: np.ndarray) -> np.ndarray:
    q = np.asarray(queries, dtype=float).reshape(-1, 2)
    return np.stack([q[:, 0] * np.cos(q[:, 1]), q[:, 0] * np.sin(q[:, 1])], axis=1)


def draw_test_targets(task, config: LearningConfig, avoid_queries=None, start_landing_xy=None,
                      reach_xy=None) -> np.ndarray:
    """``n_runs`` queries (distance m, angle rad) drawn uniformly from the box, each at least
    ``min_separation_m`` from the floor position of every query in ``avoid_queries``,
    ``min_start_error_m`` from ``start_landing_xy`` (metres) if given, and at most
    ``max_reach_m`` from one of the landing spots ``reach_xy`` (n, 2), metres, if given."""
    from kinpractice.experiments.throwing import target_box
    from kinpractice.learn.backends import rollout_seed

    lo, hi = target_box(task, config.distance_m, config.angle_rad, start_landing_xy)
    avoid = None if avoid_queries is None or len(avoid_queries) == 0 else _xy(avoid_queries)
    reach = None
    if reach_xy is not None and config.max_reach_m is not None:
        reach = np.asarray(reach_xy, dtype=float).reshape(-1, 2)
        reach = reach[np.all(np.isfinite(reach), axis=1)]
        if len(reach) == 0:
            raise ValueError("no landing spot to check the test targets' reach against: every collected throw failed")
    out, k = [], 0
    while len(out) < config.n_runs:
        if k > 1000 * config.n_runs:
            raise ValueError(f"cannot place {config.n_runs} test targets {config.min_separation_m} m away from the "
                             f"database's targets, {config.min_start_error_m} m from the start landing and within "
                             f"{config.max_reach_m} m of a collected landing inside the box {lo} / {hi}; "
                             "lower min_separation_m or min_start_error_m")
        q = lo + np.random.default_rng(rollout_seed(config.seed, 4, k)).uniform(size=2) * (hi - lo)
        k += 1
        xy = _xy(q)[0]
        if avoid is not None and np.min(np.linalg.norm(avoid - xy, axis=1)) < config.min_separation_m:
            continue
        if start_landing_xy is not None and np.linalg.norm(xy - start_landing_xy) < config.min_start_error_m:
            continue
        if reach is not None and np.min(np.linalg.norm(reach - xy, axis=1)) > config.max_reach_m:
            continue
        out.append(q)
    return np.array(out)


def _signed(meas: dict):
    from kinpractice.tasks.throwing.rewards import SignedGrade

    if meas.get("grade") is None:
        return None
    return SignedGrade(int(meas["grade"]), int(meas.get("downrange_direction", 0)),
                       int(meas.get("lateral_direction", 0)))


def signed_proposal(points: np.ndarray, grades: list) -> np.ndarray | None:
    """Next point suggested by the signed grades of past throws, or None.

    1. Both a too-short and a too-long throw seen: the regula-falsi point between
       the best of each (:func:`~kinpractice.tasks.throwing.rewards.bracketing_proposal`).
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


def run_case(
    task,
    space: str,
    reward: str,
    theta0: np.ndarray,
    tau_s: float,
    targets: np.ndarray,
    config: LearningConfig,
    model=None,
    backend=None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """All runs of one (space, reward) case; returns a JSON-able record (see module docstring).

    Returns
    -------
    dict
        ``errors_m`` (n_runs x n_iterations, None for failed throws), ``hits``
        (n_runs x n_iterations, bool), ``rewards``, ``first_hit`` (per run, 1-based
        throws until the first hit or None), ``targets``, ``space``, ``reward``.
    """
    from kinpractice.experiments.throwing import N_BASIS, VECTOR_SIZE, _RewardedTask, exploration_noise
    from kinpractice.learn.backends import SerialBackend, rollout_seed
    from kinpractice.learn.power import PoWER
    from kinpractice.primitives import CartesianDMP
    from kinpractice.tasks.throwing.rewards import check_reward_system

    if space not in SPACES:
        raise ValueError(f"search space must be one of {SPACES}, got {space!r}")
    check_reward_system(reward)
    config.validate()
    theta0 = np.asarray(theta0, dtype=float)
    if theta0.shape != (VECTOR_SIZE,):
        raise ValueError(f"start throw must have {VECTOR_SIZE} parameters, got {theta0.shape}")
    if space == "latent":
        if model is None:
            raise ValueError("latent-space learning needs a trained autoencoder (model)")
        low, high = model.latent_bounds
        span = high - low
        box = (np.maximum(low - config.latent_margin * span, -1.0), np.minimum(high + config.latent_margin * span, 1.0))
        x0 = np.clip(model.encode(theta0), *box)
        noise = np.diag(config.sigma_latent * span)

        def decode(x):
            return model.decode(x)
    else:
        box = None
        x0 = theta0.copy()
        noise = exploration_noise(task, theta0, tau_s, config.exploration)

        def decode(x):
            return x

    space_key = SPACES.index(space)
    n, K = len(targets), config.n_iterations
    # One learner per run; its scale after k tells is decay^k, so iteration k samples
    # mean + decay^k M eps. Run r draws the same exploration noise whatever the reward system
    # (the signed learner draws and discards a sample when it uses a proposal), and rollout
    # (r, k) has the same task seed (ball placement) in every case: the cases are paired.
    learners = [PoWER(x0, 1.0, n_best=config.n_best, decay=config.decay, noise_matrix=noise,
                      rng=np.random.default_rng(rollout_seed(config.seed, 5, space_key, r))) for r in range(n)]
    xs = [[] for _ in range(n)]
    grades = [[] for _ in range(n)]
    last_proposal: list[np.ndarray | None] = [None] * n
    errors = np.full((n, K), np.nan)
    hits = np.zeros((n, K), dtype=bool)
    rewards = np.zeros((n, K))
    backend = backend or SerialBackend()
    rewarded = _RewardedTask(task, reward)
    for it in range(K):
        points = []
        for r in range(n):
            if it == 0:
                x = x0.copy()
            else:
                x = learners[r].ask()
                if reward == "signed":
                    idx = [i for i, g in enumerate(grades[r]) if g is not None]
                    if idx:
                        prop = signed_proposal(np.array([xs[r][i] for i in idx]), [grades[r][i] for i in idx])
                        if prop is not None and (last_proposal[r] is None or not np.allclose(prop, last_proposal[r])):
                            x, last_proposal[r] = prop, prop
            if box is not None:
                x = np.clip(x, *box)
            points.append(x)
        jobs = [(CartesianDMP.from_vector(decode(x), tau_s, n_basis=N_BASIS), targets[r],
                 rollout_seed(config.seed, 6, r, it)) for r, x in enumerate(points)]
        outcomes = backend.map_execute(rewarded, jobs)
        for r, (x, outcome) in enumerate(zip(points, outcomes)):
            learners[r].tell(x, outcome.reward)
            xs[r].append(x)
            meas = outcome.measurements
            grades[r].append(None if outcome.failed else _signed(meas))
            rewards[r, it] = outcome.reward
            if not outcome.failed and meas.get("error_m") is not None:
                errors[r, it] = meas["error_m"]
                hits[r, it] = bool(meas.get("hit", 0.0))
        if progress is not None:
            progress({"space": space, "reward": reward, "iteration": it + 1, "n_iterations": K,
                      "hits_so_far": int(hits[:, : it + 1].any(axis=1).sum()), "n_runs": n})
    first = [int(np.argmax(h)) + 1 if h.any() else None for h in hits]
    return {
        "space": space,
        "reward": reward,
        "targets": np.asarray(targets).tolist(),
        "errors_m": [[None if not np.isfinite(e) else float(e) for e in row] for row in errors],
        "hits": hits.tolist(),
        "rewards": rewards.tolist(),
        "first_hit": first,
        "search_dim": int(np.size(x0)),
    }


def summarize_case(case: dict[str, Any]) -> dict[str, Any]:
    """Per case: throws to first hit (mean, population std and max over the runs that hit, and with misses counted as
    ``n_iterations + 1``), hit rate, mean landing error of the first and last iteration, metres."""
    first = case["first_hit"]
    K = len(case["errors_m"][0])
    hit = [f for f in first if f is not None]
    censored = [K + 1 if f is None else f for f in first]
    errors = np.array([[np.nan if e is None else e for e in row] for row in case["errors_m"]], dtype=float)

    best = [float(np.nanmin(row)) for row in errors if np.isfinite(row).any()]

    def nanmean(a):
        return None if not np.isfinite(a).any() else float(np.nanmean(a))

    return {
        "runs": len(first),
        "runs_with_hit": len(hit),
        "mean_throws_to_first_hit": float(np.mean(hit)) if hit else None,
        "std_throws_to_first_hit": float(np.std(hit)) if hit else None,
        "max_throws_to_first_hit": int(max(hit)) if hit else None,
        "mean_throws_to_first_hit_misses_as_budget_plus_1": float(np.mean(censored)),
        "initial_error_m": nanmean(errors[:, 0]),
        "final_error_m": nanmean(errors[:, -1]),
        "best_error_m": float(np.mean(best)) if best else None,
        "failed_throws": int(np.sum(~np.isfinite(errors))),
        "n_iterations": K,
    }


def compare_spaces(
    task,
    theta0: np.ndarray,
    tau_s: float,
    model,
    config: LearningConfig,
    rewards=("exact", "unsigned", "signed"),
    spaces=SPACES,
    avoid_queries=None,
    start_landing_xy=None,
    reach_xy=None,
    backend=None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    cache: Callable[[str, str], dict | None] | None = None,
    store: Callable[[str, str, dict], None] | None = None,
) -> dict[str, Any]:
    """Every (space, reward) case on the same test targets; ``{"cases": {space: {reward: record}},
    "summary": {space: {reward: summarize_case}}, "targets", "config"}``.

    ``reach_xy``: landing spots (n, 2) of the collected throws, metres (:func:`draw_test_targets`).
    ``cache(space, reward)`` may return a finished record (resumption) and
    ``store(space, reward, record)`` is called after each case.
    """
    config.validate()
    targets = draw_test_targets(task, config, avoid_queries, start_landing_xy, reach_xy)
    cases: dict[str, dict[str, Any]] = {}
    for space in spaces:
        for reward in rewards:
            record = cache(space, reward) if cache is not None else None
            if record is None:
                record = run_case(task, space, reward, theta0, tau_s, targets, config, model=model,
                                  backend=backend, progress=progress)
                if store is not None:
                    store(space, reward, record)
            cases.setdefault(space, {})[reward] = record
    return {
        "config": config.to_json(),
        "targets": targets.tolist(),
        "cases": cases,
        "summary": {s: {r: summarize_case(c) for r, c in d.items()} for s, d in cases.items()},
    }


def latent_coverage(task, model, tau_s: float, n: int = 16, seed: int = 0, backend=None) -> dict[str, Any]:
    """Where the decoder's throws land: ``n`` latent codes drawn uniformly from the latent
    training box, decoded and executed (at the query-space centre; the landing does not
    depend on the target). A latent search can only hit targets inside this region.

    Returns ``{"n", "failed", "landing_min_xy_m", "landing_max_xy_m", "landing_points_xy_m"}``.
    """
    from kinpractice.experiments.throwing import N_BASIS, _RewardedTask
    from kinpractice.learn.backends import SerialBackend, rollout_seed
    from kinpractice.primitives import CartesianDMP

    low, high = model.latent_bounds
    rng = np.random.default_rng(rollout_seed(seed, 7))
    z = low + rng.uniform(size=(int(n), low.size)) * (high - low)
    query = task.query_space.denormalize(np.full(task.query_space.dim, 0.5))
    jobs = [(CartesianDMP.from_vector(model.decode(zi), tau_s, n_basis=N_BASIS), query, rollout_seed(seed, 8, i))
            for i, zi in enumerate(z)]
    outcomes = (backend or SerialBackend()).map_execute(_RewardedTask(task, "exact"), jobs)
    pts = [[o.measurements["landing_x"], o.measurements["landing_y"]] for o in outcomes
           if not o.failed and "landing_x" in o.measurements]
    arr = np.array(pts).reshape(-1, 2)
    return {
        "n": int(n),
        "failed": int(n - len(pts)),
        "landing_min_xy_m": arr.min(axis=0).tolist() if len(pts) else None,
        "landing_max_xy_m": arr.max(axis=0).tolist() if len(pts) else None,
        "landing_points_xy_m": arr.tolist(),
    }
