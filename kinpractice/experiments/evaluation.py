"""Generalization alone, without learning: execute ``G(q)`` at test queries (structured-exploration paper, Fig. 5).

"To evaluate the performance of generalization, we tested the accuracy of
generalization at in-between query points ... that do not exactly coincide
with the training query points." For every test query the generalizer
(fitted to the database) predicts a DMP, the task executes it once, and the
terminal reward and the task metrics (for pouring: filling error
|0.2 - m_g| and spill m_s, litres, from the sensor readings) are recorded.
"""

from __future__ import annotations

import numpy as np

from kinpractice.learn.backends import make_backend, rollout_seed
from kinpractice.tasks.base import load_queries_file

__all__ = ["evaluate_generalization", "evaluate_trials", "load_queries_file", "make_generalizer", "GENERALIZERS",
           "EVALUATION_SEED_KEY"]

#: Generalizer names of the command line.
GENERALIZERS = ("gpr", "lwr")

#: First entry of the seed key of evaluation rollouts, so they never share a
#: seed with the rollouts of an expansion run with the same run seed
#: (``rollout_seed(seed, k)`` there, with k < 2**20).
EVALUATION_SEED_KEY = 1 << 20


def make_generalizer(method: str, options: dict | None = None):
    """A fresh generalizer by name: 'gpr' (Forte et al. 2012, the paper's) or 'lwr' (Ude et al. 2010).

    ``options`` are keyword arguments of its constructor (a task's
    :meth:`~kinpractice.tasks.spec.TaskSpec.generalizer_options`); None: the library's defaults.
    """
    from kinpractice.generalize import GPRGeneralizer, LWRGeneralizer

    kwargs = dict(options or {})
    try:
        if method == "gpr":
            return GPRGeneralizer(**kwargs)
        if method == "lwr":
            return LWRGeneralizer(**kwargs)
    except TypeError as exc:
        raise ValueError(f"options {kwargs} do not fit the {method!r} generalizer: {exc}") from exc
    raise ValueError(f"unknown generalization method {method!r}; expected one of {', '.join(GENERALIZERS)}")


def _mean(values) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def evaluate_generalization(task, generalizer, queries, *, metrics=None, seed: int = 0, backend="serial") -> dict:
    """Execute the generalized movement ``G(q)`` once at every query.

    Parameters
    ----------
    task : Task
        The task; ``queries`` are checked against its query space.
    generalizer : Generalizer
        A fitted generalization function (structured-exploration paper eq. 1).
    queries : array_like (n, m)
        Test queries, task units.
    metrics : callable, optional
        ``metrics(outcome) -> dict of str -> float``: task metrics reported
        beside the reward (:meth:`TaskExperiment.metrics`).
    seed : int
        Run seed; rollout ``i`` has seed ``rollout_seed(seed, EVALUATION_SEED_KEY, i)``.
    backend : str or backend object
        Where rollouts run ('serial', 'process', 'ray' or an object with ``map_execute``).

    Returns
    -------
    dict
        ``{"queries": [{"query", "reward", <metrics>, "failure", "seed"}, ...],
        "mean": {"reward", <metrics>}, "rollouts": n}``. A failed rollout
        (``outcome.failure``) has reward 0 and no metrics (None); the means
        are over the rollouts that have the value.
    """
    space = task.query_space
    qs = np.atleast_2d(np.asarray(queries, dtype=float))
    qs = np.array([space.validate(q) for q in qs])
    jobs = [(generalizer.predict(q), q, rollout_seed(int(seed), EVALUATION_SEED_KEY, i)) for i, q in enumerate(qs)]
    own = isinstance(backend, str)
    runner = make_backend(backend) if own else backend
    try:
        outcomes = runner.map_execute(task, jobs)
    finally:
        if own:
            runner.close()
    rows = []
    names: list[str] = []
    for (_, q, s), out in zip(jobs, outcomes):
        row = {"query": [float(v) for v in q], "reward": float(out.reward)}
        values = {} if (out.failure is not None or metrics is None) else metrics(out)
        for k, v in values.items():
            if k not in names:
                names.append(k)
        row.update({k: float(v) for k, v in values.items()})
        row["failure"] = out.failure
        row["seed"] = int(s)
        rows.append(row)
    for row in rows:
        for k in names:
            row.setdefault(k, None)
    mean = {"reward": _mean(r["reward"] for r in rows)}
    mean.update({k: _mean(r[k] for r in rows) for k in names})
    return {"queries": rows, "mean": mean, "rollouts": len(rows), "failures": sum(r["failure"] is not None for r in rows)}


def evaluate_trials(task, generalizer, queries, *, seeds, metrics=None, backend="serial") -> dict:
    """:func:`evaluate_generalization` once per run seed in ``seeds``: every trial draws its own world.

    With a task whose trials vary (pouring's glass position, liquid and grasp), one execution per
    test query measures a spill or a fill error of that trial; the mean over trials estimates what
    the generalized movements give on average.

    Returns
    -------
    dict
        ``{"trials": [<evaluate_generalization result> + {"seed"}, ...], "over_trials": {"mean": {...},
        "std": {...}}}``: the mean and sample std over the trials of each trial's mean (std 0 for one
        trial); a quantity no rollout of a trial has (every rollout failed) is left out of that trial.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must name at least one run seed")
    trials = [{"seed": s, **evaluate_generalization(task, generalizer, queries, metrics=metrics, seed=s,
                                                    backend=backend)} for s in seeds]
    mean, std = spread_over_trials([t["mean"] for t in trials])
    std = {k: 0.0 if v is None and mean[k] is not None else v for k, v in std.items()}
    return {"trials": trials, "over_trials": {"mean": mean, "std": std}}


def spread_over_trials(per_trial: list) -> tuple[dict, dict]:
    """The mean and sample std over trials of each quantity in the first trial's means.

    ``per_trial``: one dict of means per trial. A trial without a quantity (every rollout failed)
    is left out of it; the std is None with fewer than two trials holding it.
    """
    mean, std = {}, {}
    for k in per_trial[0]:
        values = [t[k] for t in per_trial if t.get(k) is not None]
        mean[k] = float(np.mean(values)) if values else None
        std[k] = float(np.std(values, ddof=1)) if len(values) > 1 else None
    return mean, std
