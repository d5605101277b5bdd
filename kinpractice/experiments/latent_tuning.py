"""Exploration steps of the latent-versus-parameter-space comparison, tuned by one procedure for both spaces.

A comparison of two learners is only fair if neither got its step size by looking
at the evaluation. Here each search space's step is a factor times its base step
(latent space: ``sigma_latent``, a fraction of each latent variable's training
range; parameter space: the task's exploration matrix M, every sigma and mode
scaled by the factor), and for each space the same grid of factors is tried by
the same procedure and budget:

    for each factor f of the grid:
        run PoWER at the tuning targets (n_runs runs x n_iterations roll-outs, one reward system)
        score(f) = mean roll-outs to the first success, a miss counted as n_iterations + 1
    chosen factor = argmin score (ties: fewer failed throws, then the factor nearest 1)

The tuning targets and seeds are disjoint from the evaluation's: the tuning seed
must differ from the evaluation seed (the project tunes on seeds >= 100 and reports
on 0..4), so every exploration draw and roll-out seed differs; the tuning targets
are drawn with the tuning seed and kept ``min_separation`` away from the evaluation
targets (:func:`tune_steps` checks both). They may lie near targets of the collection,
as the evaluation targets may not: where the arm can throw is a small region, and the
evaluation's fresh targets already take the places away from the collection's.

Landing spread: the distance between where the start movement lands and where
one first exploration sample around it lands (mean and median over ``n_samples``
draws, failed throws counted apart). :func:`spread_matched_factor` finds the latent
factor whose median spread equals the parameter space's at its tuned step (log-log
interpolation over the measured factors), the second comparison the paper's question calls for: the latent space
with a step that moves the throw as much as the parameter space's.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["TuningConfig", "scaled_learning", "tune_steps", "landing_spread", "spread_matched_factor",
           "tuning_targets"]


@dataclass(frozen=True)
class TuningConfig:
    """Grid and budget of the step tuning, the same for every search space.

    Attributes
    ----------
    factors : tuple of float
        Multiples of each space's base step tried (geometric, so each space gets the same
        relative range around its base).
    n_runs, n_iterations : int
        Runs (one tuning target each) and roll-outs per run at every factor.
    reward : str or None
        Reward system tuned with (None: the setup's first, ``exact``).
    seed : int
        Tuning seed; must differ from the evaluation seed.
    spread_samples : int
        First exploration samples per factor and space for the landing spread.
    """

    factors: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0)
    n_runs: int = 8
    n_iterations: int = 20
    reward: str | None = None
    seed: int = 100
    spread_samples: int = 16

    def validate(self) -> "TuningConfig":
        if not self.factors or any(not (np.isfinite(f) and f > 0) for f in self.factors):
            raise ValueError(f"tuning factors must be positive numbers, got {list(self.factors)}")
        if list(self.factors) != sorted(set(self.factors)):
            raise ValueError(f"tuning factors must be distinct and increasing, got {list(self.factors)}")
        for name in ("n_runs", "n_iterations", "spread_samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"tuning seed must be a non-negative integer, got {self.seed!r}")
        return self

    def to_json(self) -> dict[str, Any]:
        return {"factors": [float(f) for f in self.factors], "n_runs": self.n_runs, "n_iterations": self.n_iterations,
                "reward": self.reward, "seed": self.seed, "spread_samples": self.spread_samples}


def scaled_learning(config, space: str, factor: float):
    """``config`` (a resolved LearningConfig) with the step of ``space`` scaled by ``factor``."""
    if space == "latent":
        return replace(config, sigma_latent=float(config.sigma_latent) * float(factor))
    if space == "cdmp":
        e = config.exploration
        return replace(config, exploration=replace(e, sigma={k: float(v) * factor for k, v in e.sigma.items()},
                                                   modes={k: float(v) * factor for k, v in e.modes.items()}))
    raise ValueError(f"search space must be 'latent' or 'cdmp', got {space!r}")


def step_of(config, space: str) -> Any:
    """The step a config gives ``space``, for the records."""
    if space == "latent":
        return {"sigma_latent": float(config.sigma_latent)}
    return {"sigma": dict(config.exploration.sigma), "modes": dict(config.exploration.modes)}


def tuning_targets(setup, learning, tuning: TuningConfig, avoid_queries, evaluation_targets, start=None,
                   reach_points=None) -> np.ndarray:
    """Tuning targets: drawn with the tuning seed, ``min_separation`` away from the evaluation's targets
    (``avoid_queries``, the collection's targets, are not avoided: module docstring)."""
    from kinpractice.experiments.latent_learn import draw_test_targets

    if int(tuning.seed) == int(learning.seed):
        raise ValueError(f"the tuning seed ({tuning.seed}) must differ from the evaluation seed ({learning.seed}) "
                         "so steps are never tuned on the reported runs")
    cfg = replace(learning, n_runs=tuning.n_runs, n_iterations=tuning.n_iterations, seed=int(tuning.seed))
    return draw_test_targets(setup, cfg, np.asarray(evaluation_targets, dtype=float), start, reach_points)


def _score(case: dict[str, Any]) -> dict[str, Any]:
    from kinpractice.latent.paired import censored_first_hits

    K = len(case["errors"][0])
    c = censored_first_hits(case["first_hit"], K)
    return {"mean_censored": float(c.mean()), "std_censored": float(c.std()),
            "runs_with_hit": int(sum(f is not None for f in case["first_hit"])),
            "failed_throws": int(sum(e is None for row in case["errors"] for e in row))}


def tune_steps(
    setup,
    kb,
    model,
    learning,
    tuning: TuningConfig,
    targets: np.ndarray,
    evaluation_targets: np.ndarray,
    spaces=("latent", "cdmp"),
    backend=None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    cache: Callable[[str, float], dict | None] | None = None,
    store: Callable[[str, float, dict], None] | None = None,
) -> dict[str, Any]:
    """Tune each space's step on ``targets`` by the procedure of the module docstring.

    ``learning`` is the resolved evaluation LearningConfig (its steps are the base steps);
    ``targets`` the tuning targets (:func:`tuning_targets`), checked to be disjoint from
    ``evaluation_targets``. ``cache(space, factor)`` / ``store(space, factor, case)`` keep
    finished grid points (resumption). Returns ``{"spaces": {space: {"grid": [...],
    "chosen_factor", "chosen_step"}}, "targets", "config", "evaluation_seed"}``.
    """
    from kinpractice.experiments.latent_learn import cached_case, run_case

    tuning = tuning.validate()
    if int(tuning.seed) == int(learning.seed):
        raise ValueError(f"the tuning seed ({tuning.seed}) must differ from the evaluation seed ({learning.seed})")
    targets = np.asarray(targets, dtype=float)
    ev = np.asarray(evaluation_targets, dtype=float)
    if len(ev) and len(targets):
        d = np.linalg.norm(setup.target_point(targets)[:, None, :] - setup.target_point(ev)[None, :, :], axis=-1)
        if d.min() < float(learning.min_separation):
            raise ValueError(f"a tuning target lies {d.min():.3g} {setup.point_unit} from an evaluation target, "
                             f"closer than min_separation {learning.min_separation}; tuning and evaluation "
                             "targets must be disjoint")
    reward = setup.reward(tuning.reward).name
    base = replace(learning, n_runs=len(targets), n_iterations=tuning.n_iterations, seed=int(tuning.seed))
    out: dict[str, Any] = {}
    for space in spaces:
        grid = []
        for f in tuning.factors:
            cfg = scaled_learning(base, space, f)
            case = cached_case(cache, store, (space, f), lambda: run_case(
                setup, space, reward, kb, targets, cfg, model=model, backend=backend, progress=progress))
            grid.append({"factor": float(f), "step": step_of(cfg, space), **_score(case)})
            logger.info("tuning %s x%.3g: %.2f roll-outs to first hit", space, f, grid[-1]["mean_censored"])
        best = min(grid, key=lambda g: (g["mean_censored"], g["failed_throws"], abs(np.log(g["factor"]))))
        out[space] = {"grid": grid, "chosen_factor": best["factor"], "chosen_step": best["step"],
                      "score": best["mean_censored"]}
    return {"spaces": out, "targets": targets.tolist(), "reward": reward, "config": tuning.to_json(),
            "evaluation_seed": int(learning.seed),
            "budget_rollouts_per_space": len(tuning.factors) * len(targets) * tuning.n_iterations}


def landing_spread(setup, kb, model, learning, space: str, factor: float, start, query, n_samples: int, seed: int,
                   backend=None) -> dict[str, Any]:
    """Mean landing shift of ``n_samples`` first exploration samples of ``space`` at ``factor`` (module docstring).

    Returns ``{"space", "factor", "mean_shift", "median_shift", "failed", "n"}`` (shifts in the setup's
    ``point_unit``; None when every sample failed or the task reports no outcome point).
    """
    from kinpractice.experiments.latent_learn import new_search
    from kinpractice.learn.backends import SerialBackend, rollout_seed

    cfg = scaled_learning(learning, space, factor)
    system = setup.reward(None)
    search = new_search(setup, space, start, cfg, 0, system, model=model)
    search.power.rng = np.random.default_rng(rollout_seed(seed, 9, 0 if space == "latent" else 1))
    origin = search.ask(1)[0]
    points = [origin]
    for _ in range(int(n_samples)):
        x = search.power.ask()  # a first sample: nothing told yet, so no decay
        points.append(x if search.box is None else np.clip(x, *search.box))
    jobs = [(setup.movement(search.decode(x)[0], start.layout), query, rollout_seed(seed, 10, i))
            for i, x in enumerate(points)]
    outcomes = (backend or SerialBackend()).map_execute(system.executor, jobs)
    pts = [None if o.failed else setup.outcome_point(o.measurements) for o in outcomes]
    shifts = [float(np.linalg.norm(np.asarray(p) - np.asarray(pts[0]))) for p in pts[1:]
              if p is not None and pts[0] is not None]
    return {"space": space, "factor": float(factor), "n": int(n_samples),
            "failed": int(sum(o.failed for o in outcomes[1:])),
            "mean_shift": float(np.mean(shifts)) if shifts else None,
            "median_shift": float(np.median(shifts)) if shifts else None}


def spread_matched_factor(latent_spreads: list[dict], target_shift: float, key: str = "median_shift") -> dict[str, Any]:
    """The latent factor whose landing shift ``key`` is ``target_shift``: log-log interpolation between the
    two neighbouring factors measured; outside their range, the nearest end (``clamped`` True).

    The median shift is the default: a throw that bounces off the robot or the basket rim lands
    far away by chance, and one such throw among a few samples would dominate the mean."""
    pts = sorted((s["factor"], s[key]) for s in latent_spreads if s.get(key))
    if not pts or target_shift is None or not target_shift > 0:
        raise ValueError("no landing spread to match: every spread sample failed or the task reports no landing")
    f = np.log([p[0] for p in pts])
    v = np.log([max(p[1], 1e-12) for p in pts])
    # The spread need not grow monotonically with the factor (the latent box clips large
    # steps), so interpolate along the increasing envelope.
    v = np.maximum.accumulate(v)
    t = np.log(target_shift)
    if t <= v[0]:
        return {"factor": float(np.exp(f[0])), "clamped": bool(t < v[0]), "target_shift": float(target_shift)}
    if t >= v[-1]:
        return {"factor": float(np.exp(f[-1])), "clamped": bool(t > v[-1]), "target_shift": float(target_shift)}
    i = int(np.searchsorted(v, t, side="left"))
    i = max(1, min(i, len(v) - 1))
    w = 0.0 if v[i] == v[i - 1] else (t - v[i - 1]) / (v[i] - v[i - 1])
    return {"factor": float(np.exp(f[i - 1] + w * (f[i] - f[i - 1]))), "clamped": False,
            "target_shift": float(target_shift)}
