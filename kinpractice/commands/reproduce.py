"""``kinpractice reproduce TASK [options]``: a paper's experiment end to end on a task, into a report folder.

The task's spec (:mod:`kinpractice.tasks.registry`) names the experiment
(``TaskSpec.reproduces``):

- ``structured``: the structured-exploration paper's -- the teacher's
  demonstrations, evaluation of generalization, practice (database
  expansion), evaluation again, Figs. 3-6
  (:func:`kinpractice.experiments.pipeline.reproduce_structured`);
- ``autoencoder``: the autoencoder paper's -- roll-out collection, the
  autoencoder study, learning in latent versus parameter space
  (``kinpractice throw``'s pipeline).

The options after TASK belong to that experiment (``reproduce TASK --help``
lists them). A ``module:name`` task gets its parser when the command line
names it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from kinpractice.commands._output import DIRECTORY_RULE
from kinpractice.commands.practice import add_search_options, apply_sensor_option, search_config


def register(subparsers: argparse._SubParsersAction) -> None:
    from kinpractice.tasks.registry import task_names

    parser = subparsers.add_parser(
        "reproduce",
        help="reproduce a paper's experiment on a task end to end (report folder with summary, database, figures)",
        description="Reproduce the experiment of the paper a task belongs to, end to end, into a report folder. "
        "TASK is a registered task or MODULE:NAME of a module that registers one; `kinpractice reproduce TASK "
        "--help` lists the experiment's options.",
    )
    names = parser.add_subparsers(dest="experiment", metavar="TASK", action=_TaskParsers)
    parser.set_defaults(func=lambda args: _missing(parser))
    for name in task_names():
        _add_task_parser(names, name)


class _TaskParsers(argparse._SubParsersAction):
    """Sub-parsers by task name; a ``module:name`` not seen yet gets its parser when it is asked for."""

    def __call__(self, parser, namespace, values, option_string=None):
        name = values[0]
        if name not in self._name_parser_map and ":" in name:
            try:
                _add_task_parser(self, name, strict=True)
            except ValueError as exc:
                parser.error(str(exc))
        return super().__call__(parser, namespace, values, option_string)


def _add_task_parser(names, name: str, strict: bool = False) -> None:
    """The ``reproduce NAME`` parser with the options of the experiment the task's spec names."""
    from kinpractice.tasks.registry import get_spec

    try:
        spec = get_spec(name)
    except Exception as exc:  # a broken third-party task is reported when it is asked for, not at every start
        if strict:
            raise ValueError(str(exc)) from exc
        sub = names.add_parser(name, help="(unavailable)", add_help=False)
        sub.set_defaults(func=_unavailable(name, f"{type(exc).__name__}: {exc}"))
        return
    if spec.reproduces == "structured":
        help = f"the structured-exploration paper end to end on {spec.name}: {spec.description}"
        sub = names.add_parser(name, help=help, description=help + ". Writes summary.json, report.html, "
                               "knowledge.db and figures/ into --out. Resumable: after Ctrl-C run the same command "
                               "again; recorded demonstrations, the practice state and finished evaluations in the "
                               "folder's database are reused.")
        add_structured_arguments(sub, spec)
        sub.set_defaults(func=_checked(lambda args: run_structured(args, name)))
    elif spec.reproduces == "autoencoder":
        from kinpractice.commands.throw import add_reproduce_arguments, run_reproduce

        help = (f"the autoencoder paper end to end on {spec.name}: collect roll-outs, study the autoencoder, "
                "learn in latent versus parameter space")
        sub = names.add_parser(name, help=help, description=help + ". Resumable: rerun the same command and the "
                               "folder's database, model, study and finished cases are reused.")
        add_reproduce_arguments(sub)
        sub.set_defaults(func=_checked(run_reproduce))
    else:
        sub = names.add_parser(name, help="(unavailable)", add_help=False)
        sub.set_defaults(func=_unavailable(name, f"its spec names the experiment {spec.reproduces!r}; expected "
                                          "'structured' or 'autoencoder'"))
        return
    if strict:
        # Parsers made after the command line was built get the options every simulation command has.
        from kinpractice.commands._gui import add_gui_options

        add_gui_options(sub)


def _checked(run):
    """``run`` after checking the report folder (``--out``) and ``--seed``, before any work."""
    from kinpractice.commands._output import check_seed, output_directory

    def checked(args: argparse.Namespace) -> int:
        if getattr(args, "out", None) is not None:
            output_directory(args.out, "--out")
        if getattr(args, "seed", None) is not None:
            check_seed(args.seed)
        return run(args)

    return checked


def _unavailable(name: str, error: str):
    def run(args: argparse.Namespace) -> int:
        raise ValueError(f"the reproduction of {name!r} cannot be set up: {error}")

    return run


def _missing(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def add_structured_arguments(parser: argparse.ArgumentParser, spec) -> None:
    """Options of the structured-exploration experiment on ``spec``'s task."""
    n_new, n_quick = spec.reproduce_new, spec.reproduce_new_quick
    parser.add_argument("--quick", action="store_true",
                        help=f"{n_quick} new movements instead of {n_new} and fewer test queries")
    parser.add_argument("--out", type=Path, default=Path(f"reproduce-{spec.name}"),
                        help=f"report folder (default: ./reproduce-{spec.name}; {DIRECTORY_RULE}); a rerun "
                        "continues in it")
    parser.add_argument("--add", type=int, default=None, metavar="N",
                        help=f"new movements to practise (default {n_new}, with --quick {n_quick})")
    parser.add_argument("--demos", type=Path, default=None, metavar="DB",
                        help="copy the demonstrations from this knowledge database (e.g. written by "
                        "`kinpractice record`) instead of recording them")
    parser.add_argument("--test-trials", type=int, default=1, metavar="N",
                        help="trials of every test query at each evaluation (default 1, as in the paper); with more, "
                        "the summary also gives the mean and std over the trials (trial k: run seed SEED+k)")
    add_search_options(parser)
    parser.add_argument("--json", action="store_true", help="print summary.json instead of the short summary")


def run_structured(args: argparse.Namespace, task_name: str) -> int:
    """Run the structured-exploration experiment; print its summary."""
    from kinpractice.commands._tasks import check_workers
    from kinpractice.experiments.console import stdout_to_stderr
    from kinpractice.experiments.pipeline import reproduce_structured
    from kinpractice.tasks.registry import get_spec

    spec = get_spec(task_name)
    apply_sensor_option(spec, args)
    cfg = search_config(spec, args)
    check_workers(args)
    if args.demos is not None and not args.demos.is_file():
        raise FileNotFoundError(f"--demos {args.demos} does not exist")
    n = args.add if args.add is not None else (spec.reproduce_new_quick if args.quick else spec.reproduce_new)
    if n < 1:
        raise ValueError(f"--add must be a positive number of new movements, got {n}")
    if args.test_trials < 1:
        raise ValueError(f"--test-trials must be a positive number of trials, got {args.test_trials}")
    with stdout_to_stderr():
        summary = reproduce_structured(spec, args.out, n_new=n, quick=args.quick, seed=args.seed, method=args.method,
                                       config=cfg, backend=args.backend, workers=args.workers, demos_from=args.demos,
                                       test_trials=args.test_trials)
    print(json.dumps(summary, indent=1) if args.json else format_summary(summary, args.out))
    return 0


def _fmt(v, unit: str = "") -> str:
    unit = "" if unit == "1" else unit  # dimensionless quantities (the reward) carry no unit word
    return "n/a" if v is None else (f"{v:.3f} {unit}".rstrip())


def _fmt_spread(stage: dict, k: str, unit: str) -> str:
    mean, std = stage["mean"].get(k), stage["std"].get(k)
    if mean is None or std is None:
        return _fmt(mean, unit)
    unit = "" if unit == "1" else unit
    return f"{mean:.3f} +- {std:.3f} {unit}".rstrip()


def format_summary(summary: dict, out: Path) -> str:
    """A few human lines from the structured-exploration experiment's ``summary.json``."""
    b, a, e = summary["before"]["mean"], summary["after"]["mean"], summary["expansion"]
    units = summary["units"]
    lines = [f"{summary['task']}: {summary['sizes']['demonstrations']} demonstrations + {e['accepted']} of "
             f"{e['design_points']} practised movements accepted ({e['total_executions']} executions, "
             f"{_fmt(e['executions_per_accepted'])} per accepted movement)"]
    lines.append(f"  generalization at {summary['sizes']['test_queries']} in-between test queries "
                 f"(before -> after):")
    for k in b:
        lines.append(f"    mean {k:<18} {_fmt(b[k], units.get(k, '')):>12} -> {_fmt(a.get(k), units.get(k, ''))}")
    for m, ev in (summary.get("other_generalizers") or {}).items():
        ob, oa = ev["before"]["mean"], ev["after"]["mean"]
        lines.append(f"  with {m} instead of {summary['method']}:")
        for k in ob:
            lines.append(f"    mean {k:<18} {_fmt(ob[k], units.get(k, '')):>12} -> {_fmt(oa.get(k), units.get(k, ''))}")
    trials = summary.get("test_trials")
    if trials:
        lines.append(f"  over {len(trials['seeds'])} trials of every test query (mean +- std of the trials' means):")
        for m in [summary["method"]] + list(summary.get("other_generalizers") or {}):
            tb, ta = trials[m]["before"], trials[m]["after"]
            for k in tb["mean"]:
                lines.append(f"    {m} {k:<18} {_fmt_spread(tb, k, units.get(k, '')):>20} -> "
                             f"{_fmt_spread(ta, k, units.get(k, ''))}")
    paper = summary.get("paper") or {}
    if paper:
        lines.append(f"  the paper ({paper.get('source', 'reference')}):")
    for k in ("fill_error_l", "spill_l"):
        if k in paper:
            lines.append(f"    mean {k:<18} {paper[k]['before']:>10.3f} l -> {paper[k]['after']:.3f} l")
    if "executions_per_new_movement" in paper:
        lines.append(f"    about {paper['executions_per_new_movement']} executions per new movement")
    lines.append(f"  report: {out / 'report.html'}; summary: {out / 'summary.json'}; database: "
                 f"{out / summary['database']}")
    lines.append("  figures: " + ", ".join(str(out / p) for p in summary["figures"].values()))
    lines.append(f"  wall time {summary['wall_time_s']:.0f} s")
    return "\n".join(lines)
