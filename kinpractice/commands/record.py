"""``kinpractice record TASK ...``: the scripted teacher demonstrates, the movements go to a knowledge database.

Extension point: every task gets its own sub-subcommand (``record pouring``,
``record throwing``) with its own options.

* A task module listed in :data:`TASK_COMMAND_MODULES` defines
  ``register_record(subparsers)``, adding its parser and ``func`` (e.g.
  :func:`kinpractice.tasks.pouring.task.register_record`). The module is
  imported when the parser is built, so its top level must stay light
  (pybullet and friends are imported inside ``func``).
* Or a function ``func(args) -> exit code`` is put in :data:`RECORDERS`; it
  gets the common options ``--out`` and ``--seed``.
"""

from __future__ import annotations

from kinpractice.commands._output import FILE_RULE
from kinpractice.commands._per_task import register_per_task

#: Modules whose ``register_record(subparsers)`` adds a ``record <task>`` sub-subcommand.
TASK_COMMAND_MODULES = ("kinpractice.tasks.pouring.task",)


def _record_throwing(args) -> int:
    import numpy as np

    from kinpractice.knowledge import KnowledgeBase, Movement
    from kinpractice.tasks.throwing import ThrowingTask

    task = ThrowingTask()
    demo = task.demonstrate(seed=args.seed)
    query = task.query_space.denormalize(np.full(task.query_space.dim, 0.5))
    outcome = task.execute(demo.dmp, query, seed=args.seed)
    if outcome.failed:
        raise ValueError(f"the demonstrated throw failed on replay: {outcome.failure}")
    # The demonstration's query is where its ball landed (a throw "at" that spot).
    landed = [outcome.measurements["landing_x"], outcome.measurements["landing_y"]]
    query = np.array([np.hypot(*landed), np.arctan2(landed[1], landed[0])])
    kb = KnowledgeBase(args.out, create=True)
    movement = Movement.from_outcome(
        task.name, query, demo.dmp.to_vector(),
        {"kind": "cartesian_dmp", "n_basis": 25, "tau": float(demo.dmp.tau), "frame": "spoon"},
        outcome, source="demonstration", seed=args.seed,
        extra={"landing_x": landed[0], "landing_y": landed[1]},
    )
    movement_id = kb.add(movement)
    print(f"recorded throwing demonstration {movement_id} in {args.out}: landed at "
          f"({landed[0]:.3f}, {landed[1]:.3f}) m, query distance {query[0]:.3f} m, angle {query[1]:.3f} rad")
    return 0


#: Task name -> recorder taking the common options (--out, --seed).
RECORDERS = {"throwing": _record_throwing}


def register(subparsers) -> None:
    register_per_task(
        subparsers, "record", "record scripted demonstrations into a knowledge database",
        modules=TASK_COMMAND_MODULES, hook="register_record", functions=RECORDERS,
        function_help="record a {task} demonstration", out_help=f"knowledge database file (SQLite), created if missing ({FILE_RULE})",
        seed_help="seed of the teacher's variation (default 0)",
    )
