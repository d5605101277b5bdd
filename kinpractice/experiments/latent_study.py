"""The autoencoder paper's Fig. 3 on any task, and the comparison model: study, train, load.

- :func:`study_autoencoder` -- reconstruction error of the autoencoder (and PCA,
  and the mean movement) against database size and latent size L, through
  :func:`kinpractice.latent.study.reconstruction_study`, with the trajectory the
  task's setup says a vector stands for (``LatentSetup.trajectory``);
- :func:`study_findings` -- where the error settles;
- :func:`train_latent_model` / :func:`load_latent_model` -- the autoencoder
  D-100-50-L the learning comparison searches in (D the task's vector size).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, Callable

import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["study_autoencoder", "study_findings", "train_latent_model", "load_latent_model"]


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def study_findings(table: dict[str, Any], tolerance: float = 1.5) -> dict[str, Any]:
    """Where the reconstruction error of each model settles, read off the study table.

    For each model and error, with E(n, L) the table's error:

    - ``database_size``: the smallest n with median_L E(n, L) <= tolerance * median_L E(n_max, L);
    - ``latent_dim``: at the largest database, the smallest L with E(n_max, L) <= tolerance * min_L E(n_max, L).
    """
    out: dict[str, Any] = {"tolerance": tolerance}
    sizes, Ls = table["database_sizes"], table["latent_sizes"]
    for model in sorted({r["model"] for r in table["rows"]}):
        entry = {}
        for key in ("position_mse_m2", "orientation_mse_rad2"):
            grid = np.full((len(sizes), len(Ls)), np.nan)
            for r in table["rows"]:
                if r["model"] == model and r.get(key) is not None:
                    grid[sizes.index(r["database_size"]), Ls.index(r["latent_dim"])] = r[key]
            med = np.nanmedian(grid, axis=1) if np.isfinite(grid).any() else np.full(len(sizes), np.nan)
            last = grid[-1]
            settle_n = next((s for s, m in zip(sizes, med) if np.isfinite(m) and m <= tolerance * med[-1]), None)
            best = np.nanmin(last) if np.isfinite(last).any() else np.nan
            settle_L = next((L for L, e in zip(Ls, last) if np.isfinite(e) and e <= tolerance * best), None)
            entry[key] = {"database_size": settle_n, "latent_dim": settle_L,
                          "median_over_L_by_size": [None if not np.isfinite(m) else float(m) for m in med],
                          "largest_database_by_L": [None if not np.isfinite(e) else float(e) for e in last]}
        out[model] = entry
    return out


def _mean_movement_baseline(table: dict[str, Any], thetas: np.ndarray, rollout, seed: int) -> list[dict]:
    """The L = 0 model: every held-out movement "reconstructed" as the mean of the training movements.

    Same split as :func:`~kinpractice.latent.study.reconstruction_study` (test = first
    ``n_test`` of ``default_rng(seed).permutation(n)``, training = the first
    ``database_size`` of the rest) and the same errors (m^2, rad^2). A model whose error
    is not below this keeps nothing of the movements but their mean.
    """
    from kinpractice.latent.study import trajectories
    from kinpractice.primitives.quaternion import qangle

    order = np.random.default_rng(seed).permutation(len(thetas))
    test, pool = thetas[order[: table["n_test"]]], thetas[order[table["n_test"]:]]
    p, q = trajectories(rollout, test)
    out = []
    for size in table["database_sizes"]:
        pm, qm = trajectories(rollout, pool[:size].mean(axis=0, keepdims=True))
        out.append({"database_size": int(size),
                    "position_mse_m2": float(np.mean(np.sum((p - pm) ** 2, axis=-1))),
                    "orientation_mse_rad2": float(np.mean(qangle(q, np.broadcast_to(qm, q.shape)) ** 2))})
    return out


def study_autoencoder(
    setup,
    thetas: np.ndarray,
    layout: dict,
    out_dir,
    database_sizes=(25, 50, 100, 200, 400, 800),
    latent_sizes=tuple(range(2, 11)),
    n_test: int = 100,
    seed: int = 0,
    training: dict[str, Any] | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Fig. 3: run the reconstruction study, write ``study.json`` and the figures into ``out_dir``.

    ``thetas`` (n, D) are the collected vectors, ``layout`` their layout (the
    setup's ``trajectory(layout)`` turns a vector into its tool trajectory).
    Files: ``study.json`` (the table of
    :func:`~kinpractice.latent.study.reconstruction_study` plus ``findings``
    from :func:`study_findings`), ``autoencoder_position_mse.png``,
    ``autoencoder_orientation_mse.png``, ``pca_position_mse.png``,
    ``pca_orientation_mse.png`` (heat maps, database size x L) and
    ``ae_vs_pca.png`` (error against L at the largest database). Returns the table.
    """
    from kinpractice.latent import PCABaseline
    from kinpractice.latent.study import plot_ae_vs_pca, plot_study_heatmaps, reconstruction_study, save_table

    out = Path(out_dir)
    thetas = np.asarray(thetas, dtype=float)
    rollout = setup.trajectory(layout)
    table = reconstruction_study(thetas, rollout, database_sizes=database_sizes, latent_sizes=latent_sizes,
                                 n_test=n_test, seed=seed, training=training, progress=progress)
    table["findings"] = study_findings(table)
    # How concentrated the database's variance is: if the first few principal axes of the
    # standardized vectors hold little of it, the exploration noise dominates the database
    # and no L-dimensional code can keep what decides the outcome.
    k = int(min(10, thetas.shape[0], thetas.shape[1]))
    table["findings"]["pca_explained_variance_ratio_all_throws"] = \
        PCABaseline(latent_dim=k).fit(thetas).explained_variance_ratio_.tolist()
    table["findings"]["mean_throw_baseline"] = _mean_movement_baseline(table, thetas, rollout, seed)
    table["task"] = setup.name
    table["layout"] = dict(layout)
    if "tau" in layout:
        table["tau_s"] = float(layout["tau"])
    out.mkdir(parents=True, exist_ok=True)
    figures = plot_study_heatmaps(table, out, "autoencoder") + plot_study_heatmaps(table, out, "pca")
    figures.append(plot_ae_vs_pca(table, out / "ae_vs_pca.png"))
    table["figures"] = [Path(f).name for f in figures]
    save_table(table, out / "study.json")
    logger.info("study of %d %s vectors written to %s", len(thetas), setup.name, out)
    return table


def train_latent_model(setup, thetas: np.ndarray, latent_dim: int = 4, n_train: int = 200, seed: int = 0,
                       training: dict[str, Any] | None = None):
    """The comparison model: an autoencoder D-100-50-L trained on the first ``n_train`` collected vectors."""
    from kinpractice.latent import Autoencoder
    from kinpractice.latent.study import DEFAULT_TRAINING

    thetas = np.asarray(thetas, dtype=float)
    n_train = _positive_int(n_train, "training size")
    if thetas.ndim != 2 or len(thetas) == 0:
        raise ValueError(f"training vectors must be a non-empty (n, D) array, got shape {thetas.shape}")
    if len(thetas) < n_train:
        raise ValueError(f"the database holds {len(thetas)} collected movements, fewer than the {n_train} to train "
                         "on; collect more or pass a smaller training size")
    model = Autoencoder(latent_dim=latent_dim, input_dim=thetas.shape[1], seed=seed,
                        input_layout=setup.description or f"{setup.name} parameter vector")
    model.fit(thetas[:n_train], **dict(DEFAULT_TRAINING if training is None else training))
    return model


def load_latent_model(path, vector_size: int):
    """An autoencoder file for ``vector_size``-parameter movements; ValueError (one line) for a corrupt,
    foreign or misfit file."""
    from kinpractice.latent import Autoencoder

    return Autoencoder.load(path, expected_input_dim=int(vector_size))
