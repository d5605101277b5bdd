"""The autoencoder paper's Figs. 4-5 on any task: PoWER in the autoencoder's latent space versus the parameter space.

For each search space (``latent``: PoWER over the L latent variables, every
sample decoded by h to a parameter vector, the paper's eq. 12; ``cdmp``: PoWER
over the parameter vector itself -- the Cartesian DMP space for throwing, the
joint DMP space for pouring) and each reward system of the task's
:class:`~kinpractice.latent.setup.LatentSetup`, ``n_runs`` runs learn at one
test target each, each starting from the task's start movement at its target.
The same targets, drawn away from every target of the collection, serve every
case, so the cases are compared pairwise.

One run (``n_iterations`` roll-outs), one :class:`~kinpractice.latent.search.PowerSearch`::

    iteration 0: execute the start point (z0 = g(theta_0), or theta_0)
    iteration k: x_k = mean + decay^k M eps, eps ~ N(0, I), clipped to the latent box;
                 execute h(x_k) (or x_k); tell(x_k, R_k, measurements)

PoWER (Kober & Peters 2011) keeps the ``n_best`` (3) best roll-outs so far and
moves its mean to their reward-weighted average. All runs of a case advance in
lockstep, so one iteration's roll-outs run in parallel on the backend.

A reward system may bring a proposal hook (the signed reward of throwing: with
a too-short and a too-long throw seen, the regula-falsi point between the best
of each, Nemec, Vuga and Ude 2013, ref. [9] of the paper); the search tries
each proposed point once, instead of a PoWER sample.

Measured per run: the task error (the setup's ``error``, e.g. the landing error
in metres; NaN when the roll-out failed) of every roll-out, whether it
succeeded (the setup's ``success``: the ball in the basket, the pour within
tolerance), the number of roll-outs until the first success (1-based; ``None`` when none).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np

from kinpractice.latent.setup import ExplorationConfig

__all__ = ["LearningConfig", "SPACES", "LEARNER_VERSION", "draw_test_targets", "run_case", "summarize_case",
           "compare_spaces", "latent_coverage"]

#: Search spaces of the comparison.
SPACES = ("latent", "cdmp")
#: Version of the learners in :func:`run_case`; part of the key of cached results
#: (:mod:`~kinpractice.experiments.latent_reproduction`), so a changed learner never reuses old records.
LEARNER_VERSION = 4


@dataclass(frozen=True)
class LearningConfig:
    """Settings of the learning comparison.

    Attributes
    ----------
    n_runs : int
        Runs per case (the paper: 25), one test target each.
    n_iterations : int
        Roll-outs per run, the first at the start movement.
    sigma_latent : float
        Exploration in latent space, as a fraction of the range of each latent
        variable over the training movements. 0.35 is the base step of the
        reproduction's tuning grid (:mod:`~kinpractice.experiments.latent_tuning`), which
        scales it and the parameter-space exploration by the same factors and picks
        each space's step on tuning targets and seeds disjoint from the evaluation.
    latent_margin : float
        The latent search box is the training range widened by this fraction
        on each side (then cut to the tanh range [-1, 1]).
    exploration : ExplorationConfig or None
        Exploration of parameter-space PoWER; None: the task's default, the one its
        collection uses, so the parameter-space learner is the learner that made the
        database. Its ``decay`` and ``n_best`` apply in both spaces.
    seed : int
        Seed of targets and exploration noise.
    target_low, target_high : tuple of float or None
        Box of the test targets (query units); None: the setup's default box.
    min_separation : float or None
        Every test target is at least this far from every target of the collection
        (in the setup's ``point_unit``: metres on the floor for throwing). None: the task's default.
    min_start_error : float or None
        ... and at least this far from the start movement's outcome, so every run has
        to learn (only where the setup knows that outcome). None: the task's default.
    max_reach : float or None
        ... and at most this far from an outcome of the collected roll-outs, so every
        test target is reachable. None: the task's default (which may be no check).
    """

    n_runs: int = 25
    n_iterations: int = 40
    sigma_latent: float = 0.35
    latent_margin: float = 0.1
    exploration: ExplorationConfig | None = None
    seed: int = 0
    target_low: tuple[float, ...] | None = None
    target_high: tuple[float, ...] | None = None
    min_separation: float | None = None
    min_start_error: float | None = None
    max_reach: float | None = None

    def resolved(self, setup) -> "LearningConfig":
        """This config with the task's defaults (``setup.learning_defaults``, its exploration) filled in, checked."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        for k in ("min_separation", "min_start_error", "max_reach"):
            if d[k] is None:
                d[k] = setup.learning_defaults.get(k, {"min_separation": 0.05, "min_start_error": 0.0}.get(k))
        if d["exploration"] is None:
            d["exploration"] = setup.exploration()
        return LearningConfig(**d).validate(setup)

    @property
    def decay(self) -> float:
        return self.exploration.decay

    @property
    def n_best(self) -> int:
        return self.exploration.n_best

    def validate(self, setup=None) -> "LearningConfig":
        from kinpractice.experiments.latent_collect import check_box

        for name in ("n_runs", "n_iterations"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not isinstance(self.exploration, ExplorationConfig):
            raise ValueError(f"exploration must be an ExplorationConfig, got {type(self.exploration).__name__}")
        self.exploration.validate()
        if self.max_reach is not None and not (np.isfinite(self.max_reach) and self.max_reach > 0):
            raise ValueError(f"max_reach must be a positive distance or None, got {self.max_reach!r}")
        for name in ("sigma_latent", "latent_margin", "min_separation", "min_start_error"):
            v = getattr(self, name)
            if v is None or not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if setup is not None:
            check_box(setup.task, self.target_low, self.target_high)
        return self

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["exploration"] = None if self.exploration is None else self.exploration.to_json()
        for k in ("target_low", "target_high"):
            d[k] = None if d[k] is None else [float(v) for v in d[k]]
        return d


def draw_test_targets(setup, config: LearningConfig, avoid_queries=None, start=None, reach_points=None) -> np.ndarray:
    """``n_runs`` queries drawn uniformly from the target box, each at least ``min_separation``
    (setup's ``target_point`` space) from every query in ``avoid_queries``, ``min_start_error``
    from the start movement's outcome if known, and at most ``max_reach`` from one of the
    outcome points ``reach_points`` (n, k), if given."""
    from kinpractice.experiments.latent_collect import target_box
    from kinpractice.learn.backends import rollout_seed

    lo, hi = target_box(setup, config.target_low, config.target_high, start)
    avoid = None if avoid_queries is None or len(avoid_queries) == 0 else setup.target_point(avoid_queries)
    start_point = None if start is None or start.outcome_point is None else np.asarray(start.outcome_point)
    reach = None
    if reach_points is not None and config.max_reach is not None:
        reach = np.asarray(reach_points, dtype=float)
        reach = reach[np.all(np.isfinite(reach), axis=1)] if reach.ndim == 2 and reach.shape[1] else reach[:0]
        if len(reach) == 0:
            raise ValueError("no outcome to check the test targets' reach against: every collected rollout failed "
                             "or the task reports no outcome point")
    out, k = [], 0
    while len(out) < config.n_runs:
        if k > 1000 * config.n_runs:
            raise ValueError(f"cannot place {config.n_runs} test targets {config.min_separation} away from the "
                             f"database's targets, {config.min_start_error} from the start outcome and within "
                             f"{config.max_reach} of a collected outcome inside the box {lo} / {hi}; "
                             "lower min_separation or min_start_error")
        q = lo + np.random.default_rng(rollout_seed(config.seed, 4, k)).uniform(size=lo.size) * (hi - lo)
        k += 1
        p = setup.target_point(q[None])[0]
        if avoid is not None and np.min(np.linalg.norm(avoid - p, axis=1)) < config.min_separation:
            continue
        if start_point is not None and np.linalg.norm(p - start_point) < config.min_start_error:
            continue
        if reach is not None and np.min(np.linalg.norm(reach - p, axis=1)) > config.max_reach:
            continue
        out.append(q)
    return np.array(out)


def _space_key(space: str) -> int:
    return SPACES.index(space)


def new_search(setup, space: str, start, config: LearningConfig, run: int, reward, model=None, noise=None):
    """The learner of run ``run`` of a case: a :class:`~kinpractice.latent.search.PowerSearch` in ``space``.

    Run r draws the same exploration noise whatever the reward system (a search that uses a
    proposal draws and discards a sample), so the cases are paired.
    """
    from kinpractice.learn.backends import rollout_seed
    from kinpractice.latent.search import latent_search, parameter_search

    rng = np.random.default_rng(rollout_seed(config.seed, 5, _space_key(space), run))
    if space == "latent":
        if model is None:
            raise ValueError("latent-space learning needs a trained autoencoder (model)")
        return latent_search(model, start.theta, sigma_fraction=config.sigma_latent, margin=config.latent_margin,
                             rng=rng, n_best=config.n_best, decay=config.decay, proposal=reward.proposal)
    if noise is None:
        noise = setup.noise_matrix(start.theta, start.layout, config.exploration)
    return parameter_search(start.theta, noise, rng=rng, n_best=config.n_best, decay=config.decay,
                            proposal=reward.proposal)


def cached_case(cache, store, key: tuple, run):
    """``cache(*key)`` if it holds the case, else ``run()``, handed to ``store(*key, case)`` (resuming a study)."""
    case = cache(*key) if cache is not None else None
    if case is None:
        case = run()
        if store is not None:
            store(*key, case)
    return case


def run_case(
    setup,
    space: str,
    reward: str,
    kb,
    targets: np.ndarray,
    config: LearningConfig,
    model=None,
    backend=None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """All runs of one (space, reward) case; returns a JSON-able record (see module docstring).

    ``kb`` is the database the start movements come from (``setup.start(kb, target, seed)``).

    Returns
    -------
    dict
        ``errors`` (n_runs x n_iterations, None for failed roll-outs, in ``error_unit``),
        ``hits`` (n_runs x n_iterations, bool: success), ``rewards``, ``first_hit`` (per
        run, 1-based roll-outs until the first success or None), ``targets``, ``space``,
        ``reward``, ``search_dim``, ``proposed`` (roll-outs a proposal chose).
    """
    from kinpractice.learn.backends import SerialBackend, rollout_seed

    if space not in SPACES:
        raise ValueError(f"search space must be one of {SPACES}, got {space!r}")
    system = setup.reward(reward)
    config = config.resolved(setup)
    n, K = len(targets), config.n_iterations
    starts = [setup.start(kb, q, config.seed) for q in targets]
    noise_cache: dict[bytes, np.ndarray] = {}

    def noise(start):
        if space != "cdmp":
            return None
        key = start.theta.tobytes()
        if key not in noise_cache:
            noise_cache[key] = setup.noise_matrix(start.theta, start.layout, config.exploration)
        return noise_cache[key]

    searches = [new_search(setup, space, s, config, r, system, model=model, noise=noise(s))
                for r, s in enumerate(starts)]
    errors = np.full((n, K), np.nan)
    hits = np.zeros((n, K), dtype=bool)
    rewards = np.zeros((n, K))
    backend = backend or SerialBackend()
    for it in range(K):
        points = [s.ask(1) for s in searches]
        jobs = [(setup.movement(s.decode(x)[0], st.layout), targets[r], rollout_seed(config.seed, 6, r, it))
                for r, (s, x, st) in enumerate(zip(searches, points, starts))]
        outcomes = backend.map_execute(system.executor, jobs)
        for r, (s, x, outcome) in enumerate(zip(searches, points, outcomes)):
            meas = outcome.measurements
            s.tell(x, [outcome.reward], [None if outcome.failed else dict(meas)])
            rewards[r, it] = outcome.reward
            err = None if outcome.failed else setup.error(meas)
            if err is not None:
                errors[r, it] = err
                hits[r, it] = bool(setup.success(float(outcome.reward), meas))
        if progress is not None:
            progress({"space": space, "reward": reward, "iteration": it + 1, "n_iterations": K,
                      "hits_so_far": int(hits[:, : it + 1].any(axis=1).sum()), "n_runs": n})
    first = [int(np.argmax(h)) + 1 if h.any() else None for h in hits]
    return {
        "space": space,
        "reward": reward,
        "targets": np.asarray(targets).tolist(),
        "errors": [[None if not np.isfinite(e) else float(e) for e in row] for row in errors],
        "error_unit": setup.error_unit,
        "hits": hits.tolist(),
        "rewards": rewards.tolist(),
        "first_hit": first,
        "proposed": [int(sum(s.proposed)) for s in searches],
        "search_dim": int(searches[0].dim) if searches else 0,
    }


def summarize_case(case: dict[str, Any]) -> dict[str, Any]:
    """Per case: roll-outs to first success (mean, population std and max over the runs that succeeded,
    and with misses counted as ``n_iterations + 1``), success rate, mean error of the first and last
    iteration (the case's ``error_unit``)."""
    first = case["first_hit"]
    K = len(case["errors"][0])
    hit = [f for f in first if f is not None]
    censored = [K + 1 if f is None else f for f in first]
    errors = np.array([[np.nan if e is None else e for e in row] for row in case["errors"]], dtype=float)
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
        "std_throws_to_first_hit_misses_as_budget_plus_1": float(np.std(censored)),
        "initial_error": nanmean(errors[:, 0]),
        "final_error": nanmean(errors[:, -1]),
        "best_error": float(np.mean(best)) if best else None,
        "error_unit": case.get("error_unit"),
        "failed_throws": int(np.sum(~np.isfinite(errors))),
        "n_iterations": K,
    }


def compare_spaces(
    setup,
    kb,
    model,
    config: LearningConfig,
    rewards=None,
    spaces=SPACES,
    avoid_queries=None,
    start=None,
    reach_points=None,
    backend=None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    cache: Callable[[str, str], dict | None] | None = None,
    store: Callable[[str, str, dict], None] | None = None,
) -> dict[str, Any]:
    """Every (space, reward) case on the same test targets; ``{"cases": {space: {reward: record}},
    "summary": {space: {reward: summarize_case}}, "targets", "config"}``.

    ``rewards``: names of reward systems (None: all of the setup's). ``start``: the task's
    reference start movement (its outcome places the test targets); ``reach_points``:
    outcome points (n, k) of the collected roll-outs (:func:`draw_test_targets`).
    ``cache(space, reward)`` may return a finished record (resumption) and
    ``store(space, reward, record)`` is called after each case.
    """
    config = config.resolved(setup)
    rewards = list(setup.rewards) if rewards is None else list(rewards)
    for r in rewards:
        setup.reward(r)
    targets = draw_test_targets(setup, config, avoid_queries, start, reach_points)
    cases: dict[str, dict[str, Any]] = {}
    for space in spaces:
        for reward in rewards:
            record = cached_case(cache, store, (space, reward), lambda: run_case(
                setup, space, reward, kb, targets, config, model=model, backend=backend, progress=progress))
            cases.setdefault(space, {})[reward] = record
    return {
        "config": config.to_json(),
        "targets": targets.tolist(),
        "cases": cases,
        "summary": {s: {r: summarize_case(c) for r, c in d.items()} for s, d in cases.items()},
    }


def latent_coverage(setup, model, layout: dict, n: int = 16, seed: int = 0, backend=None) -> dict[str, Any]:
    """Where the decoder's movements end up: ``n`` latent codes drawn uniformly from the latent
    training box, decoded and executed at the query-space centre with the first reward system.
    A latent search can only reach outcomes inside this region.

    Returns ``{"n", "failed", "outcome_min", "outcome_max", "outcome_points"}`` (the setup's
    outcome points; empty when the task reports none).
    """
    from kinpractice.learn.backends import SerialBackend, rollout_seed

    low, high = model.latent_bounds
    rng = np.random.default_rng(rollout_seed(seed, 7))
    z = low + rng.uniform(size=(int(n), low.size)) * (high - low)
    qs = setup.task.query_space
    query = qs.denormalize(np.full(qs.dim, 0.5))
    jobs = [(setup.movement(model.decode(zi), layout), query, rollout_seed(seed, 8, i)) for i, zi in enumerate(z)]
    outcomes = (backend or SerialBackend()).map_execute(setup.reward(None).executor, jobs)
    pts = [setup.outcome_point(o.measurements) for o in outcomes if not o.failed]
    pts = [p for p in pts if p is not None]
    arr = np.array(pts, dtype=float).reshape(len(pts), -1)
    return {
        "n": int(n),
        "failed": int(sum(o.failed for o in outcomes)),
        "outcome_min": arr.min(axis=0).tolist() if len(pts) else None,
        "outcome_max": arr.max(axis=0).tolist() if len(pts) else None,
        "outcome_points": arr.tolist(),
    }
