"""``kinpractice render TASK ...``: an animated GIF of one execution of a task.

Extension point as in :mod:`kinpractice.commands.record`: a module in
:data:`TASK_COMMAND_MODULES` defines ``register_render(subparsers)`` (its own
options), or a function ``func(args)`` in :data:`RENDERERS` gets the common
options ``--out`` and ``--seed``.
"""

from __future__ import annotations

from kinpractice.commands._output import FILE_RULE, output_file
from kinpractice.commands._per_task import register_per_task

#: Modules whose ``register_render(subparsers)`` adds a ``render <task>`` sub-subcommand.
TASK_COMMAND_MODULES = ("kinpractice.tasks.pouring.task",)


def _render_throwing(args) -> int:
    import numpy as np

    from kinpractice.tasks.throwing import ThrowingTask
    from kinpractice.tasks.throwing.render import render_throw

    output_file(args.out, suffix=".gif")
    task = ThrowingTask()
    demo = task.demonstrate(seed=args.seed)
    query = task.query_space.denormalize(np.full(task.query_space.dim, 0.5))
    info = render_throw(task, demo.dmp, query, args.out, seed=args.seed)
    where = f"landed at ({info['landing_x']:.3f}, {info['landing_y']:.3f}) m" if info["landed"] else info["failure"]
    print(f"wrote {args.out}: {info['frames']} frames; {where}")
    return 0


#: Task name -> renderer taking the common options (--out, --seed).
RENDERERS = {"throwing": _render_throwing}


def register(subparsers) -> None:
    register_per_task(
        subparsers, "render", "render one execution of a task as a GIF",
        modules=TASK_COMMAND_MODULES, hook="register_render", functions=RENDERERS,
        function_help="render a {task} execution as a GIF", out_help=f"output .gif file ({FILE_RULE})", out_suffix=".gif",
        seed_help="seed of the demonstration (default 0)",
    )
