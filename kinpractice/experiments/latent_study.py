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

__all__ = ["study_autoencoder", "study_findings", "settles_at", "pca_spectrum", "PLATEAU_REL_TOL", "train_latent_model", "load_latent_model"]


def _positive_int(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


#: An error has settled at x (a database size, or L) when no larger x of the table lowers it by
#: more than this fraction: E(x') >= (1 - PLATEAU_REL_TOL) E(x) for every x' > x.
PLATEAU_REL_TOL = 0.10


def settles_at(xs, values, rel_tol: float = PLATEAU_REL_TOL) -> dict[str, Any]:
    """Where a curve E(x) settles by the plateau criterion (:data:`PLATEAU_REL_TOL`).

    Returns ``{"settles_at", "settled", "rel_tol"}``: ``settles_at`` the smallest x after which no
    larger x lowers the error by more than ``rel_tol``; only the last x qualifying says nothing
    (the curve may still fall beyond the table), so then ``settled`` is False and ``settles_at`` None.
    Missing (None / NaN) values are skipped.
    """
    pts = [(x, float(v)) for x, v in zip(xs, values) if v is not None and np.isfinite(v)]
    out = {"settles_at": None, "settled": False, "rel_tol": float(rel_tol)}
    for i, (x, v) in enumerate(pts[:-1]):
        if all(w >= (1.0 - rel_tol) * v for _, w in pts[i + 1:]):
            out.update(settles_at=x, settled=True)
            break
    return out


def study_findings(table: dict[str, Any], rel_tol: float = PLATEAU_REL_TOL) -> dict[str, Any]:
    """Where the reconstruction error of each model settles, read off the study table.

    For each model and error, with E(n, L) the table's error (mean over training seeds):

    - ``database_size``: :func:`settles_at` over n of median_L E(n, L), and of E(n, L) per L;
    - ``latent_dim``: :func:`settles_at` over L of E(n_max, L), at the largest database.

    The mean throw (L = 0) gets the database-size criterion alone. ``autoencoder_vs_pca``
    lists, per L at the largest database, the autoencoder's error over PCA's (below 1: better).
    """
    out: dict[str, Any] = {"rel_tol": rel_tol,
                           "criterion": "smallest x after which no larger x lowers the error by more than rel_tol"}
    sizes, Ls = table["database_sizes"], table["latent_sizes"]
    grids: dict[str, dict[str, np.ndarray]] = {}
    for model in sorted({r["model"] for r in table["rows"]}):
        entry = {}
        for key in ("position_mse_m2", "orientation_mse_rad2"):
            grid = np.full((len(sizes), len(Ls)), np.nan)
            for r in table["rows"]:
                if r["model"] == model and r.get(key) is not None:
                    grid[sizes.index(r["database_size"]), Ls.index(r["latent_dim"])] = r[key]
            grids.setdefault(model, {})[key] = grid
            med = [float(np.nanmedian(row)) if np.isfinite(row).any() else None for row in grid]
            last = [None if not np.isfinite(e) else float(e) for e in grid[-1]]
            entry[key] = {"database_size": settles_at(sizes, med, rel_tol),
                          "database_size_by_L": {str(L): settles_at(sizes, grid[:, j], rel_tol)["settles_at"]
                                                 for j, L in enumerate(Ls)},
                          "latent_dim": settles_at(Ls, last, rel_tol),
                          "median_over_L_by_size": med, "largest_database_by_L": last}
        out[model] = entry
    if table.get("mean_throw"):
        out["mean_throw"] = {key: {"database_size": settles_at(sizes, [b[key] for b in table["mean_throw"]], rel_tol),
                                   "by_size": [b[key] for b in table["mean_throw"]]}
                             for key in ("position_mse_m2", "orientation_mse_rad2")}
    if "autoencoder" in grids and "pca" in grids:
        out["autoencoder_vs_pca"] = {
            key: {str(L): (None if not (np.isfinite(a) and np.isfinite(p) and p > 0) else float(a / p))
                  for L, a, p in zip(Ls, grids["autoencoder"][key][-1], grids["pca"][key][-1])}
            for key in ("position_mse_m2", "orientation_mse_rad2")}
    return out


def pca_spectrum(thetas: np.ndarray) -> dict[str, Any]:
    """Explained-variance ratios of the standardized vectors (each entry shifted to mean 0 and
    scaled to unit variance; entries that never vary are left out), all components.

    If a few components held the bulk of the variance, the database would be low-dimensional
    by construction (e.g. explored along a few hand-designed directions).
    """
    X = np.asarray(thetas, dtype=float)
    if X.ndim != 2 or len(X) < 2:
        raise ValueError(f"a PCA spectrum needs at least 2 vectors (n, D), got shape {X.shape}")
    std = X.std(axis=0)
    varying = std > 1e-12 * max(1.0, float(np.abs(X).max()))
    Z = (X[:, varying] - X[:, varying].mean(axis=0)) / std[varying]
    sv = np.linalg.svd(Z, compute_uv=False)
    var = sv**2
    ratio = var / var.sum()
    cum = np.cumsum(ratio)
    return {"explained_variance_ratio": [float(v) for v in ratio],
            "cumulative": {str(k): float(cum[min(k, len(cum)) - 1]) for k in (1, 2, 4, 10)},
            "components_for_90_percent": int(np.searchsorted(cum, 0.9) + 1),
            "varying_entries": int(varying.sum()), "entries": int(X.shape[1]), "vectors": int(len(X))}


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
    groups=None,
    training_seeds=None,
) -> dict[str, Any]:
    """Fig. 3: run the reconstruction study, write ``study.json`` and the figures into ``out_dir``.

    ``thetas`` (n, D) are the collected vectors, ``layout`` their layout (the
    setup's ``trajectory(layout)`` turns a vector into its tool trajectory);
    ``groups`` the target of each (the test throws are then whole held-out targets) and
    ``training_seeds`` the seeds of the training subsets and networks
    (:func:`~kinpractice.latent.study.reconstruction_study`).
    Files: ``study.json`` (the table plus ``findings`` from :func:`study_findings`),
    ``autoencoder_position_mse.png``, ``autoencoder_orientation_mse.png``,
    ``pca_position_mse.png``, ``pca_orientation_mse.png`` (heat maps, database size x L) and
    ``ae_vs_pca.png`` (error against L at the largest database, the mean throw as a line).
    Returns the table.
    """
    from kinpractice.latent.study import plot_ae_vs_pca, plot_study_heatmaps, reconstruction_study, save_table

    out = Path(out_dir)
    thetas = np.asarray(thetas, dtype=float)
    rollout = setup.trajectory(layout)
    table = reconstruction_study(thetas, rollout, database_sizes=database_sizes, latent_sizes=latent_sizes,
                                 n_test=n_test, seed=seed, training=training, progress=progress, groups=groups,
                                 training_seeds=training_seeds)
    table["findings"] = study_findings(table)
    table["findings"]["pca_spectrum_all_throws"] = pca_spectrum(thetas)
    table["findings"]["mean_throw_baseline"] = table["mean_throw"]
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
