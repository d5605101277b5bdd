"""Autonomous database expansion with a progress bar and a resumable run (structured-exploration paper, section III).

A thin layer over :func:`kinpractice.learn.expand_database`: it checks the
database and the options before anything is written, keeps the options of a
run in the database's state table (so that a rerun with other options is
refused instead of silently mixing two experiments), and shows a tqdm bar
(movement k of n, executions so far, last R).
"""

from __future__ import annotations

import json
import sys
from typing import Callable

from kinpractice.experiments.evaluation import make_generalizer

__all__ = ["practice", "as_stored", "check_practice_database", "options_key", "run_options"]


def options_key(run: str, task_name: str) -> str:
    """State key under which the options of practice run ``run`` are stored."""
    return f"{run}:{task_name}:options"


def as_stored(value):
    """``value`` as the state table gives it back (JSON: tuples become lists), so that stored and asked compare equal."""
    return json.loads(json.dumps(value))


def run_options(n_new: int, method: str, seed: int, cfg, generalizer_options: dict) -> dict:
    """The options a practice run is stored with and resumed only under (as JSON gives them back)."""
    options = {"n_new": int(n_new), "method": method, "seed": int(seed), "threshold": float(cfg.threshold),
               "max_executions": int(cfg.max_executions)}
    if generalizer_options:
        options["generalizer"] = as_stored(generalizer_options)
    return options


def check_practice_database(kb, task_name: str, method: str, options: dict | None = None) -> int:
    """Raise ValueError unless ``kb`` holds enough example movements of ``task_name`` to generalize from.

    ``options``: the generalizer's constructor arguments (``make_generalizer``).

    Returns the number of example movements (demonstrated and practised).
    """
    from kinpractice.learn import fit_generalizer

    n = kb.count(task_name, "demonstration") + kb.count(task_name, "practice")
    if n == 0:
        tasks = ", ".join(kb.tasks()) or "none"
        raise ValueError(
            f"{kb.path} holds no demonstrated movements of task {task_name!r} (tasks in it: {tasks}); "
            f"record them first, e.g. `kinpractice record {task_name} --out {kb.path}`"
        )
    # Fitting once here reports a database the generalizer cannot use before any state is written.
    fit_generalizer(make_generalizer(method, options), kb, task_name)
    return n


def practice(
    experiment,
    task,
    kb,
    n_new: int,
    *,
    method: str = "gpr",
    config=None,
    seed: int = 0,
    backend="process",
    workers: int | None = None,
    run: str = "practice",
    progress: bool | None = None,
    callback: Callable | None = None,
):
    """Add ``n_new`` practised movements of ``task`` to ``kb``; resumes an interrupted run.

    Parameters
    ----------
    experiment : TaskExperiment
        Gives the default search configuration of the task.
    task : Task
        The task to practise.
    kb : KnowledgeBase
        Holds the demonstrations; grows by the accepted movements.
    n_new : int
        New query points (uniformly spread, Sobol) to practise.
    method : {'gpr', 'lwr'}
        Generalization function of eq. 1.
    config : StructuredSearchConfig, optional
        Search hyperparameters; ``experiment.search_config()`` when None.
    seed : int
        Run seed (design and every search).
    backend : str or backend object
        'serial', 'process', 'ray' or an object with ``map_execute``.
    workers : int, optional
        Worker processes of a 'process' (or CPUs of a 'ray') backend.
    run : str
        Run name; the progress lives in the state table under ``"<run>:<task>"``.
    progress : bool, optional
        False: no progress report; otherwise a tqdm bar on stderr when it is a
        terminal, one log line at the start and the end when it is not
        (:class:`kinpractice.progress.Progress`).
    callback : callable, optional
        Called with every :class:`~kinpractice.learn.ExpansionProgress` after
        the bar is updated (the point is already committed: raising there,
        e.g. KeyboardInterrupt, interrupts the run without losing it).

    Returns
    -------
    ExpansionResult
    """
    from kinpractice.learn import expand_database, make_backend
    from kinpractice.progress import Progress

    if int(n_new) != n_new or n_new < 1:
        raise ValueError(f"the number of new movements must be a positive integer, got {n_new!r}")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"the run seed must be a non-negative integer, got {seed!r}")
    cfg = config if config is not None else experiment.search_config()
    cfg.validate()
    generalizer_options = experiment.generalizer_options(method)
    check_practice_database(kb, task.name, method, generalizer_options)
    options = run_options(n_new, method, seed, cfg, generalizer_options)
    key = options_key(run, task.name)
    recorded = kb.get_state(key)
    if recorded is not None and recorded != options:
        raise ValueError(
            f"{kb.path} holds an unfinished or finished practice run {run!r} of {task.name!r} with options "
            f"{recorded}; this call asks for {options}. Rerun with the same options to continue it, "
            "or choose another --run name"
        )
    state = kb.get_state(f"{run}:{task.name}") or {}
    done = int(state.get("next", 0))
    history = state.get("history", [])
    # The backend is made before the options are stored, so one that cannot start stores nothing.
    runner = make_backend(backend, workers) if isinstance(backend, str) else backend
    if recorded is None:
        try:
            kb.set_state(key, options)
        except BaseException:
            if isinstance(backend, str):
                runner.close()
            raise
    bar = Progress(total=int(n_new), initial=min(done, int(n_new)), desc=f"practice {task.name}", unit="movement",
                   enabled=progress is not False, file=sys.stderr)
    if history:
        bar.set_postfix_str(_postfix(int(state.get("total_executions", 0)), history[-1]["reward"],
                                     sum(e["accepted"] for e in history)))

    def on_point(p):
        bar.set_postfix_str(_postfix(p.total_executions, p.reward, p.added), refresh=False)
        bar.update(1)
        if callback is not None:
            callback(p)

    try:
        return expand_database(task, kb, make_generalizer(method, generalizer_options), int(n_new), config=cfg, seed=int(seed),
                               backend=runner, run=run, callback=on_point)
    finally:
        bar.close()
        if isinstance(backend, str):
            runner.close()


def _postfix(executions: int, reward: float, added: int) -> str:
    return f"executions {executions}, last R {reward:.3f}, accepted {added}"
