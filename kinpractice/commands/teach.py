"""``kinpractice teach TASK --query ... --out DB``: teach a demonstration by hand in the pybullet GUI.

The session itself is :func:`kinpractice.teach.by_hand.teach_by_hand` with the
task's teaching scene (:mod:`kinpractice.tasks.pouring.by_hand`,
:mod:`kinpractice.tasks.throwing.by_hand`); this module only reads the
options, checks the display and prints the outcome.
"""

from __future__ import annotations

import sys


def _parse_numbers(text: str, n: int, what: str) -> list[float]:
    try:
        values = [float(v) for v in str(text).split(",")]
    except ValueError:
        values = []
    if len(values) != n:
        raise ValueError(f"--query must be {what}, got {text!r}")
    return values


def _check_db_path(path) -> None:
    from kinpractice.commands._output import output_file

    output_file(path)


def _run(args) -> int:
    from kinpractice.knowledge import KnowledgeBase
    from kinpractice.sim.world import close_gui, display_problem, gui_client
    from kinpractice.teach.by_hand import MouseAndKeys, teach_by_hand

    if args.task == "pouring":
        from kinpractice.tasks.pouring.by_hand import PouringTeachingScene as Scene
        from kinpractice.commands._tasks import parse_query
        from kinpractice.tasks.pouring.task import PouringTask

        task = PouringTask()
        query = parse_query(args.query, task)
    else:
        from kinpractice.tasks.throwing import ThrowingTask
        from kinpractice.tasks.throwing.by_hand import ThrowingTeachingScene as Scene

        task = ThrowingTask()
        query = task.query_space.validate(_parse_numbers(args.query, 2, "D,A (basket distance m, angle rad)"))
    _check_db_path(args.out)
    from kinpractice.commands._output import check_seed

    check_seed(args.seed)
    problem = display_problem()
    if problem is not None:
        print(f"kinpractice teach: {problem}", file=sys.stderr)
        return 2
    gui_client(args.width, args.height)
    print(f"kinpractice teach {args.task}: the GUI is open; drag the arm with the mouse, "
          "R starts/stops the recording, N redoes it, S saves it, Q quits", flush=True)
    try:
        with KnowledgeBase(args.out, create=True) as kb:
            result = teach_by_hand(lambda: Scene(task, query, kb, seed=args.seed, gui=True), MouseAndKeys(),
                                   window_px=(args.width, args.height), info={"input": "mouse"},
                                   on_message=lambda text: print(text, flush=True))
    finally:
        close_gui()
    print(f"kinpractice teach {args.task}: {len(result.saved)} demonstration(s) saved in {args.out}; "
          f"{len(result.takes)} take(s) recorded; session ended ({result.stopped_by})")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "teach", help="teach a demonstration by hand in the pybullet GUI (needs a display)",
        description="Opens the task's scene in the pybullet GUI with the arm compliant (gravity compensated, "
                    "the held tool included). Drag the arm with the mouse; keys: R start/stop recording, "
                    "N redo, S save, Q quit. A saved take is fitted and stored like a recorded demonstration.",
    )
    tasks = p.add_subparsers(dest="task", metavar="TASK")
    for name, query_help in (("pouring", "X,Y,V: glass position (m, m) and litres in the bottle"),
                             ("throwing", "D,A: basket distance (m) and angle (rad, 0 ahead, + to the left)")):
        sub = tasks.add_parser(name, help=f"teach a {name} demonstration by hand")
        sub.add_argument("--query", required=True, help=query_help)
        sub.add_argument("--out", required=True,
                         help="knowledge database file (SQLite), created if missing (its directory must exist)")
        sub.add_argument("--seed", type=int, default=0, help="seed of the scene and of the replay (default 0)")
        sub.add_argument("--width", type=int, default=1024, help="GUI window width, pixels (default 1024)")
        sub.add_argument("--height", type=int, default=768, help="GUI window height, pixels (default 768)")
        sub.set_defaults(func=_run)

    def no_task(args) -> int:
        p.print_help()
        return 2

    p.set_defaults(func=no_task)
