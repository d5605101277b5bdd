"""Figures of the latent-versus-parameter-space comparison (matplotlib ``Figure``, PNG; no backend is chosen).

- :func:`plot_error_curves` -- Fig. 4 of the autoencoder paper: mean task error
  per iteration, one panel per search space, one line per reward system, shaded
  between the 25th and 75th percentile over the runs (failed roll-outs left out);
- :func:`plot_first_hit` -- Fig. 5: mean and maximum number of roll-outs until
  the first success, per reward system and search space, a run without one
  counted as the budget + 1 (the successes are written above the bars).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

__all__ = ["plot_error_curves", "plot_first_hit"]

COLORS = {"exact": "tab:red", "unsigned": "tab:green", "signed": "tab:blue"}
SPACE_TITLES = {"cdmp": "PoWER in parameter (DMP) space", "latent": "PoWER in latent space"}


def _figure(**kwargs):
    # A bare Figure draws with the Agg canvas and leaves the user's pyplot backend alone.
    from matplotlib.figure import Figure

    return Figure(**kwargs)


def plot_error_curves(result: dict[str, Any], path, error_label: str = "error") -> str:
    """Fig. 4 from a :func:`~kinpractice.experiments.latent_learn.compare_spaces` result; returns the path."""
    spaces = list(result["cases"])
    fig = _figure(figsize=(5.5 * len(spaces), 4))
    axes = fig.subplots(1, len(spaces), sharey=True, squeeze=False)
    unit = None
    for ax, space in zip(axes[0], spaces):
        for reward, case in result["cases"][space].items():
            unit = case.get("error_unit", unit)
            e = np.array([[np.nan if v is None else v for v in row] for row in case["errors"]], dtype=float)
            it = np.arange(1, e.shape[1] + 1)
            with np.errstate(all="ignore"):
                ok = np.isfinite(e).any(axis=0)
                mean = np.full(e.shape[1], np.nan)
                lo, hi = mean.copy(), mean.copy()
                mean[ok] = np.nanmean(e[:, ok], axis=0)
                lo[ok], hi[ok] = np.nanpercentile(e[:, ok], [25, 75], axis=0)
            ax.plot(it, mean, color=COLORS.get(reward), label=reward)
            ax.fill_between(it, lo, hi, color=COLORS.get(reward), alpha=0.2)
        dim = next(iter(result["cases"][space].values())).get("search_dim")
        ax.set_title(SPACE_TITLES.get(space, space) + (f", {dim} dimensions" if dim else ""))
        ax.set_xlabel("iteration (roll-out)")
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0][0].set_ylabel(f"{error_label} [{unit}]" if unit else error_label)
    fig.tight_layout()
    fig.savefig(os.fspath(path), dpi=100)
    return os.fspath(path)


def plot_first_hit(result: dict[str, Any], path) -> str:
    """Fig. 5: bars of the mean (left, with the standard deviation over runs) and maximum (right) roll-outs
    until the first success, a run without one counted as the budget + 1 (so no case hides its misses;
    the successes are written above the bars); returns the path."""
    summary = result["summary"]
    spaces = list(summary)
    rewards = list(next(iter(summary.values())))
    fig = _figure(figsize=(11, 4.5))
    axes = fig.subplots(1, 2)
    width = 0.8 / len(spaces)

    def worst(info):
        return info["n_iterations"] + 1 if info["runs_with_hit"] < info["runs"] else info["max_throws_to_first_hit"]

    budget = max(summary[s][r]["n_iterations"] for s in spaces for r in rewards)
    for ax, which, title in zip(axes, ("mean", "max"),
                                ("mean roll-outs until the first success (misses as budget + 1)",
                                 "maximum roll-outs until the first success (misses as budget + 1)")):
        for k, space in enumerate(spaces):
            infos = [summary[space][r] for r in rewards]
            x = np.arange(len(rewards)) + (k - (len(spaces) - 1) / 2) * width
            if which == "mean":
                values = [i["mean_throws_to_first_hit_misses_as_budget_plus_1"] for i in infos]
                err = [i["std_throws_to_first_hit_misses_as_budget_plus_1"] for i in infos]
                bars = ax.bar(x, values, width, yerr=err, capsize=3, label=space)
            else:
                bars = ax.bar(x, [worst(i) for i in infos], width, label=space)
            for b, info in zip(bars, infos):
                ax.annotate(f"{info['runs_with_hit']}/{info['runs']}", (b.get_x() + b.get_width() / 2, b.get_height()),
                            ha="center", va="bottom", fontsize=7)
        ax.axhline(budget + 1, color="gray", linestyle=":", linewidth=1)
        ax.set_xticks(np.arange(len(rewards)), rewards)
        ax.set_ylim(0, 1.25 * (budget + 1))
        ax.set_ylabel("roll-outs")
        ax.set_title(title, fontsize=9)
        ax.legend(title="space (successes/runs)", fontsize=7, title_fontsize=7, loc="upper left", ncol=len(spaces))
    fig.tight_layout()
    fig.savefig(os.fspath(path), dpi=100)
    return os.fspath(path)
