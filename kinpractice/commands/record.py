"""``kinpractice record TASK --out DB``: the scripted teacher demonstrates, the movements go to a knowledge database.

Any registered task (:mod:`kinpractice.tasks.registry`): its spec says where
the teacher demonstrates (``demonstration_queries``) and how (``demonstrate``).
Resumable: queries already demonstrated in ``--out`` are skipped.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kinpractice.commands._output import FILE_RULE, check_seed, output_file
from kinpractice.commands._tasks import add_backend_options, add_task_argument, check_workers, spec_of
from kinpractice.commands.practice import add_sensor_option, apply_sensor_option


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "record", help="record scripted demonstrations into a knowledge database",
        description="The task's scripted teacher demonstrates at every demonstration query (the task's own, or "
        "those of --queries); each demonstration is fitted as a movement primitive, replayed once and stored with "
        "its reward. Queries already demonstrated in the database are skipped.",
    )
    add_task_argument(p, "record")
    p.add_argument("--out", type=Path, required=True, help=f"knowledge database file (SQLite), created if missing ({FILE_RULE})")
    p.add_argument("--queries", type=Path, default=None, metavar="FILE",
                   help="JSON list of queries in the task's units; default: the task's demonstration queries")
    p.add_argument("--seed", type=int, default=0, help="seed of the first demonstration (default 0)")
    add_backend_options(p, default="serial")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_sensor_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from kinpractice.experiments.console import stdout_to_stderr
    from kinpractice.experiments.demonstrations import record_demonstrations
    from kinpractice.knowledge import KnowledgeBase
    from kinpractice.learn import make_backend
    from kinpractice.tasks.base import load_queries_file

    spec = spec_of(args)
    apply_sensor_option(spec, args)
    check_workers(args)
    check_seed(args.seed)
    task = spec.make_task()
    queries = None
    if args.queries is not None:
        queries = load_queries_file(args.queries, task.query_space, check=getattr(task, "check_query", None))
    out = output_file(args.out)
    n = len(spec.demonstration_queries(task)) if queries is None else len(queries)
    from kinpractice.progress import Progress

    bar = Progress(n, desc=f"{task.name} demonstrations", unit="demo", enabled=not args.no_progress)
    state = {"done": 0}

    def progress(done, total):
        bar.update(done - state["done"])
        state["done"] = done

    try:
        with KnowledgeBase(out, create=True) as kb, stdout_to_stderr(), make_backend(args.backend, args.workers) as b:
            before = kb.count(task.name, "demonstration")
            ids = record_demonstrations(spec, task, kb, seed=args.seed, backend=b, queries=queries, progress=progress)
            movements = [kb.get(i, with_trajectory=False) for i in ids]
            total = kb.count(task.name, "demonstration")
    finally:
        bar.close()
    rewards = [mv.reward for mv in movements if mv.reward is not None]
    failed = sum(1 for mv in movements if mv.extra.get("failure"))
    replay = (f"; replay R min {min(rewards):.3f}, mean {float(np.mean(rewards)):.3f}" if rewards else "")
    print(f"recorded {len(ids)} {task.name} demonstrations in {out} ({total - before} new, {failed} failed on "
          f"replay){replay}")
    return 0
