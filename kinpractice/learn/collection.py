"""The roll-out database of the autoencoder paper: PoWER learning at many targets, every roll-out stored.

The autoencoder paper, section 4: "we applied RL to learn [the task] at the
desired spot ... we recorded all the roll-outs and used them to make our
database". :class:`RolloutCollection` runs one learner per target (any ask/tell
search over the parameter vector, e.g.
:func:`kinpractice.latent.search.parameter_search`), ``iterations_per_target``
roll-outs each, and stores **every** roll-out (no weighting, no selection by
reward or iteration) in a :class:`~kinpractice.knowledge.KnowledgeBase`.

Determinism and resumption. The schedule of roll-outs is fixed by the settings
alone: targets are grouped into blocks of ``batch_targets``; inside a block the
targets advance in lockstep, one iteration per round (the roll-outs of a round
run in parallel on the backend). Roll-out ``i`` of the schedule is (block
``i // (B K)``, iteration ``(i mod B K) // B``, target ``B block + i mod B``)
for B targets per block and K iterations (:func:`collection_schedule`). The
caller draws target ``j`` and seeds its learner from ``j`` alone; the roll-out's
task seed is ``rollout_seed(seed, 3, j, k)``. A learner's state is a function of
its target's earlier roll-outs only, so on a rerun it is rebuilt once from the
database by replaying them in order (each replayed candidate is checked against
the stored one). Each roll-out is committed together with the count of roll-outs
done (``KnowledgeBase.add(..., state=)``), so a database interrupted at any
point holds a prefix of the schedule and a rerun continues it; collecting N
roll-outs in several runs gives the same database as collecting them at once.
"""

from __future__ import annotations

import logging
from typing import Any, Callable

import numpy as np

from kinpractice.knowledge import Movement
from kinpractice.learn.backends import SerialBackend, rollout_seed

logger = logging.getLogger(__name__)

__all__ = ["RolloutCollection", "collection_schedule", "collected_movements"]


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def collection_schedule(i: int, batch_targets: int, iterations_per_target: int) -> tuple[int, int]:
    """``(target index, iteration)`` of roll-out ``i`` of the schedule (module docstring)."""
    B, K = int(batch_targets), int(iterations_per_target)
    block, r = divmod(int(i), B * K)
    return block * B + r % B, r // B


def collected_movements(kb, task_name: str, state_key: str) -> list[Movement]:
    """The roll-outs of the collection ``state_key`` of ``task_name`` in ``kb``, in schedule order."""
    return [mv for mv in kb.movements(task_name, "rollout", with_trajectory=False)
            if mv.extra.get("experiment") == state_key]


class RolloutCollection:
    """Grow a roll-out database along a fixed schedule; resumable (module docstring).

    Parameters
    ----------
    kb : KnowledgeBase
        Opened for writing. Its state ``state_key`` holds ``settings`` and the
        count of roll-outs done; a database collected with other settings is refused.
    task_name : str
        ``Movement.task`` of the stored roll-outs.
    state_key : str
        Name of the collection's entry in the state table, also ``extra["experiment"]``
        of its roll-outs.
    settings : dict
        JSON of everything that decides the schedule (compared on a rerun).
    target : callable
        ``target(j) -> query`` of target ``j`` (a function of ``j`` alone).
    new_search : callable
        ``new_search(j, query) -> search``: a fresh ask/tell learner of target ``j``
        over the parameter vector (``ask(1)``, ``decode``, ``tell``; the first
        candidate is its start movement), seeded from ``j`` alone.
    to_movement : callable
        ``to_movement(theta) -> movement`` the executor runs (e.g. a DMP).
    layout : dict
        ``Movement.layout`` stored with every roll-out.
    executor : object with ``execute(movement, query, seed) -> Outcome``
        Picklable for a parallel backend.
    seed : int
        Run seed; roll-out ``(j, k)`` has the task seed ``rollout_seed(seed, 3, j, k)``.
    iterations_per_target, batch_targets : int
        Roll-outs per target; targets learned in lockstep.
    success : callable or None
        ``success(reward, measurements) -> bool`` for the counts of the summary.
    extra : dict or None
        Added to ``extra`` of every stored roll-out.
    """

    def __init__(self, kb, task_name: str, state_key: str, settings: dict[str, Any], *,
                 target: Callable[[int], np.ndarray], new_search: Callable[[int, np.ndarray], Any],
                 to_movement: Callable[[np.ndarray], Any], layout: dict[str, Any], executor, seed: int,
                 iterations_per_target: int, batch_targets: int,
                 success: Callable[[float, dict], bool] | None = None, extra: dict[str, Any] | None = None) -> None:
        self.kb, self.task_name, self.state_key, self.settings = kb, str(task_name), str(state_key), settings
        self.target, self.new_search, self.to_movement = target, new_search, to_movement
        self.layout, self.executor, self.seed = dict(layout), executor, int(seed)
        self.K = _positive_int(iterations_per_target, "iterations per target")
        self.B = _positive_int(batch_targets, "batch of targets")
        self.success = success
        self.extra = dict(extra or {})
        state = kb.get_state(self.state_key)
        if state is not None and (state.get("config") != settings or state.get("task") != self.task_name):
            raise ValueError(
                f"{kb.path} holds a collection of task {state.get('task')!r} made with other settings "
                f"({state.get('config')}); rerun with the same settings or use a new --db")
        self.done = 0 if state is None else int(state["done"])
        have = collected_movements(kb, self.task_name, self.state_key)
        if len(have) != self.done:
            raise ValueError(f"{kb.path} is inconsistent: its state counts {self.done} collected rollouts but it "
                             f"holds {len(have)}")
        if state is None:
            kb.set_state(self.state_key, self._state(0))
        self._queries: dict[int, np.ndarray] = {}
        self.searches: dict[int, Any] = {}
        # Resumption: each target's learner is rebuilt once by replaying its stored roll-outs in
        # order (ask, then tell what was executed), so its generator continues where it stopped.
        for mv in have:
            j = int(mv.extra["target_index"])
            search = self._search(j)
            asked = search.decode(search.ask(1))[0]
            if asked.shape != mv.parameters.shape or not np.allclose(asked, mv.parameters, rtol=1e-12, atol=1e-12):
                raise ValueError(f"{kb.path} is inconsistent: rollout {search.n_told} of target {j} is not the one "
                                 "its configuration draws")
            search.tell(mv.parameters[None], [float(mv.reward)])

    def _state(self, done: int) -> dict[str, Any]:
        return {"task": self.task_name, "config": self.settings, "done": int(done)}

    def _query(self, j: int) -> np.ndarray:
        if j not in self._queries:
            self._queries[j] = np.asarray(self.target(j), dtype=float)
        return self._queries[j]

    def _search(self, j: int):
        if j not in self.searches:
            self.searches[j] = self.new_search(j, self._query(j))
        return self.searches[j]

    def _round(self, n_rollouts: int) -> list[int]:
        """Schedule indices of the next round: the remaining targets of this block at this iteration."""
        j0, it = collection_schedule(self.done, self.B, self.K)
        idx = [self.done]
        while idx[-1] + 1 < n_rollouts:
            j, k = collection_schedule(idx[-1] + 1, self.B, self.K)
            if k != it or j <= j0:
                break
            idx.append(idx[-1] + 1)
        return idx

    def run(self, n_rollouts: int, backend=None, progress: Callable[[dict[str, Any]], None] | None = None,
            keep_trajectories: bool = False) -> dict[str, Any]:
        """Grow the collection to ``n_rollouts`` roll-outs in total (not the number to add).

        ``progress`` is called after each stored roll-out with ``{"done", "total",
        "target", "iteration", "reward", "failure", "measurements"}``. Without
        ``keep_trajectories`` only parameters, query, reward and measurements are stored.
        Returns ``{"done", "added", "targets", "hits", "failures"}`` over the whole collection.
        """
        n_rollouts = _positive_int(n_rollouts, "number of rollouts")
        backend = backend or SerialBackend()
        added = 0
        while self.done < n_rollouts:
            targets = [collection_schedule(i, self.B, self.K) for i in self._round(n_rollouts)]
            jobs, thetas = [], []
            for j, it in targets:
                search = self._search(j)
                if search.n_told != it:
                    raise ValueError(f"{self.kb.path} is inconsistent: target {j} has {search.n_told} rollouts, "
                                     f"expected {it}")
                theta = search.decode(search.ask(1))[0]
                thetas.append(theta)
                jobs.append((self.to_movement(theta), self._query(j), rollout_seed(self.seed, 3, j, it)))
            outcomes = backend.map_execute(self.executor, jobs)
            for (j, it), theta, (_, query, seed), outcome in zip(targets, thetas, jobs, outcomes):
                mv = Movement.from_outcome(self.task_name, query, theta, self.layout, outcome, source="rollout",
                                           seed=seed, extra={"experiment": self.state_key, "target_index": j,
                                                             "iteration": it, **self.extra})
                if not keep_trajectories:
                    mv.trajectory = {}
                self.done += 1
                self.kb.add(mv, state={self.state_key: self._state(self.done)})
                added += 1
                self.searches[j].tell(theta[None], [float(outcome.reward)])
                if progress is not None:
                    progress({"done": self.done, "total": n_rollouts, "target": j, "iteration": it,
                              "reward": float(outcome.reward), "failure": outcome.failure,
                              "measurements": dict(outcome.measurements)})
            logger.debug("collection %s: %d of %d rollouts", self.state_key, self.done, n_rollouts)
        return self.summary(added)

    def summary(self, added: int = 0) -> dict[str, Any]:
        movements = collected_movements(self.kb, self.task_name, self.state_key)
        success = self.success or (lambda reward, meas: bool(meas.get("hit", 0.0)))
        return {
            "done": self.done, "added": int(added), "targets": len({m.extra["target_index"] for m in movements}),
            "hits": int(sum(bool(success(float(m.reward or 0.0), m.measurements)) for m in movements)),
            "failures": int(sum("failure" in m.extra for m in movements)),
        }
