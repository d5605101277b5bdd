"""``kinpractice throw ...``: the autoencoder paper's throwing experiment step by step.

Aliases of ``kinpractice latent collect|study|learn`` (:mod:`kinpractice.commands.latent`)
for the throwing tasks, chosen with ``--task``:

- ``throw collect --db throws.db --rollouts N``: PoWER in CDMP space learns to
  hit targets, every roll-out goes into the database (resumable, parallel);
- ``throw study-autoencoder --db throws.db --out DIR``: Fig. 3 (table as JSON, heat maps as PNG);
- ``throw learn --db throws.db [--model FILE] --out DIR``: Figs. 4-5, latent versus CDMP space.
"""

from __future__ import annotations


def register(subparsers) -> None:
    from kinpractice.commands.latent import add_step_parsers

    p = subparsers.add_parser("throw", help="throwing (the autoencoder paper): collect roll-outs, autoencoder "
                              "study, latent learning (= kinpractice latent ... throwing)")
    sub = p.add_subparsers(dest="throw_command", metavar="STEP")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    for parser in add_step_parsers(sub, task_argument=False, names=("collect", "study-autoencoder", "learn")).values():
        parser.add_argument("--task", choices=("throwing", "synthetic"), default="throwing",
                            help="throwing: the pybullet Talos arm with the elastic spoon (default); "
                            "synthetic: the numpy ballistic stand-in (seconds)")


# ``kinpractice reproduce throwing`` (commands/reproduce.py) takes its options and runner from here.
from kinpractice.commands.latent import add_reproduce_arguments, run_reproduce  # noqa: E402,F401
