"""``kinpractice render TASK --out FILE.gif``: an animated GIF of one execution of a task.

Any registered task whose spec has a renderer (:meth:`TaskSpec.render
<kinpractice.tasks.spec.TaskSpec.render>`); ``--query`` defaults to the centre
of the task's query space. ``--compare DB [DB]`` draws the generalized
movement before and after practice side by side, for a task whose spec offers
:meth:`~kinpractice.tasks.spec.TaskSpec.render_compare`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kinpractice.commands._output import FILE_RULE, check_seed, output_file
from kinpractice.commands._tasks import add_task_argument, parse_query, spec_of
from kinpractice.commands.practice import add_sensor_option, apply_sensor_option


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("render", help="render one execution of a task as a GIF",
                              description="Render one execution of a task (its teacher's movement at --query) "
                              "as an animated GIF.")
    add_task_argument(p, "render")
    p.add_argument("--out", type=Path, required=True,
                   help=f"output .gif file (.gif or .png with --compare; {FILE_RULE})")
    p.add_argument("--query", default=None,
                   help="the query as comma-separated numbers in the task's units, e.g. X,Y,V for pouring "
                   "(default: the centre of the query space)")
    p.add_argument("--seed", type=int, default=0, help="seed of the teacher (default 0)")
    p.add_argument("--fps", type=float, default=None, help="frames per second of the GIF (default: the task's)")
    p.add_argument("--width", type=int, default=640, help="image width in pixels (default 640; per movement with "
                   "--compare)")
    p.add_argument("--height", type=int, default=480, help="image height in pixels (default 480)")
    p.add_argument("--compare", nargs="+", metavar="DB", default=None,
                   help="render the generalized movement before and after practice side by side (.gif or .png): "
                   "one database grown by practice (before = its demonstrations only), or DB_BEFORE DB_AFTER")
    add_sensor_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from kinpractice.experiments.console import stdout_to_stderr

    spec = spec_of(args)
    apply_sensor_option(spec, args)
    check_seed(args.seed)
    if args.compare is not None and not spec.can_render_compare:
        raise ValueError(f"the task {args.task!r} has no before/after picture (--compare)")
    if args.compare is None and not spec.can_render:
        raise ValueError(f"the task {args.task!r} has no renderer")
    task = spec.make_task()
    if args.query is None:
        query = task.query_space.denormalize(np.full(task.query_space.dim, 0.5))
    else:
        query = parse_query(args.query, task)
    fps = spec.render_fps if args.fps is None else args.fps
    if not (0 < fps <= 50):
        raise ValueError(f"--fps must be in (0, 50], got {fps}")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise ValueError(f"--width and --height must be 16..4096 pixels, got {args.width}x{args.height}")
    if args.compare is not None:
        if len(args.compare) > 2:
            raise ValueError(f"--compare takes one or two databases, got {len(args.compare)}")
        for db in args.compare:
            if not Path(db).is_file():
                raise FileNotFoundError(f"--compare {db} does not exist")
        out = output_file(args.out)
        if out.suffix.lower() not in (".gif", ".png"):
            raise ValueError(f"--out must name a .gif or .png file, got {str(out)!r}")
        dbs = list(args.compare) + [None] * (2 - len(args.compare))
        with stdout_to_stderr():
            info = spec.render_compare(task, dbs[0], dbs[1], query, out, seed=args.seed, fps=fps,
                                       width=2 * args.width, height=args.height)
    else:
        out = output_file(args.out, suffix=".gif")
        with stdout_to_stderr():
            info = spec.render(task, query, out, seed=args.seed, fps=fps, width=args.width, height=args.height)

    def fmt(v):
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    details = ", ".join(f"{k} {fmt(v)}" for k, v in info.items() if k != "frames")
    print(f"wrote {out}: {info['frames']} frames" + (f"; {details}" if details else ""))
    return 0
