"""``kinpractice render TASK --out FILE.gif``: an animated GIF of one execution of a task.

Any registered task whose spec has a renderer (:meth:`TaskSpec.render
<kinpractice.tasks.spec.TaskSpec.render>`); ``--query`` defaults to the centre
of the task's query space.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kinpractice.commands._tasks import add_task_argument, check_output_file, parse_query, spec_of


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("render", help="render one execution of a task as a GIF",
                              description="Render one execution of a task (its teacher's movement at --query) "
                              "as an animated GIF.")
    add_task_argument(p, "render")
    p.add_argument("--out", type=Path, required=True, help="output .gif file")
    p.add_argument("--query", default=None,
                   help="the query as comma-separated numbers in the task's units, e.g. X,Y,V for pouring "
                   "(default: the centre of the query space)")
    p.add_argument("--seed", type=int, default=0, help="seed of the teacher (default 0)")
    p.add_argument("--fps", type=float, default=None, help="frames per second of the GIF (default: the task's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from kinpractice.experiments.console import stdout_to_stderr

    spec = spec_of(args)
    if not spec.can_render:
        raise ValueError(f"the task {args.task!r} has no renderer")
    task = spec.make_task()
    if args.query is None:
        query = task.query_space.denormalize(np.full(task.query_space.dim, 0.5))
    else:
        query = parse_query(args.query, task)
    out = check_output_file(args.out, suffix=".gif")
    fps = spec.render_fps if args.fps is None else args.fps
    if not (0 < fps <= 50):
        raise ValueError(f"--fps must be in (0, 50], got {fps}")
    with stdout_to_stderr():
        info = spec.render(task, query, out, seed=args.seed, fps=fps)

    def fmt(v):
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    details = ", ".join(f"{k} {fmt(v)}" for k, v in info.items() if k != "frames")
    print(f"wrote {out}: {info['frames']} frames" + (f"; {details}" if details else ""))
    return 0
