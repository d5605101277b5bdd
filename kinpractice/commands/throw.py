"""``kinpractice throw ...``: seed B's throwing experiment step by step.

- ``throw collect --db throws.db --rollouts N``: PoWER in CDMP space learns to
  hit targets, every rollout goes into the database (resumable, parallel);
- ``throw study-autoencoder --db throws.db --out DIR``: Fig. 3 (table as JSON, heat maps as PNG);
- ``throw learn --db throws.db [--model FILE] --out DIR``: Figs. 4-5, latent versus CDMP space.

``kinpractice reproduce throwing`` (options from :func:`add_reproduce_arguments`)
runs all three into one report folder.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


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


def _names(allowed):
    def parse(text: str) -> list[str]:
        names = [t.strip() for t in text.split(",") if t.strip()]
        bad = [n for n in names if n not in allowed]
        if not names or bad:
            raise argparse.ArgumentTypeError(f"expected a comma-separated subset of {','.join(allowed)}, got {text!r}")
        return names

    return parse


def _add_task(p) -> None:
    p.add_argument("--task", choices=("throwing", "synthetic"), default="throwing",
                   help="throwing: the pybullet Talos arm with the elastic spoon (default); "
                   "synthetic: the numpy ballistic stand-in (seconds)")
    p.add_argument("--seed", type=int, default=0, help="run seed (default 0)")


def _add_backend(p) -> None:
    p.add_argument("--backend", choices=("serial", "process", "ray"), default="serial",
                   help="where rollouts run (default serial; process = local worker pool)")
    p.add_argument("--workers", type=int, default=None, help="worker processes of the process/ray backend")


def _add_collect_options(p) -> None:
    p.add_argument("--iterations-per-target", type=int, default=20, metavar="K",
                   help="PoWER rollouts per target (default 20)")
    p.add_argument("--batch", type=int, default=8, metavar="B", help="targets learned in lockstep (default 8)")
    p.add_argument("--keep-trajectories", action="store_true", help="store executed trajectories (large)")
    p.add_argument("--sigma-weights", type=float, default=None,
                   help="weight exploration, fraction of each CDMP dimension's largest weight "
                   "(default 0.005 for throwing, plus its two arm modes; 0.1 for synthetic)")


def _backend(args):
    from kinpractice.learn.backends import make_backend

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be a positive integer, got {args.workers}")
    return make_backend(args.backend, args.workers)


def _progress(total: int, desc: str, quiet: bool):
    if quiet:
        return None, (lambda: None)
    from kinpractice.progress import Progress

    bar = Progress(total=total, desc=desc, unit="throw")
    return bar, bar.close


def _collect_config(args, task):
    from kinpractice.experiments.throwing import CollectConfig, ExplorationConfig

    exploration = ExplorationConfig.for_task(args.task, sigma_weights=args.sigma_weights)
    return CollectConfig(seed=args.seed, iterations_per_target=args.iterations_per_target, batch_targets=args.batch,
                         exploration=exploration).validate(task)


def _check_db_path(path: Path) -> None:
    from kinpractice.commands._output import output_file

    output_file(path, "--db")


def _check_out_folder(path: Path) -> None:
    from kinpractice.commands._output import output_folder

    output_folder(path, "--out")


# ------------------------------------------------------------------------- collect
def _run_collect(args) -> int:
    from kinpractice.experiments.throwing import collect_rollouts, make_task
    from kinpractice.knowledge import KnowledgeBase

    if args.rollouts < 1:
        raise ValueError(f"--rollouts must be a positive number of rollouts, got {args.rollouts}")
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {args.seed}")
    _check_db_path(args.db)
    task = make_task(args.task)
    config = _collect_config(args, task)
    backend = _backend(args)
    with KnowledgeBase(args.db, create=True) as kb, backend:
        bar, close = _progress(args.rollouts, "collect", args.quiet)
        if bar is not None:
            bar.update(min(int((kb.get_state("throw_collect") or {}).get("done", 0)), args.rollouts))

        def progress(info):
            if bar is not None:
                bar.update(1)
                bar.set_postfix(target=info["target"], err=f"{info['error_m']:.2f}" if info["error_m"] is not None
                                else "fail")

        try:
            result = collect_rollouts(task, kb, args.rollouts, config, backend=backend, progress=progress,
                                      keep_trajectories=args.keep_trajectories)
        finally:
            close()
    print(f"{args.db}: {result['done']} collected rollouts ({result['added']} added now) over {result['targets']} "
          f"targets; {result['hits']} hits, {result['failures']} failed throws")
    return 0


# ------------------------------------------------------------------------- study
def _run_study(args) -> int:
    from kinpractice.experiments.throwing import collected_throws, study_autoencoder
    from kinpractice.knowledge import KnowledgeBase

    if args.n_test < 1:
        raise ValueError(f"--n-test must be positive, got {args.n_test}")
    if args.max_epochs < 1 or args.patience < 1:
        raise ValueError("--max-epochs and --patience must be positive")
    _check_out_folder(args.out)
    task_name = "throwing_synthetic" if args.task == "synthetic" else "throwing"
    with KnowledgeBase(args.db, readonly=True) as kb:
        thetas, _, tau = collected_throws(kb, task_name)
    if len(thetas) < args.n_test + 3:
        raise ValueError(f"{args.db} holds {len(thetas)} collected throws; the study needs more than --n-test "
                         f"{args.n_test} + 3")
    training = {"max_epochs": args.max_epochs, "patience": args.patience, "val_fraction": 0.2, "batch_size": 32,
                "lr": 1e-3}
    sizes = sorted(set(args.sizes))
    total = 2 * len([s for s in sizes if s <= len(thetas) - args.n_test] or [1]) * len(set(args.latent))
    bar, close = _progress(total, "study", args.quiet)
    try:
        table = study_autoencoder(thetas, tau, args.out, sizes, sorted(set(args.latent)), n_test=args.n_test,
                                  seed=args.seed, training=training,
                                  progress=(lambda info: bar.update(1)) if bar is not None else None)
    finally:
        close()
    f = table["findings"]["autoencoder"]
    print(f"{args.out / 'study.json'}: {len(table['rows'])} models on {table['n_examples']} throws "
          f"({table['n_test']} held out); autoencoder position error settles at database size "
          f"{f['position_mse_m2']['database_size']}, L {f['position_mse_m2']['latent_dim']}; orientation at "
          f"{f['orientation_mse_rad2']['database_size']}, L {f['orientation_mse_rad2']['latent_dim']}")
    print("figures: " + ", ".join(str(args.out / p) for p in table["figures"]))
    return 0


# ------------------------------------------------------------------------- learn
def _learning_config(args):
    from kinpractice.experiments.throwing import ExplorationConfig
    from kinpractice.experiments.throwing_learning import LearningConfig

    exploration = ExplorationConfig.for_task(args.task, sigma_weights=args.sigma_weights)
    return LearningConfig.for_task(args.task, exploration=exploration, n_runs=args.runs,
                                   n_iterations=args.iterations, sigma_latent=args.sigma_latent,
                                   seed=args.seed).validate()


def _run_learn(args) -> int:
    from kinpractice.experiments.throwing import (collected_landings, collected_throws, load_latent_model, make_task,
                                                  start_landing, start_throw, train_latent_model)
    from kinpractice.experiments.throwing_figures import plot_error_curves, plot_first_hit
    from kinpractice.experiments.throwing_learning import compare_spaces
    from kinpractice.knowledge import KnowledgeBase

    config = _learning_config(args)
    for name in ("latent_dim", "train_size", "max_epochs", "patience"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(args, name)}")
    _check_out_folder(args.out)
    model = load_latent_model(args.model) if args.model is not None else None
    task = make_task(args.task)
    with KnowledgeBase(args.db, readonly=True) as kb:
        thetas, queries, tau = collected_throws(kb, task.name)
        landings = collected_landings(kb, task.name)
        if not kb.movements(task.name, "demonstration", with_trajectory=False):
            raise ValueError(f"{args.db} holds no demonstrated {task.name!r} throw to start from")
        theta0, _ = start_throw(task, kb, seed=args.seed)
        landing0 = start_landing(kb, task.name)
    if model is None and "latent" in args.spaces:
        training = {"max_epochs": args.max_epochs, "patience": args.patience, "val_fraction": 0.2, "batch_size": 32,
                    "lr": 1e-3}
        model = train_latent_model(thetas, args.latent_dim, args.train_size, seed=args.seed, training=training)
    backend = _backend(args)
    args.out.mkdir(parents=True, exist_ok=True)
    if model is not None and args.model is None:
        model.save(args.out / f"model_L{args.latent_dim}_n{args.train_size}.npz")
    bar, close = _progress(len(args.spaces) * len(args.rewards) * config.n_iterations, "learn", args.quiet)
    try:
        with backend:
            result = compare_spaces(task, theta0, tau, model, config, rewards=args.rewards, spaces=args.spaces,
                                    avoid_queries=queries, start_landing_xy=landing0, reach_xy=landings,
                                    backend=backend, progress=(lambda info: bar.update(1)) if bar is not None else None)
    finally:
        close()
    figures = [plot_error_curves(result, args.out / "fig4_error_curves.png"),
               plot_first_hit(result, args.out / "fig5_first_hit.png")]
    (args.out / "learning.json").write_text(json.dumps(result, indent=1))
    (args.out / "summary.json").write_text(json.dumps({"task": task.name, "seed": args.seed,
                                                       "learning": result["summary"],
                                                       "config": result["config"]}, indent=1))
    for space, per in result["summary"].items():
        for reward, s in per.items():
            print(f"{space:>6} {reward:>8}: first hit after {s['mean_throws_to_first_hit']} throws on average "
                  f"(max {s['max_throws_to_first_hit']}, {s['runs_with_hit']}/{s['runs']} runs hit); final error "
                  f"{s['final_error_m']} m")
    print("figures: " + ", ".join(figures))
    return 0


# ------------------------------------------------------------------------- reproduce throwing
def add_reproduce_arguments(p) -> None:
    """Options of ``kinpractice reproduce throwing``."""
    p.add_argument("--quick", action="store_true",
                   help="small sizes (130 rollouts, 3x3 study, 6 runs x 20 throws per case) instead of seed B's "
                   "(900 rollouts, 6x9 study, 25 runs x 40 throws)")
    p.add_argument("--out", type=Path, default=Path("reproduce-throwing"),
                   help="report folder (default ./reproduce-throwing; created if missing, its parent directory must "
                   "exist); a rerun continues in it")
    _add_task(p)
    _add_backend(p)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print summary.json")


def run_reproduce(args) -> int:
    from kinpractice.experiments.throwing import CollectConfig
    from kinpractice.experiments.throwing_learning import LearningConfig
    from kinpractice.experiments.throwing_pipeline import FULL, QUICK, SUMMARY_NAME, reproduce_throwing

    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {args.seed}")
    _check_out_folder(args.out)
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
        if stage == "learn" and info["iteration"] == 1:
            bar[stage].reset(total=info["n_iterations"])
            bar[stage].set_description(f"learn {info['space']}/{info['reward']}")
        bar[stage].update(1)

    try:
        with backend:
            summary = reproduce_throwing(args.out, args.task, QUICK if args.quick else FULL,
                                         collect=CollectConfig.for_task(args.task, seed=args.seed),
                                         learning=LearningConfig.for_task(args.task, seed=args.seed),
                                         backend=backend, quiet=args.quiet, progress=progress)
    finally:
        for b in bar.values():
            b.close()
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        for space, per in summary["learning"].items():
            for reward, s in per.items():
                print(f"{space:>6} {reward:>8}: mean {s['mean_throws_to_first_hit']} / max "
                      f"{s['max_throws_to_first_hit']} throws to first hit ({s['runs_with_hit']}/{s['runs']} runs), "
                      f"final error {s['final_error_m']} m")
        print(f"latent faster for every reward system: {summary['latent_faster_everywhere']}")
        cov = summary["latent_coverage"]
        if cov["landing_min_xy_m"] is not None:
            lo, hi = cov["landing_min_xy_m"], cov["landing_max_xy_m"]
            print(f"decoded throws land in x [{lo[0]:.2f}, {hi[0]:.2f}] m, y [{lo[1]:.2f}, {hi[1]:.2f}] m "
                  f"({cov['failed']}/{cov['n']} failed)")
        print(f"report: {args.out / 'report.html'}; summary: {args.out / SUMMARY_NAME}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("throw", help="seed B throwing: collect roll-outs, autoencoder study, latent learning")
    sub = p.add_subparsers(dest="throw_command", metavar="STEP")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    c = sub.add_parser("collect", help="PoWER learns to hit targets; every rollout goes into the database",
                       description="PoWER in the 164-D CDMP space learns to hit targets from the demonstrated throw; "
                       "every rollout is stored. Resumable: --rollouts is the total wanted in the database.")
    c.add_argument("--db", type=Path, required=True,
                   help="knowledge database (SQLite), created if missing (its directory must exist)")
    c.add_argument("--rollouts", type=int, required=True, metavar="N", help="total rollouts wanted in the database")
    _add_collect_options(c)
    _add_task(c)
    _add_backend(c)
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(func=_run_collect)

    s = sub.add_parser("study-autoencoder", help="Fig. 3: reconstruction error against database and latent size",
                       description="Autoencoder (and PCA) reconstruction error of held-out throws for every database "
                       "size x latent size; writes study.json and heat maps into --out.")
    s.add_argument("--db", type=Path, required=True, help="database written by `throw collect`")
    s.add_argument("--out", type=Path, required=True,
                   help="output folder (created if missing; its parent directory must exist)")
    s.add_argument("--sizes", type=_ints, default=[25, 50, 100, 200, 400, 800],
                   help="database sizes (default 25,50,100,200,400,800)")
    s.add_argument("--latent", type=_ints, default=list(range(2, 11)), help="latent sizes (default 2-10)")
    s.add_argument("--n-test", type=int, default=100, help="held-out throws (default 100)")
    s.add_argument("--max-epochs", type=int, default=2000, help="training epochs at most (default 2000)")
    s.add_argument("--patience", type=int, default=100, help="early-stopping patience, epochs (default 100)")
    _add_task(s)
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_run_study)

    ln = sub.add_parser("learn", help="Figs. 4-5: PoWER in latent space versus CDMP space, three reward systems",
                        description="PoWER over the autoencoder's latent variables versus over the 164 CDMP "
                        "parameters, for each reward system, from the demonstrated throw to targets the database "
                        "did not contain.")
    ln.add_argument("--db", type=Path, required=True, help="database written by `throw collect`")
    ln.add_argument("--model", type=Path, default=None,
                    help="autoencoder file (.npz); default: train one on the database (--latent-dim, --train-size)")
    ln.add_argument("--out", type=Path, required=True,
                    help="output folder (created if missing; its parent directory must exist)")
    ln.add_argument("--latent-dim", type=int, default=4, help="L of a model trained here (default 4)")
    ln.add_argument("--train-size", type=int, default=200, help="throws a model trained here sees (default 200)")
    ln.add_argument("--max-epochs", type=int, default=2000, help="training epochs of a model trained here")
    ln.add_argument("--patience", type=int, default=100, help="early-stopping patience of a model trained here")
    ln.add_argument("--runs", type=int, default=25, help="runs per case (default 25)")
    ln.add_argument("--iterations", type=int, default=40, help="throws per run (default 40)")
    ln.add_argument("--rewards", type=_names(("exact", "unsigned", "signed")), default=["exact", "unsigned", "signed"],
                    help="reward systems (default exact,unsigned,signed)")
    ln.add_argument("--spaces", type=_names(("latent", "cdmp")), default=["latent", "cdmp"],
                    help="search spaces (default latent,cdmp)")
    ln.add_argument("--sigma-latent", type=float, default=0.35,
                    help="latent exploration, fraction of each latent variable's range (default 0.35)")
    ln.add_argument("--sigma-weights", type=float, default=None,
                    help="CDMP weight exploration, fraction of each dimension's largest weight "
                    "(default 0.005 for throwing, plus its two arm modes; 0.1 for synthetic)")
    _add_task(ln)
    _add_backend(ln)
    ln.add_argument("--quiet", action="store_true", help="no progress bar")
    ln.set_defaults(func=_run_learn)
