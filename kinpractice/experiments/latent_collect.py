"""The roll-out database of the autoencoder paper on any task with a :class:`~kinpractice.latent.setup.LatentSetup`.

The autoencoder paper, section 4: "we applied RL to learn throwing at the
desired spot ... we recorded all the roll-outs and used them to make our
database". PoWER in the task's parameter space learns to succeed at targets
drawn from a box of the query space, ``iterations_per_target`` roll-outs each,
each target's learner starting from the task's start movement at that target;
**every** roll-out is stored. Roll-out k of a target executes
``theta_k = mean + decay^k M eps`` (eps ~ N(0, I), the first at the start
movement itself; M from the setup's exploration) and PoWER's mean is the
reward-weighted average of its ``n_best`` best roll-outs so far (Kober & Peters
2011). The loop, its schedule and its resumption are
:class:`kinpractice.learn.collection.RolloutCollection`'s; the learners are
:func:`kinpractice.latent.search.parameter_search`.

Seeds: target ``j`` is drawn from ``rollout_seed(seed, 1, j)``, its learner's
exploration noise from ``rollout_seed(seed, 2, j)``, and roll-out k's task seed
is ``rollout_seed(seed, 3, j, k)``.

Each task's setup names its exploration defaults. The throwing collection explores with
generic Gaussian noise over the whole throw vector (with the arm in the physics, 1.3 % of
the throws fail); the two hand-designed arm modes (shoulder yaw, elbow amplitude) remain the
named option ``arm_modes`` (``--exploration arm_modes``), under which every stored throw is
the start throw plus a combination of two directions, so the structure an autoencoder finds
is largely the structure this exploration put into the database.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from kinpractice.latent.setup import ExplorationConfig

__all__ = ["COLLECT_STATE", "CollectConfig", "collect_rollouts", "collected_vectors", "collected_outcome_points",
           "collection_convergence", "collected_groups", "failure_kind", "collect_targets", "target_box", "start_movement", "check_box"]

#: Name of the collection's entry in the database's state table and ``extra["experiment"]`` of its roll-outs.
COLLECT_STATE = "latent_collect"


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _box_json(box):
    return None if box is None else [float(v) for v in box]


@dataclass(frozen=True)
class CollectConfig:
    """Settings of the roll-out collection (stored in the database; a rerun must use the same).

    Attributes
    ----------
    seed : int
        Run seed of targets, exploration noise and roll-out seeds.
    iterations_per_target : int
        PoWER roll-outs per target, the first at the start movement.
    batch_targets : int
        Targets learned in lockstep; their roll-outs of one iteration run in parallel.
    exploration : ExplorationConfig or None
        PoWER's exploration and update settings; None: the task's default (its
        setup's :meth:`~kinpractice.latent.setup.LatentSetup.exploration`).
    target_low, target_high : tuple of float or None
        Box of the targets in query units (inside the query space); None: the
        setup's default box (for throwing: around where the start throw lands).
    reward : str or None
        Reward system PoWER learns with while collecting (None: the setup's first, ``exact``).
    """

    seed: int = 0
    iterations_per_target: int = 20
    batch_targets: int = 8
    exploration: ExplorationConfig | None = None
    target_low: tuple[float, ...] | None = None
    target_high: tuple[float, ...] | None = None
    reward: str | None = None

    def resolved(self, setup) -> "CollectConfig":
        """This config with the task's defaults filled in, checked (ValueError naming the first bad setting)."""
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        _positive_int(self.iterations_per_target, "iterations per target")
        _positive_int(self.batch_targets, "batch of targets")
        exploration = self.exploration if self.exploration is not None else setup.exploration()
        if not isinstance(exploration, ExplorationConfig):
            raise ValueError(f"exploration must be an ExplorationConfig, got {type(exploration).__name__}")
        exploration.validate()
        reward = setup.reward(self.reward).name
        check_box(setup.task, self.target_low, self.target_high)
        return CollectConfig(int(self.seed), int(self.iterations_per_target), int(self.batch_targets), exploration,
                             self.target_low, self.target_high, reward)

    def to_json(self) -> dict[str, Any]:
        return {"seed": self.seed, "iterations_per_target": self.iterations_per_target,
                "batch_targets": self.batch_targets,
                "exploration": None if self.exploration is None else self.exploration.to_json(),
                "target_low": _box_json(self.target_low), "target_high": _box_json(self.target_high),
                "reward": self.reward}


def check_box(task, low, high) -> None:
    """ValueError unless each given bound is finite, low < high and inside ``task``'s query space."""
    qs = task.query_space
    qlo, qhi = np.asarray(qs.low, dtype=float), np.asarray(qs.high, dtype=float)
    units = getattr(qs, "units", ("",) * qs.dim)
    names = getattr(qs, "names", tuple(f"q{i}" for i in range(qs.dim)))
    bounds = {}
    for which, box in (("low", low), ("high", high)):
        if box is None:
            continue
        try:
            b = np.array([float(v) for v in box])
        except (TypeError, ValueError):
            raise ValueError(f"target {which} bound must be {qs.dim} numbers, got {box!r}") from None
        if b.shape != (qs.dim,) or not np.all(np.isfinite(b)):
            raise ValueError(f"target {which} bound must be {qs.dim} finite numbers ({', '.join(names)}), got {box!r}")
        bounds[which] = b
    lo, hi = bounds.get("low", qlo), bounds.get("high", qhi)
    for i in range(qs.dim):
        if not lo[i] < hi[i]:
            raise ValueError(f"target {names[i]} range must be two finite numbers low < high, got "
                             f"[{lo[i]:g}, {hi[i]:g}]")
        if lo[i] < qlo[i] - 1e-12 or hi[i] > qhi[i] + 1e-12:
            raise ValueError(f"target {names[i]} range [{lo[i]:g}, {hi[i]:g}] {units[i]} leaves the task's query "
                             f"space [{qlo[i]:g}, {qhi[i]:g}] {units[i]}")


def target_box(setup, low=None, high=None, start=None) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of the target box in query units: the given bounds, else the setup's default box
    around ``start`` (a :class:`~kinpractice.latent.setup.StartMovement` or None)."""
    check_box(setup.task, low, high)
    qs = setup.task.query_space
    qlo, qhi = np.asarray(qs.low, dtype=float), np.asarray(qs.high, dtype=float)
    dlo, dhi = (np.asarray(b, dtype=float).copy() for b in setup.target_box(setup, start))
    lo = dlo if low is None else np.array([float(v) for v in low])
    hi = dhi if high is None else np.array([float(v) for v in high])
    if np.any(hi - lo <= 1e-6 * (qhi - qlo)):
        raise ValueError(f"the target box {lo.tolist()} / {hi.tolist()} is empty; the start movement's outcome lies "
                         "outside the query space: give the target bounds explicitly")
    return lo, hi


def collect_targets(setup, config: CollectConfig, n_targets: int, start=None) -> np.ndarray:
    """Queries (n_targets, m) of the collection's targets 0..n-1 in :func:`target_box`."""
    lo, hi = target_box(setup, config.target_low, config.target_high, start)
    return np.array([_target(lo, hi, config.seed, j) for j in range(n_targets)]).reshape(n_targets, lo.size)


def _target(lo: np.ndarray, hi: np.ndarray, seed: int, j: int) -> np.ndarray:
    """Target ``j``: uniform in the box, drawn from ``rollout_seed(seed, 1, j)`` alone."""
    from kinpractice.learn.backends import rollout_seed

    return lo + np.random.default_rng(rollout_seed(seed, 1, j)).uniform(size=lo.size) * (hi - lo)


def start_movement(setup, kb, seed: int = 0):
    """The task's reference start movement (``setup.start(kb, None, seed)``), stored in ``kb`` if it demonstrates it."""
    return setup.start(kb, None, seed)


def collect_rollouts(
    setup,
    kb,
    n_rollouts: int,
    config: CollectConfig = CollectConfig(),
    backend=None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    keep_trajectories: bool = False,
) -> dict[str, Any]:
    """Grow the collection of ``setup``'s task in ``kb`` to ``n_rollouts`` roll-outs; resumable.

    Parameters
    ----------
    setup : LatentSetup
    kb : KnowledgeBase
        Opened for writing. Its state ``latent_collect`` holds the configuration
        and the count; a database collected with another configuration is refused.
    n_rollouts : int
        Total roll-outs wanted in the database (not the number to add).
    backend : object with ``map_execute`` or None
        Where roll-outs run (:func:`kinpractice.learn.make_backend`); None runs them in this process.
    progress : callable or None
        Called after each stored roll-out (:meth:`RolloutCollection.run`).
    keep_trajectories : bool
        Store the executed trajectories too (large).

    Returns
    -------
    dict
        ``{"done", "added", "targets", "hits", "failures"}`` over the whole collection
        (hits: roll-outs the setup calls a success).
    """
    from kinpractice.learn.backends import rollout_seed
    from kinpractice.learn.collection import RolloutCollection
    from kinpractice.latent.search import parameter_search

    n_rollouts = _positive_int(n_rollouts, "number of rollouts")
    config = config.resolved(setup)
    explore = config.exploration
    reference = start_movement(setup, kb, seed=config.seed)
    reward = setup.reward(config.reward)
    lo, hi = target_box(setup, config.target_low, config.target_high, reference)
    noise_cache: dict[bytes, np.ndarray] = {}

    def target(j: int) -> np.ndarray:
        return _target(lo, hi, config.seed, j)

    def new_search(j: int, query):
        start = setup.start(kb, query, config.seed)
        key = start.theta.tobytes()
        if key not in noise_cache:  # one exploration matrix per start movement (throwing: one for all)
            noise_cache[key] = setup.noise_matrix(start.theta, start.layout, explore)
        return parameter_search(start.theta, noise_cache[key], n_best=explore.n_best, decay=explore.decay,
                                rng=np.random.default_rng(rollout_seed(config.seed, 2, j)))

    collection = RolloutCollection(
        kb, setup.name, COLLECT_STATE, config.to_json(), target=target, new_search=new_search,
        to_movement=lambda theta: setup.movement(theta, reference.layout), layout=reference.layout,
        executor=reward.executor, seed=config.seed, iterations_per_target=config.iterations_per_target,
        batch_targets=config.batch_targets, success=setup.success, extra={"reward_system": reward.name})
    return collection.run(n_rollouts, backend=backend, progress=progress, keep_trajectories=keep_trajectories)


def _collected(kb, task_name: str) -> list:
    from kinpractice.learn.collection import collected_movements

    return collected_movements(kb, task_name, COLLECT_STATE)


def collected_vectors(kb, task_name: str) -> tuple[np.ndarray, np.ndarray, dict]:
    """``(thetas (n, D), queries (n, m), layout)`` of the collection in ``kb``, in schedule order."""
    movements = _collected(kb, task_name)
    if not movements:
        raise ValueError(f"{kb.path} holds no collected {task_name!r} rollouts; run `kinpractice latent collect` "
                         "first")
    layouts = {repr(sorted(m.layout.items())) for m in movements}
    if len(layouts) != 1:
        raise ValueError(f"the collected rollouts in {kb.path} do not share one layout ({len(layouts)} found)")
    return (np.array([m.parameters for m in movements]), np.array([m.query for m in movements]),
            dict(movements[0].layout))


def collected_outcome_points(setup, kb) -> np.ndarray:
    """Outcome points (n, k) of the collection (setup's ``outcome_point``; NaN where unknown or failed)."""
    pts = []
    for m in _collected(kb, setup.name):
        p = None if "failure" in m.extra else setup.outcome_point(m.measurements)
        pts.append(p)
    k = next((len(p) for p in pts if p is not None), 0)
    if k == 0:  # the task reports no outcome point (pouring): nothing to place test targets by
        return np.zeros((len(pts), 0))
    return np.array([np.full(k, np.nan) if p is None else np.asarray(p, dtype=float) for p in pts]).reshape(-1, k)


def failure_kind(reason: str) -> str:
    """The kind of a failure reason: its text up to the first digit, colon or parenthesis, so
    reasons that differ only in their numbers (which joint, by how much) count together."""
    import re

    head = re.split(r"[0-9:(=]", str(reason), maxsplit=1)[0].strip(" ,;.-")
    return head or str(reason)


def collection_convergence(setup, kb, must_learn_error: float = 0.2) -> dict[str, Any]:
    """How the collection's PoWER fared per target: did it learn to succeed there?

    A target counts as *learned* when a roll-out succeeded within its budget and its first,
    unmodified roll-out missed by more than ``must_learn_error`` (the setup's error unit): a
    target the start movement already reaches teaches nothing about learning.

    Returns ``{"targets": [{"target", "query", "rollouts", "hits", "first_hit", "hits_last_5",
    "start_error", "best_error", "last_error", "failures", "must_learn"}], "targets_with_hit",
    "targets_hit_in_last_5", "must_learn_error", "targets_to_learn", "targets_learned",
    "n_targets", "rollouts", "hits", "failures", "failure_fraction", "failures_by_reason",
    "error_unit"}`` (errors in the setup's unit, None for a failed roll-out; ``first_hit``
    1-based; a target whose first roll-out failed must be learned).
    """
    by: dict[int, list] = {}
    for m in _collected(kb, setup.name):
        by.setdefault(int(m.extra["target_index"]), []).append(m)
    rows = []
    reasons: dict[str, int] = {}
    for j, ms in sorted(by.items()):
        hits = [bool(setup.success(float(m.reward or 0.0), m.measurements)) and "failure" not in m.extra for m in ms]
        errs = [None if "failure" in m.extra else setup.error(m.measurements) for m in ms]
        ok = [e for e in errs if e is not None]
        for m in ms:
            if "failure" in m.extra:
                kind = failure_kind(m.extra["failure"])
                reasons[kind] = reasons.get(kind, 0) + 1
        must = errs[0] is None or errs[0] > must_learn_error
        rows.append({"target": j, "query": [float(v) for v in ms[0].query], "rollouts": len(ms), "hits": sum(hits),
                     "first_hit": hits.index(True) + 1 if any(hits) else None, "hits_last_5": sum(hits[-5:]),
                     "start_error": errs[0], "best_error": min(ok) if ok else None, "last_error": errs[-1],
                     "failures": sum("failure" in m.extra for m in ms), "must_learn": bool(must)})
    n_roll = sum(r["rollouts"] for r in rows)
    n_fail = sum(r["failures"] for r in rows)
    return {"targets": rows, "n_targets": len(rows), "error_unit": setup.error_unit,
            "targets_with_hit": sum(r["first_hit"] is not None for r in rows),
            "targets_hit_in_last_5": sum(r["hits_last_5"] > 0 for r in rows),
            "must_learn_error": float(must_learn_error),
            "targets_to_learn": sum(r["must_learn"] for r in rows),
            "targets_learned": sum(r["must_learn"] and r["first_hit"] is not None for r in rows),
            "rollouts": n_roll, "hits": sum(r["hits"] for r in rows), "failures": n_fail,
            "failure_fraction": n_fail / n_roll if n_roll else 0.0,
            "failures_by_reason": dict(sorted(reasons.items(), key=lambda kv: -kv[1]))}


def collected_groups(kb, task_name: str) -> np.ndarray:
    """Target index (n,) of each collected roll-out, in schedule order (the study's groups)."""
    return np.array([int(m.extra["target_index"]) for m in _collected(kb, task_name)], dtype=int)
