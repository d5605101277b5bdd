"""Autonomous expansion of the knowledge database (structured-exploration paper, section III).

"We systematically add new, uniformly distributed queries to the database and
determine the associated movements using the structured reinforcement
learning approach." The loop:

1. Design: a scrambled Sobol sequence (``scipy.stats.qmc``, seeded) over the
   task's query space, skipping points closer than ``min_distance``
   (normalized units) to a query already in the database; the first
   ``n_new`` points are the design. It is computed once and stored.
2. For design point ``k`` (in the design's order, or where the generalizer is
   most certain first, ``StructuredSearchConfig.order``): fit the generalizer to the database, run the
   structured search (:func:`structured_search`) with the seed
   ``rollout_seed(seed, k)``; if it is accepted (``R >= threshold``) add the
   movement with ``source="practice"``.
3. Repeat until every design point is done.

Resumable: the progress (design, next point, counts) lives in the
database's state table under ``"<run>:<task name>"`` and is committed in the
same transaction as each added movement (or alone for a rejected point). A
run killed at any moment and started again with the same arguments continues
at the first unfinished point and ends with the same database as an
uninterrupted run, because every point's search depends only on the
database contents before it and its own seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy.stats import qmc

from kinpractice.knowledge import KnowledgeBase, Movement, dmp_from_movement, dmp_layout
from kinpractice.learn.backends import make_backend, rollout_seed
from kinpractice.learn.structured import SearchResult, StructuredSearchConfig, structured_search

__all__ = [
    "ExpansionProgress",
    "ExpansionResult",
    "design_queries",
    "dmp_layout",
    "dmp_from_movement",
    "expand_database",
    "fit_generalizer",
    "planned_design",
]

#: Sources the generalizer learns from (roll-outs kept for other studies are not examples).
EXAMPLE_SOURCES = ("demonstration", "practice")


def fit_generalizer(generalizer, kb: KnowledgeBase, task_name: str):
    """Fit ``generalizer`` to the demonstrated and practised movements of ``task_name`` in ``kb``."""
    movements = [mv for mv in kb.movements(task_name, with_trajectory=False) if mv.source in EXAMPLE_SOURCES]
    if not movements:
        raise ValueError(f"the knowledge database {kb.path} has no demonstrated movements of task {task_name!r}")
    queries = np.array([mv.query for mv in movements])
    return generalizer.fit(queries, [dmp_from_movement(mv) for mv in movements])


def design_queries(query_space, n_new: int, existing, seed: int, min_distance: float = 0.05) -> np.ndarray:
    """``n_new`` query points spread uniformly over the query space (task units), shape (n, m).

    Points of a scrambled Sobol sequence (seeded) in the unit cube, in
    sequence order, skipping any closer than ``min_distance`` (Euclidean, in
    normalized units) to an ``existing`` query. Fewer than ``n_new`` points
    are returned only if the space is that crowded.
    """
    if int(n_new) != n_new or n_new < 0:
        raise ValueError(f"n_new must be a non-negative integer, got {n_new!r}")
    if not (min_distance >= 0):
        raise ValueError(f"min_distance must be >= 0 (normalized query units), got {min_distance!r}")
    m = query_space.dim
    ex = np.asarray(existing, dtype=float).reshape(-1, m)
    ex_unit = query_space.normalize(ex) if ex.size else ex
    sobol = qmc.Sobol(d=m, scramble=True, seed=np.random.default_rng(np.random.SeedSequence(int(seed))))
    n_candidates = 1 << max(4, int(np.ceil(np.log2(max(8 * int(n_new), 16)))))
    candidates = sobol.random_base2(int(np.log2(n_candidates)))
    chosen: list[np.ndarray] = []
    for c in candidates:
        if len(chosen) == n_new:
            break
        if ex_unit.size and np.min(np.linalg.norm(ex_unit - c, axis=1)) < min_distance:
            continue
        chosen.append(c)
    return query_space.denormalize(np.array(chosen).reshape(-1, m))


def planned_design(task, kb: KnowledgeBase, n_new: int, seed: int, min_distance: float = 0.05,
                   run: str = "expansion") -> np.ndarray:
    """The design points an :func:`expand_database` run with these arguments practises (task units).

    The stored design when the run has started, else the one it will draw
    from the database's queries now; lets an experiment keep its test
    queries away from the points that will be practised before practice.
    """
    state = kb.get_state(f"{run}:{task.name}")
    if state is not None and "design" in state:
        return np.array(state["design"], dtype=float).reshape(-1, task.query_space.dim)
    return design_queries(task.query_space, n_new, kb.queries(task.name), seed, min_distance)


@dataclass
class ExpansionProgress:
    """Reported to the progress callback after every design point.

    Attributes
    ----------
    index : int
        Design point just finished (0-based index into the design; with
        ``order="certain-first"`` not the count of points done, see ``done``).
    total : int
        Number of design points.
    query : ndarray (m,)
        The point (task units).
    accepted : bool
        Its movement reached the threshold and was added.
    reward : float
        Reward of its best movement.
    executions : int
        Task executions of its search.
    total_executions : int
        Executions of the whole run so far (resumed parts included).
    added : int
        Movements added so far.
    done : int
        Design points finished so far, this one included.
    """

    index: int
    total: int
    query: np.ndarray
    accepted: bool
    reward: float
    executions: int
    total_executions: int
    added: int
    done: int = 0


@dataclass
class ExpansionResult:
    """Summary of an expansion run.

    Attributes
    ----------
    design : ndarray (n, m)
        The design points (task units).
    history : list of dict
        Per design point: ``index``, ``query``, ``accepted``, ``reward``,
        ``executions``, ``movement_id`` (None when rejected).
    added_ids : list of int
        Database ids of the added movements.
    total_executions : int
        Task executions of the whole run.
    resumed_at : int
        Design point the call started at (0 for a fresh run).
    """

    design: np.ndarray
    history: list = field(default_factory=list)
    added_ids: list = field(default_factory=list)
    total_executions: int = 0
    resumed_at: int = 0


def _next_point(query_space, design: np.ndarray, done: set, known, order: str, generalizer=None) -> int:
    """Index of the design point to practise next (``StructuredSearchConfig.order``).

    "sequence": the first unfinished one. "certain-first": the unfinished one
    where the fitted generalizer's relative predictive std is smallest (for
    one without a predictive distribution, LWR: the one nearest, Euclidean in
    normalized units, to a query in the database); ties go to the earlier
    point. Depends only on the database and the finished points, so a resumed
    run picks the same points as an uninterrupted one.
    """
    left = [k for k in range(design.shape[0]) if k not in done]
    if order == "sequence" or len(left) == 1:
        return left[0]
    spread = None if generalizer is None else generalizer.relative_std(design[left])
    if spread is None:
        known = np.asarray(known, dtype=float).reshape(-1, design.shape[1])
        if known.size == 0:
            return left[0]
        unit_known = query_space.normalize(known)
        unit_left = query_space.normalize(design[left])
        spread = np.min(np.linalg.norm(unit_left[:, None, :] - unit_known[None, :, :], axis=2), axis=1)
    return left[int(np.argmin(np.asarray(spread, dtype=float)))]


def _measurements(outcome) -> dict:
    out = {}
    for key, value in dict(outcome.measurements).items():
        if isinstance(value, (int, float, np.integer, np.floating)) and np.isfinite(value):
            out[str(key)] = float(value)
    return out


def _trajectory(outcome) -> dict:
    out = {}
    for key, value in dict(outcome.trajectory).items():
        arr = np.asarray(value)
        if arr.dtype.kind in "biuf":
            out[str(key)] = arr
    return out


def expand_database(
    task,
    kb: KnowledgeBase,
    generalizer,
    n_new: int,
    *,
    config: StructuredSearchConfig | None = None,
    seed: int = 0,
    backend: Any = "process",
    min_distance: float = 0.05,
    run: str = "expansion",
    callback: Callable[[ExpansionProgress], None] | None = None,
) -> ExpansionResult:
    """Grow the database of ``task`` with ``n_new`` practised movements (structured-exploration paper, section III).

    Parameters
    ----------
    task : Task
        The task to practise.
    kb : KnowledgeBase
        Database holding the demonstrations; practised movements are added here.
    generalizer : Generalizer
        GPR or LWR instance; refitted to the database before every design point.
    n_new : int
        Number of design points (new queries) to practise.
    config : StructuredSearchConfig, optional
        Hyperparameters of every search.
    seed : int
        Run seed: fixes the design and every point's search seed.
    backend : str or backend object, default 'process'
        Where rollouts run ('serial', 'process', 'ray' or an object with
        ``map_execute``). One created from a name is closed at the end.
    min_distance : float
        Design points nearer than this (normalized units) to an existing query are skipped.
    run : str
        Name of the run; the state is kept under ``"<run>:<task.name>"``. A
        second expansion of the same database needs another name.
    callback : callable, optional
        Called with an :class:`ExpansionProgress` after every design point
        (after the point is committed, so an exception raised there
        interrupts the run without losing it).

    Returns
    -------
    ExpansionResult

    Raises
    ------
    ValueError
        The state under ``run`` was written with other arguments (seed,
        n_new, min_distance), or the database has no movements of the task.
    """
    cfg = config or StructuredSearchConfig()
    cfg.validate()
    key = f"{run}:{task.name}"
    state = kb.get_state(key)
    params = {"seed": int(seed), "n_new": int(n_new), "min_distance": float(min_distance), "order": cfg.order}
    if state is None:
        existing = kb.queries(task.name)
        design = design_queries(task.query_space, n_new, existing, seed, min_distance)
        state = {**params, "design": design.tolist(), "next": 0, "total_executions": 0, "history": []}
        kb.set_state(key, state)
    else:
        # A state written before the order was recorded practised in the design's order.
        recorded = {k: state.get(k, "sequence" if k == "order" else None) for k in params}
        if recorded != params:
            raise ValueError(
                f"the database already holds an expansion run {run!r} of task {task.name!r} with {recorded}; "
                f"this call asks for {params}. Resume with the same arguments or pass another run name"
            )
    design = np.array(state["design"], dtype=float).reshape(-1, task.query_space.dim)
    result = ExpansionResult(design=design, resumed_at=int(state["next"]))
    own_backend = isinstance(backend, str)
    runner = make_backend(backend) if own_backend else backend
    if not hasattr(runner, "map_execute"):
        raise ValueError(f"backend must be a name ('serial', 'process', 'ray') or an object with map_execute, got {backend!r}")
    try:
        stale = True
        while int(state["next"]) < design.shape[0]:
            if stale:  # the database changed (or this run just started): refit G
                fit_generalizer(generalizer, kb, task.name)
            done = {int(e["index"]) for e in state["history"]}
            k = _next_point(task.query_space, design, done, kb.queries(task.name), cfg.order, generalizer)
            search_seed = rollout_seed(int(seed), k)
            found: SearchResult = structured_search(
                task, generalizer, design[k], config=cfg, seed=search_seed, backend=runner
            )
            state = dict(state)
            state["next"] = int(state["next"]) + 1
            state["total_executions"] = int(state["total_executions"]) + found.executions
            entry = {
                "index": k,
                "query": design[k].tolist(),
                "accepted": bool(found.accepted),
                "reward": float(found.reward),
                "executions": int(found.executions),
                "jerk": float(found.jerk),
                "jerk_limit": float(found.jerk_limit),
                "reference_rms_rad": float(found.reference_rms_rad),
                "shape_rejections": int(found.shape_rejections),
                "exploration_scale": float(found.exploration_scale),
                "evaluation_rewards": [float(r) for r in found.evaluation_rewards],
            }
            state["history"] = state["history"] + [entry]
            stale = found.accepted
            if found.accepted:
                movement = Movement(
                    task=task.name,
                    query=design[k],
                    parameters=found.movement.to_vector(),
                    layout=dmp_layout(found.movement),
                    trajectory=_trajectory(found.outcome),
                    source="practice",
                    reward=float(found.reward),
                    measurements=_measurements(found.outcome),
                    seed=int(found.rollout_seed),
                    extra={
                        "executions": int(found.executions),
                        "query_found": found.query_found.tolist(),
                        "search_seed": int(search_seed),
                        "design_index": k,
                        "run": run,
                        "rewards": [float(r) for r in found.rewards],
                    },
                )
                # One transaction: the movement and the progress that counts it.
                kb.add(movement, state={key: state})
            else:
                kb.set_state(key, state)
            if callback is not None:
                callback(
                    ExpansionProgress(
                        index=k,
                        total=design.shape[0],
                        query=design[k].copy(),
                        accepted=bool(found.accepted),
                        reward=float(found.reward),
                        executions=int(found.executions),
                        total_executions=int(state["total_executions"]),
                        added=sum(1 for e in state["history"] if e["accepted"]),
                        done=len(state["history"]),
                    )
                )
    finally:
        if own_backend:
            runner.close()
    ids = {
        mv.extra.get("design_index"): mv.id
        for mv in kb.movements(task.name, source="practice", with_trajectory=False)
        if mv.extra.get("run") == run
    }
    result.history = [{**e, "movement_id": ids.get(e["index"])} for e in state["history"]]
    result.added_ids = [ids[e["index"]] for e in state["history"] if e["accepted"] and e["index"] in ids]
    result.total_executions = int(state["total_executions"])
    return result
