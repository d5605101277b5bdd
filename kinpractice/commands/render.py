"""``kinpractice render TASK ...``: an animated GIF of one execution of a task.

Extension point as in :mod:`kinpractice.commands.record`: a module in
:data:`TASK_COMMAND_MODULES` defines ``register_render(subparsers)`` (its own
options), or a function ``func(args)`` in :data:`RENDERERS` gets the common
options ``--out`` and ``--seed``.
"""

from __future__ import annotations

from kinpractice.commands._output import FILE_RULE
from kinpractice.commands._per_task import register_per_task

#: Modules whose ``register_render(subparsers)`` adds a ``render <task>`` sub-subcommand.
TASK_COMMAND_MODULES = ("kinpractice.tasks.pouring.task", "kinpractice.tasks.throwing.render")


#: Task name -> renderer taking the common options (--out, --seed).
RENDERERS: dict = {}


def register(subparsers) -> None:
    register_per_task(
        subparsers, "render", "render one execution of a task as a GIF",
        modules=TASK_COMMAND_MODULES, hook="register_render", functions=RENDERERS,
        function_help="render a {task} execution as a GIF", out_help=f"output .gif file ({FILE_RULE})", out_suffix=".gif",
        seed_help="seed of the demonstration (default 0)",
    )
