"""``kinpractice latent ...``: the autoencoder paper's pipeline on any task, step by step.

- ``latent collect TASK --db DB --rollouts N``: PoWER in the task's parameter
  space learns at many targets, every roll-out goes into the database
  (resumable, parallel);
- ``latent study TASK --db DB --out DIR``: Fig. 3 (table as JSON, heat maps as PNG);
- ``latent learn TASK --db DB [--model FILE] --out DIR``: Figs. 4-5, latent versus parameter space.

``kinpractice throw collect|study-autoencoder|learn`` are these for throwing
(:mod:`kinpractice.commands.throw`); ``kinpractice reproduce throwing`` runs all
three into one folder (:func:`add_reproduce_arguments`, :func:`run_reproduce`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["register", "add_step_parsers", "add_reproduce_arguments", "run_reproduce"]


def _ints(text: str) -> list[int]:
    try:
        out = []
        for part in text.split(","):
            if "-" in part.strip()[1:]:
                a, b = part.split("-")
                out.extend(range(int(a), int(b) + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected integers like 25,50,100 or 2-10, got {text!r}") from None
    if not out or any(v < 1 for v in out):
        raise argparse.ArgumentTypeError(f"expected positive integers, got {text!r}")
    return out


def _seeds(text: str) -> list[int]:
    try:
        out = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds like 0,1,2, got {text!r}") from None
    if not out or any(v < 0 for v in out):
        raise argparse.ArgumentTypeError(f"expected non-negative integers, got {text!r}")
    return out


def _names(text: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of names, got {text!r}")
    return names


def _spaces(text: str) -> list[str]:
    names = _names(text)
    bad = [n for n in names if n not in ("latent", "cdmp")]
    if bad:
        raise argparse.ArgumentTypeError(f"expected a comma-separated subset of latent,cdmp, got {text!r}")
    return names


def _add_backend(p) -> None:
    p.add_argument("--backend", choices=("serial", "process", "ray"), default="serial",
                   help="where roll-outs run (default serial; process = local worker pool)")
    p.add_argument("--workers", type=int, default=None, help="worker processes of the process/ray backend")


def _add_exploration(p) -> None:
    p.add_argument("--exploration", default="default", metavar="OPTION",
                   help="named exploration option of the task (throwing: arm_modes; generic: "
                   "Gaussian noise over the whole vector)")
    p.add_argument("--sigma-weights", type=float, default=None,
                   help="weight exploration, fraction of each DMP dimension's largest weight (default: the task's)")


def _backend(args):
    from kinpractice.learn.backends import make_backend

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be a positive integer, got {args.workers}")
    return make_backend(args.backend, args.workers)


def _progress(total: int, desc: str, quiet: bool, unit: str = "rollout"):
    if quiet:
        return None, (lambda: None)
    from kinpractice.progress import Progress

    bar = Progress(total=total, desc=desc, unit=unit)
    return bar, bar.close


def _setup(args):
    from kinpractice.commands._output import check_seed
    from kinpractice.experiments.latent_tasks import latent_setup

    check_seed(args.seed)
    return latent_setup(args.task)


def _exploration(args, setup):
    option = None if args.exploration == "generic" else args.exploration
    return setup.exploration(option, sigma={"weights": args.sigma_weights})


def _check_db_path(path: Path) -> None:
    from kinpractice.commands._output import output_file

    output_file(path, "--db")


def _check_out(path: Path) -> None:
    from kinpractice.commands._output import output_directory

    output_directory(path, "--out")


# ------------------------------------------------------------------------- collect
def run_collect(args) -> int:
    from kinpractice.experiments.latent_collect import COLLECT_STATE, CollectConfig, collect_rollouts
    from kinpractice.knowledge import KnowledgeBase

    if args.rollouts < 1:
        raise ValueError(f"--rollouts must be a positive number of rollouts, got {args.rollouts}")
    setup = _setup(args)
    _check_db_path(args.db)
    config = CollectConfig(seed=args.seed, iterations_per_target=args.iterations_per_target,
                           batch_targets=args.batch, exploration=_exploration(args, setup)).resolved(setup)
    backend = _backend(args)
    with KnowledgeBase(args.db, create=True) as kb, backend:
        bar, close = _progress(args.rollouts, "collect", args.quiet)
        if bar is not None:
            bar.update(min(int((kb.get_state(COLLECT_STATE) or {}).get("done", 0)), args.rollouts))

        def progress(info):
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(f"target {info['target']}, "
                                    + ("failed" if info["failure"] else f"R {info['reward']:.2f}"))

        try:
            result = collect_rollouts(setup, kb, args.rollouts, config, backend=backend, progress=progress,
                                      keep_trajectories=args.keep_trajectories)
        finally:
            close()
    print(f"{args.db}: {result['done']} collected {setup.name} rollouts ({result['added']} added now) over "
          f"{result['targets']} targets; {result['hits']} successes, {result['failures']} failed rollouts")
    return 0


# ------------------------------------------------------------------------- study
def run_study(args) -> int:
    from kinpractice.experiments.latent_collect import collected_groups, collected_vectors
    from kinpractice.experiments.latent_study import study_autoencoder
    from kinpractice.knowledge import KnowledgeBase

    if args.n_test < 1:
        raise ValueError(f"--n-test must be positive, got {args.n_test}")
    if args.max_epochs < 1 or args.patience < 1:
        raise ValueError("--max-epochs and --patience must be positive")
    _check_out(args.out)
    setup = _setup(args)
    with KnowledgeBase(args.db, readonly=True) as kb:
        thetas, _, layout = collected_vectors(kb, setup.name)
        groups = collected_groups(kb, setup.name)
    seeds = sorted(set(args.training_seeds))
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--training-seeds must be non-negative integers, got {args.training_seeds}")
    if len(thetas) < args.n_test + 3:
        raise ValueError(f"{args.db} holds {len(thetas)} collected movements; the study needs more than --n-test "
                         f"{args.n_test} + 3")
    training = {"max_epochs": args.max_epochs, "patience": args.patience, "val_fraction": 0.2, "batch_size": 32,
                "lr": 1e-3}
    sizes = sorted(set(args.sizes))
    total = 2 * len([s for s in sizes if s <= len(thetas) - args.n_test] or [1]) * len(set(args.latent)) * len(seeds)
    bar, close = _progress(total, "study", args.quiet, unit="model")
    try:
        table = study_autoencoder(setup, thetas, layout, args.out, sizes, sorted(set(args.latent)),
                                  n_test=args.n_test, seed=args.seed, training=training,
                                  progress=(lambda info: bar.update(1)) if bar is not None else None,
                                  groups=groups, training_seeds=seeds)
    finally:
        close()
    f = table["findings"]["autoencoder"]

    def where(entry):
        return entry["settles_at"] if entry["settled"] else "not within the table"

    print(f"{args.out / 'study.json'}: {len(table['rows'])} models x {len(seeds)} seeds on {table['n_examples']} "
          f"{setup.name} movements ({table['n_test']} of {len(table['test_groups'])} held-out targets); autoencoder "
          f"position error settles at database size {where(f['position_mse_m2']['database_size'])}, L "
          f"{where(f['position_mse_m2']['latent_dim'])}; orientation at "
          f"{where(f['orientation_mse_rad2']['database_size'])}, L {where(f['orientation_mse_rad2']['latent_dim'])}")
    if table.get("clipped_sizes"):
        print(f"database sizes {', '.join(table['clipped_sizes'])} exceed the {table['training_pool']} movements "
              "left for training after holding out the test targets; they were trained on all of them")
    print("figures: " + ", ".join(str(args.out / p) for p in table["figures"]))
    return 0


# ------------------------------------------------------------------------- learn
def run_learn(args) -> int:
    from kinpractice.experiments.latent_collect import collected_outcome_points, collected_vectors
    from kinpractice.experiments.latent_figures import plot_error_curves, plot_first_hit
    from kinpractice.experiments.latent_learn import LearningConfig, compare_spaces
    from kinpractice.experiments.latent_study import load_latent_model, train_latent_model
    from kinpractice.knowledge import KnowledgeBase

    setup = _setup(args)
    rewards = list(setup.rewards) if args.rewards is None else args.rewards
    for r in rewards:
        setup.reward(r)
    config = LearningConfig(n_runs=args.runs, n_iterations=args.iterations, sigma_latent=args.sigma_latent,
                            seed=args.seed, exploration=_exploration(args, setup)).resolved(setup)
    for name in ("latent_dim", "train_size", "max_epochs", "patience"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(args, name)}")
    _check_out(args.out)
    if args.model is not None:
        from kinpractice.latent import Autoencoder

        Autoencoder.load(args.model)  # a corrupt or foreign file is reported before the database is read
    if not args.db.exists():
        raise FileNotFoundError(f"--db {args.db} does not exist")
    with KnowledgeBase(args.db, readonly=True) as kb:
        thetas, queries, layout = collected_vectors(kb, setup.name)
        outcomes = collected_outcome_points(setup, kb)
        if not kb.movements(setup.name, "demonstration", with_trajectory=False):
            raise ValueError(f"{args.db} holds no demonstrated {setup.name!r} movement to start from")
    model = load_latent_model(args.model, thetas.shape[1]) if args.model is not None else None
    if model is None and "latent" in args.spaces:
        training = {"max_epochs": args.max_epochs, "patience": args.patience, "val_fraction": 0.2, "batch_size": 32,
                    "lr": 1e-3}
        model = train_latent_model(setup, thetas, args.latent_dim, args.train_size, seed=args.seed,
                                   training=training)
    backend = _backend(args)
    args.out.mkdir(parents=True, exist_ok=True)
    if model is not None and args.model is None:
        model.save(args.out / f"model_L{args.latent_dim}_n{args.train_size}.npz")
    bar, close = _progress(len(args.spaces) * len(rewards) * config.n_iterations, "learn", args.quiet,
                           unit="iteration")
    try:
        # Readable, not read-only: a task whose start movement is demonstrated on first use stores it.
        with backend, KnowledgeBase(args.db) as kb:
            from kinpractice.experiments.latent_collect import start_movement

            reference = start_movement(setup, kb, seed=args.seed)
            result = compare_spaces(setup, kb, model, config, rewards=rewards, spaces=args.spaces,
                                    avoid_queries=queries, start=reference, reach_points=outcomes, backend=backend,
                                    progress=(lambda info: bar.update(1)) if bar is not None else None)
    finally:
        close()
    figures = [plot_error_curves(result, args.out / "fig4_error_curves.png", setup.error_name),
               plot_first_hit(result, args.out / "fig5_first_hit.png")]
    (args.out / "learning.json").write_text(json.dumps(result, indent=1))
    (args.out / "summary.json").write_text(json.dumps({"task": setup.name, "seed": args.seed,
                                                       "learning": result["summary"],
                                                       "config": result["config"]}, indent=1))
    for space, per in result["summary"].items():
        for reward, s in per.items():
            print(f"{space:>6} {reward:>8}: first success after {s['mean_throws_to_first_hit']} rollouts on average "
                  f"(max {s['max_throws_to_first_hit']}, {s['runs_with_hit']}/{s['runs']} runs succeeded); final "
                  f"{setup.error_name} {s['final_error']} {setup.error_unit}")
    print("figures: " + ", ".join(figures))
    return 0


# ------------------------------------------------------------------------- parsers
def add_step_parsers(sub, task_argument: bool, names=("collect", "study", "learn")) -> dict:
    """The three step parsers under ``sub``; with ``task_argument`` each takes TASK first
    (else the caller sets ``task``). Returns ``{step: parser}``."""
    def task(p):
        if task_argument:
            p.add_argument("task", metavar="TASK", help="task name (throwing, synthetic, pouring, ...)")
        p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")

    collect, study, learn = names
    c = sub.add_parser(collect, help="PoWER learns at many targets; every roll-out goes into the database",
                       description="PoWER in the task's parameter space learns at targets from its start movement; "
                       "every roll-out is stored. Resumable: --rollouts is the total wanted in the database.")
    task(c)
    c.add_argument("--db", type=Path, required=True,
                   help="knowledge database (SQLite), created if missing (its directory must exist)")
    c.add_argument("--rollouts", type=int, required=True, metavar="N", help="total rollouts wanted in the database")
    c.add_argument("--iterations-per-target", type=int, default=20, metavar="K",
                   help="PoWER roll-outs per target (default 20)")
    c.add_argument("--batch", type=int, default=8, metavar="B", help="targets learned in lockstep (default 8)")
    c.add_argument("--keep-trajectories", action="store_true", help="store executed trajectories (large)")
    _add_exploration(c)
    _add_backend(c)
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(func=run_collect)

    s = sub.add_parser(study, help="Fig. 3: reconstruction error against database and latent size",
                       description="Autoencoder (and PCA) reconstruction error of held-out movements for every "
                       "database size x latent size; writes study.json and heat maps into --out.")
    task(s)
    s.add_argument("--db", type=Path, required=True, help="database written by the collect step")
    s.add_argument("--out", type=Path, required=True,
                   help="output folder (created if missing; its parent directory must exist)")
    s.add_argument("--sizes", type=_ints, default=[25, 50, 100, 200, 400, 800],
                   help="database sizes (default 25,50,100,200,400,800)")
    s.add_argument("--latent", type=_ints, default=list(range(2, 11)), help="latent sizes (default 2-10)")
    s.add_argument("--n-test", type=int, default=100,
                   help="held-out movements, whole targets until at least this many (default 100)")
    s.add_argument("--training-seeds", type=_seeds, default=[0, 1, 2],
                   help="seeds of the training subsets and networks (default 0,1,2)")
    s.add_argument("--max-epochs", type=int, default=2000, help="training epochs at most (default 2000)")
    s.add_argument("--patience", type=int, default=100, help="early-stopping patience, epochs (default 100)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=run_study)

    ln = sub.add_parser(learn, help="Figs. 4-5: PoWER in latent space versus parameter space, per reward system",
                        description="PoWER over the autoencoder's latent variables versus over the movement's "
                        "parameters, for each reward system, from the start movement to targets the database did "
                        "not contain.")
    task(ln)
    ln.add_argument("--db", type=Path, required=True, help="database written by the collect step")
    ln.add_argument("--model", type=Path, default=None,
                    help="autoencoder file (.npz); default: train one on the database (--latent-dim, --train-size)")
    ln.add_argument("--out", type=Path, required=True,
                    help="output folder (created if missing; its parent directory must exist)")
    ln.add_argument("--latent-dim", type=int, default=4, help="L of a model trained here (default 4)")
    ln.add_argument("--train-size", type=int, default=200, help="movements a model trained here sees (default 200)")
    ln.add_argument("--max-epochs", type=int, default=2000, help="training epochs of a model trained here")
    ln.add_argument("--patience", type=int, default=100, help="early-stopping patience of a model trained here")
    ln.add_argument("--runs", type=int, default=25, help="runs per case (default 25)")
    ln.add_argument("--iterations", type=int, default=40, help="roll-outs per run (default 40)")
    ln.add_argument("--rewards", type=_names, default=None,
                    help="reward systems (default: all of the task's; throwing: exact,unsigned,signed)")
    ln.add_argument("--spaces", type=_spaces, default=["latent", "cdmp"], help="search spaces (default latent,cdmp)")
    ln.add_argument("--sigma-latent", type=float, default=0.35,
                    help="latent exploration, fraction of each latent variable's range (default 0.35)")
    _add_exploration(ln)
    _add_backend(ln)
    ln.add_argument("--quiet", action="store_true", help="no progress bar")
    ln.set_defaults(func=run_learn)
    return {collect: c, study: s, learn: ln}


def register(subparsers) -> None:
    p = subparsers.add_parser("latent", help="the autoencoder paper's pipeline on a task: collect, study, learn",
                              description="Learning in the latent space of a deep autoencoder, on any task with a "
                              "latent setup: collect roll-outs, study the autoencoder, compare latent and parameter "
                              "space.")
    sub = p.add_subparsers(dest="latent_command", metavar="STEP")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    add_step_parsers(sub, task_argument=True)


# ------------------------------------------------------------------------- reproduce
def add_reproduce_arguments(p, task: str | None = None) -> None:
    """Options of ``kinpractice reproduce throwing`` (``task``: the default of ``--task``)."""
    p.add_argument("--quick", action="store_true",
                   help="small sizes (130 rollouts, 3x3 study, 6 runs x 20 roll-outs per case) instead of the "
                   "paper's (900 rollouts, 6x9 study, 25 runs x 40 roll-outs)")
    p.add_argument("--out", type=Path, default=None,
                   help="report folder (default ./reproduce-TASK; created if missing, its parent directory must "
                   "exist); a rerun continues in it")
    p.add_argument("--task", default=task or "throwing",
                   help="task (default %(default)s; synthetic: the numpy throwing stand-in, seconds)")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")
    p.add_argument("--exploration", default="default", metavar="OPTION",
                   help="named exploration option of the task (default: the task's)")
    _add_backend(p)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print summary.json")


def run_reproduce(args) -> int:
    from kinpractice.experiments.latent_reproduction import SUMMARY_NAME, run_reproduction

    from kinpractice.commands._output import check_seed

    check_seed(args.seed)
    out = args.out if args.out is not None else Path(f"reproduce-{args.task}")
    _check_out(out)
    backend = _backend(args)
    bar = {}

    def progress(stage, info):
        if args.quiet:
            return
        from kinpractice.progress import Progress

        if stage not in bar:
            for b in bar.values():
                b.close()
            total = info.get("total") or info.get("n_iterations")
            bar[stage] = Progress(total=total, desc=stage, unit="step")
        if stage in ("learn", "tune") and info["iteration"] == 1:
            bar[stage].reset(total=info["n_iterations"])
            bar[stage].set_description(f"{stage} {info['space']}/{info['reward']}")
        bar[stage].update(1)

    try:
        with backend:
            summary = run_reproduction(args.task, {"quick": args.quick, "seed": args.seed, "backend": backend,
                                                   "progress": progress,
                                                   "exploration": None if args.exploration == "generic"
                                                   else args.exploration}, out)
    finally:
        for b in bar.values():
            b.close()
    if args.json:
        print(json.dumps(summary, indent=1))
        return 0
    col = summary["collection"]
    print(f"collection: {col['done']} roll-outs at {col['targets']} targets, {col['failure_fraction']:.1%} failed; "
          f"{col['targets_learned']} of {col['targets_to_learn']} targets that had to be learned were; "
          f"PCA: {col['pca_spectrum']['cumulative']['2']:.1%} of the variance in 2 components")
    for name, t in summary["tuning"]["spaces"].items():
        print(f"tuned step {name}: x{t['chosen_factor']:g} ({t['score']:.2f} roll-outs to first hit on the tuning "
              "targets)")
    for space, per in summary["learning"].items():
        for reward, s in per.items():
            print(f"{space:>21} {reward:>8}: {s['mean_throws_to_first_hit_misses_as_budget_plus_1']:.2f} +- "
                  f"{s['std_throws_to_first_hit_misses_as_budget_plus_1']:.2f} roll-outs to first success "
                  f"(misses as {s['n_iterations'] + 1}; {s['runs_with_hit']}/{s['runs']} runs hit), "
                  f"{s['failed_throws']} failed throws")
    for reward, per in summary["paired_differences"].items():
        for name, d in per.items():
            print(f"{reward:>8} {name}: {d['mean']:+.2f} [{d['ci_low']:+.2f}, {d['ci_high']:+.2f}] (95 % CI, "
                  f"{d['n']} pairs)")
    print(f"latent significantly faster for every reward system: {summary['latent_faster_everywhere']}")
    cov = summary["latent_coverage"]
    if cov["outcome_min"] is not None:
        lo, hi = cov["outcome_min"], cov["outcome_max"]
        print("decoded movements' outcomes lie in " + ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in zip(lo, hi))
              + f" ({cov['failed']}/{cov['n']} failed)")
    print(f"report: {out / 'report.html'}; summary: {out / SUMMARY_NAME}")
    return 0
