"""Reconstruction study of the autoencoder paper, Fig. 3: trajectory error against database size and latent size.

For every database size n and latent size L, a model (the autoencoder and, for
comparison, PCA at the same L) is fitted on the first n vectors of a seeded
permutation of the training pool, and each held-out test vector theta is
passed through it, theta' = h(g(theta)). Both are rolled out by the caller's
``decode_rollout(theta) -> (positions (T, 3) metres, quaternions (T, 4) w-first)``,
and the errors are

    position MSE    = mean over test throws and time steps of ||p'(t) - p(t)||^2      [m^2]
    orientation MSE = mean over test throws and time steps of angle(q'(t), q(t))^2   [rad^2]

where angle(q', q) = 2 ||log(q' * conj(q))|| is the rotation angle between the
two orientations (sign of the quaternion product chosen so q and -q agree;
:func:`kinpractice.primitives.quaternion.qangle`). The position error is the
squared Euclidean distance per time step (not divided by 3).

The test set is fixed for the whole study and never seen by any model; the
training subsets are nested (a larger database contains every smaller one), as
if the database had grown over time, which isolates the effect of its size.
The paper reports that the error settles for databases above 200 examples and L > 4.
"""

from __future__ import annotations

import json
import logging
import os
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from kinpractice.primitives.quaternion import qangle

from .autoencoder import Autoencoder
from .pca import PCABaseline

logger = logging.getLogger(__name__)

__all__ = ["reconstruction_study", "held_out_split", "trajectories", "cartesian_dmp_rollout", "CartesianDMPRollout", "plot_study_heatmaps", "plot_ae_vs_pca", "save_table"]

TABLE_FORMAT = "kinpractice.latent.reconstruction_study"
DEFAULT_DATABASE_SIZES = (25, 50, 100, 200, 400, 800)
DEFAULT_LATENT_SIZES = tuple(range(2, 11))
DEFAULT_TRAINING = {"max_epochs": 2000, "patience": 100, "val_fraction": 0.2, "batch_size": 32, "lr": 1e-3}

Rollout = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


class CartesianDMPRollout:
    """``decode_rollout`` for the autoencoder paper's throw vector (164 values for N = 25): CartesianDMP open-loop rollout.

    ``rollout(theta)`` is ``kinpractice.primitives.CartesianDMP.from_vector(theta, tau,
    n_basis).rollout(dt)``; :meth:`batch` rolls out many vectors at once with
    ``cartesian_rollout_batch`` (same integrator, vectorized), which the study uses.

    Parameters
    ----------
    tau : float
        Duration of the movement, seconds (not part of the vector, the autoencoder paper's eq. 11).
    dt : float
        Output sample step, seconds.
    n_basis : int
        Basis functions per dimension (25 in the autoencoder paper).
    """

    def __init__(self, tau: float, dt: float = 0.01, n_basis: int = 25) -> None:
        if not (tau > 0 and dt > 0):
            raise ValueError(f"tau and dt must be positive seconds, got tau={tau}, dt={dt}")
        self.tau, self.dt, self.n_basis = float(tau), float(dt), int(n_basis)

    def __call__(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from kinpractice.primitives import CartesianDMP

        traj = CartesianDMP.from_vector(theta, self.tau, n_basis=self.n_basis).rollout(dt=self.dt)
        return traj.positions, traj.quaternions

    def batch(self, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        from kinpractice.primitives import cartesian_rollout_batch

        traj = cartesian_rollout_batch(thetas, tau=self.tau, n_basis=self.n_basis, dt=self.dt)
        return traj.positions, traj.quaternions


def cartesian_dmp_rollout(tau: float, dt: float = 0.01, n_basis: int = 25) -> CartesianDMPRollout:
    """The default ``decode_rollout`` of the throwing study (see :class:`CartesianDMPRollout`)."""
    return CartesianDMPRollout(tau, dt, n_basis)


def trajectories(decode_rollout: Rollout, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (B, T, 3) and quaternions (B, T, 4) of vectors (B, D) by ``decode_rollout`` (its ``batch`` if any)."""
    batch = getattr(decode_rollout, "batch", None)
    if batch is not None:
        # A rollout object may offer a vectorized path: (B, D) -> (B, T, 3), (B, T, 4).
        p, q = (np.asarray(a, dtype=float) for a in batch(thetas))
        if p.ndim != 3 or p.shape[0] != len(thetas) or p.shape[2] != 3 or q.shape != p.shape[:2] + (4,):
            raise ValueError(f"decode_rollout.batch must return (B, T, 3) and (B, T, 4); got {p.shape} and {q.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise ValueError("decode_rollout.batch returned non-finite values")
        return p, q
    positions, quaternions = [], []
    for i, theta in enumerate(thetas):
        p, q = decode_rollout(theta)
        p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or q.shape != (p.shape[0], 4):
            raise ValueError(
                f"decode_rollout must return positions (T, 3) and quaternions (T, 4); got {p.shape} and "
                f"{q.shape} for vector {i}"
            )
        if positions and p.shape != positions[0].shape:
            raise ValueError(
                f"decode_rollout returned {p.shape[0]} time steps for vector {i} but {positions[0].shape[0]} "
                f"before; the study compares trajectories step by step and needs a fixed duration"
            )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise ValueError(f"decode_rollout returned non-finite values for vector {i}")
        positions.append(p)
        quaternions.append(q)
    return np.array(positions), np.array(quaternions)


def _trajectory_errors(ref: tuple[np.ndarray, np.ndarray], rec: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
    pos_mse = float(np.mean(np.sum((rec[0] - ref[0]) ** 2, axis=-1)))
    ori_mse = float(np.mean(qangle(rec[1], ref[1]) ** 2))
    return pos_mse, ori_mse


def _clip_sizes(sizes: Iterable[int], available: int) -> list[int]:
    out = sorted({min(int(n), available) for n in sizes})
    return out


def held_out_split(n: int, n_test: int, seed: int, groups=None) -> tuple[np.ndarray, np.ndarray]:
    """``(test indices, pool indices)`` of ``n`` vectors.

    Without ``groups``: the first ``n_test`` of ``default_rng(seed).permutation(n)`` are the
    test vectors, the rest (in that order) the pool. With ``groups`` (one label per vector, e.g.
    the target it was learned at): whole groups are held out, in the order of a seeded
    permutation of the labels, until at least ``n_test`` vectors are held out; the pool is every
    vector of the other groups (in index order). No test vector then shares a group with a
    training vector, so a model cannot score by remembering throws of the same target.
    """
    if groups is None:
        order = np.random.default_rng(seed).permutation(n)
        return order[:n_test], order[n_test:]
    groups = np.asarray(groups)
    if groups.shape != (n,):
        raise ValueError(f"groups must hold one label per vector ({n}), got shape {groups.shape}")
    labels = np.unique(groups)
    test_labels = []
    count = 0
    for g in np.random.default_rng(seed).permutation(labels):
        if count >= n_test:
            break
        test_labels.append(g)
        count += int(np.sum(groups == g))
    held = np.isin(groups, test_labels)
    if held.all():
        raise ValueError(f"holding out {n_test} vectors by group leaves no training data ({len(labels)} groups); "
                         "lower n_test or collect more targets")
    return np.flatnonzero(held), np.flatnonzero(~held)


def reconstruction_study(
    X,
    decode_rollout: Rollout,
    database_sizes: Sequence[int] = DEFAULT_DATABASE_SIZES,
    latent_sizes: Sequence[int] = DEFAULT_LATENT_SIZES,
    n_test: int = 100,
    seed: int = 0,
    models: Sequence[str] = ("autoencoder", "pca"),
    hidden: Sequence[int] = (100, 50),
    training: dict[str, Any] | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    groups=None,
    training_seeds: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Run the Fig. 3 study and return a JSON-able table.

    Parameters
    ----------
    X : array_like (n, D)
        Parameter vectors (e.g. every rollout recorded while learning to throw).
    decode_rollout : callable
        theta (D,) -> (positions (T, 3) metres, quaternions (T, 4) (w, x, y, z)). If it has a
        ``batch`` method ((B, D) -> (B, T, 3), (B, T, 4)), that is used instead, e.g.
        :class:`CartesianDMPRollout` from :func:`cartesian_dmp_rollout`.
    database_sizes : sequence of int
        Training-set sizes; a size above the pool is trained on the whole pool, logged as a
        warning and listed in the table's ``clipped_sizes`` (requested -> used).
    latent_sizes : sequence of int
        Values of L (the paper: 2..10).
    n_test : int
        Held-out vectors (at least this many with ``groups``), drawn once with ``seed``
        (:func:`held_out_split`).
    models : sequence of {"autoencoder", "pca"}
    training : dict or None
        Keyword arguments of :meth:`Autoencoder.fit` (defaults ``DEFAULT_TRAINING``).
    progress : callable or None
        Called after each fitted model with ``{"done", "total", "model", "database_size", "latent_dim", ...}``.
    groups : array_like (n,) or None
        Label of each vector (the target it was learned at); the test set is whole groups.
    training_seeds : sequence of int or None
        Each seed s draws its own order of the pool (nested subsets within a seed) and
        initializes the autoencoder; the table reports the mean and spread over seeds.
        None: one seed, ``seed``, with the pool in the order of the split (as before groups).

    Returns
    -------
    dict
        ``rows``: one entry per (model, database_size, latent_dim) with the mean over training
        seeds of ``position_mse_m2``, ``orientation_mse_rad2``, ``parameter_mse_standardized``
        (MSE of the reconstructed vectors in the model's standardized units, comparable across
        models), their ``*_std`` over seeds (ddof 0) and ``per_seed`` values; ``mean_throw``: the
        same errors per database size of the L = 0 model (every test vector replaced by the mean
        of the training vectors).
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or not np.all(np.isfinite(X)):
        raise ValueError(f"X must be a finite (n, D) array of parameter vectors, got shape {X.shape}")
    unknown = set(models) - {"autoencoder", "pca"}
    if unknown or not models:
        raise ValueError(f"models must be a non-empty subset of ('autoencoder', 'pca'), got {list(models)}")
    n, D = X.shape
    if not (1 <= n_test <= n - 3):
        raise ValueError(f"n_test must be between 1 and n - 3 = {n - 3} so training data remains, got {n_test}")
    if not latent_sizes or any(int(L) != L or L < 1 for L in latent_sizes):
        raise ValueError(f"latent_sizes must be positive integers, got {list(latent_sizes)}")
    if not database_sizes or any(int(m) != m or m < 3 for m in database_sizes):
        raise ValueError(f"database_sizes must be integers >= 3, got {list(database_sizes)}")
    fit_kwargs = dict(DEFAULT_TRAINING if training is None else training)

    test_idx, pool_idx = held_out_split(n, n_test, seed, groups)
    if training_seeds is None:
        seeds = [int(seed)]
        orders = {int(seed): pool_idx}
    else:
        seeds = [int(s) for s in training_seeds]
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"training_seeds must be distinct integers, got {list(training_seeds)}")
        orders = {s: pool_idx[np.random.default_rng([int(seed), s]).permutation(len(pool_idx))] for s in seeds}
    test = X[test_idx]
    sizes = _clip_sizes(database_sizes, len(pool_idx))
    # Holding out whole targets leaves a pool that need not hold every requested size: such a size
    # is trained on the whole pool instead, and the table says so.
    clipped = {str(int(m)): int(len(pool_idx)) for m in sorted(set(database_sizes)) if m > len(pool_idx)}
    if clipped:
        logger.warning("the training pool holds %d vectors after holding out %d test vectors: database sizes %s "
                       "are trained on the whole pool", len(pool_idx), len(test_idx), ", ".join(clipped))
    if sizes[0] < 3:
        raise ValueError(f"the training pool holds {len(pool_idx)} vectors, too few for a study")
    Ls = sorted({int(L) for L in latent_sizes})
    reference = trajectories(decode_rollout, test)
    keys = ("position_mse_m2", "orientation_mse_rad2", "parameter_mse_standardized")

    per: dict[tuple, list[dict[str, Any]]] = {}
    baseline: dict[int, list[dict[str, float]]] = {}
    total, done = len(models) * len(sizes) * len(Ls) * len(seeds), 0
    for s in seeds:
        pool = X[orders[s]]
        for size in sizes:
            train = pool[:size]
            pm, qm = trajectories(decode_rollout, train.mean(axis=0, keepdims=True))
            baseline.setdefault(size, []).append({
                "position_mse_m2": float(np.mean(np.sum((reference[0] - pm) ** 2, axis=-1))),
                "orientation_mse_rad2": float(np.mean(qangle(reference[1], np.broadcast_to(qm, reference[1].shape))
                                                      ** 2))})
        for model_name in models:
            for size in sizes:
                train = pool[:size]
                for L in Ls:
                    row: dict[str, Any] = {"seed": s}
                    if model_name == "autoencoder":
                        model = Autoencoder(latent_dim=L, hidden=hidden, input_dim=D, seed=s)
                        hist = model.fit(train, **fit_kwargs)
                        row.update(epochs=hist["epochs_run"], best_val_loss=hist["best_val_loss"])
                    elif L > min(size, D):
                        model = None
                        row["note"] = f"PCA needs at least L={L} examples"
                    else:
                        model = PCABaseline(latent_dim=L).fit(train)
                    if model is not None:
                        rec = model.reconstruct(test)
                        # Both models standardize with the same statistics of `train`, so this column
                        # compares them in one unit system.
                        row["parameter_mse_standardized"] = float(np.mean(((rec - test) / model.scaler_.scale_)
                                                                          ** 2))
                        pos, ori = _trajectory_errors(reference, trajectories(decode_rollout, rec))
                        row.update(position_mse_m2=pos, orientation_mse_rad2=ori)
                    per.setdefault((model_name, size, L), []).append(row)
                    done += 1
                    if progress is not None:
                        progress({"done": done, "total": total, "model": model_name, "database_size": size,
                                  "latent_dim": L, **row})
    rows: list[dict[str, Any]] = []
    for model_name in models:
        for size in sizes:
            for L in Ls:
                runs = per[(model_name, size, L)]
                row = {"model": model_name, "database_size": size, "latent_dim": L}
                for k in keys:
                    vals = [r[k] for r in runs if r.get(k) is not None]
                    row[k] = float(np.mean(vals)) if vals else None
                    row[k + "_std"] = float(np.std(vals)) if vals else None
                if model_name == "autoencoder":
                    row["epochs"] = [r["epochs"] for r in runs]
                    row["best_val_loss"] = float(np.mean([r["best_val_loss"] for r in runs]))
                if any("note" in r for r in runs):
                    row["note"] = runs[0]["note"]
                row["per_seed"] = runs
                rows.append(row)
    mean_throw = []
    for size in sizes:
        b = baseline[size]
        mean_throw.append({"database_size": size, **{k: float(np.mean([v[k] for v in b])) for k in keys[:2]},
                           **{k + "_std": float(np.std([v[k] for v in b])) for k in keys[:2]},
                           "per_seed": b})
    test_groups = None if groups is None else sorted({int(g) for g in np.asarray(groups)[test_idx]})
    return {
        "format": TABLE_FORMAT,
        "version": 2,
        "n_examples": n,
        "n_test": int(len(test_idx)),
        "n_test_requested": int(n_test),
        "split": "by group (held-out targets)" if groups is not None else "by vector",
        "test_groups": test_groups,
        "training_pool": int(len(pool_idx)),
        "input_dim": D,
        "seed": seed,
        "training_seeds": seeds,
        "database_sizes": sizes,
        "clipped_sizes": clipped,
        "latent_sizes": Ls,
        "hidden": [int(h) for h in hidden],
        "training": fit_kwargs,
        "errors": {
            "position_mse_m2": "mean over test throws and time steps of ||p_rec - p_orig||^2, m^2",
            "orientation_mse_rad2": "mean over test throws and time steps of angle(q_rec * conj(q_orig))^2, rad^2",
        },
        "rows": rows,
        "mean_throw": mean_throw,
    }


def _grid(table: dict[str, Any], model: str, key: str) -> np.ndarray:
    sizes, Ls = table["database_sizes"], table["latent_sizes"]
    grid = np.full((len(sizes), len(Ls)), np.nan)
    for row in table["rows"]:
        if row["model"] == model and row.get(key) is not None:
            grid[sizes.index(row["database_size"]), Ls.index(row["latent_dim"])] = row[key]
    return grid


def plot_study_heatmaps(table: dict[str, Any], out_dir: str | os.PathLike, model: str = "autoencoder") -> list[str]:
    """Write ``<model>_position_mse.png`` and ``<model>_orientation_mse.png`` (database size x L, log colours)."""
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    os.makedirs(out_dir, exist_ok=True)
    paths = []
    for key, label in (("position_mse_m2", "position MSE [m$^2$]"), ("orientation_mse_rad2", "orientation MSE [rad$^2$]")):
        grid = _grid(table, model, key)
        finite = grid[np.isfinite(grid) & (grid > 0)]
        if finite.size == 0 and key == "orientation_mse_rad2" and np.all(grid[np.isfinite(grid)] == 0):
            # A movement without a tool orientation (a joint path with no tool frame) reconstructs
            # it exactly: there is nothing to draw on a log scale.
            continue
        if finite.size == 0:
            raise ValueError(f"table holds no positive {key} values for model {model!r}")
        # A bare Figure draws with the Agg canvas and leaves the user's pyplot backend alone.
        fig = Figure(figsize=(6, 4))
        ax = fig.subplots()
        im = ax.imshow(grid, origin="lower", aspect="auto", norm=LogNorm(vmin=finite.min(), vmax=finite.max()),
                       cmap="viridis")
        ax.set_xticks(range(len(table["latent_sizes"])), [str(L) for L in table["latent_sizes"]])
        ax.set_yticks(range(len(table["database_sizes"])), [str(s) for s in table["database_sizes"]])
        ax.set_xlabel("latent size L")
        ax.set_ylabel("database size")
        ax.set_title(f"{model}: {label}")
        fig.colorbar(im, ax=ax, label=label)
        fig.tight_layout()
        path = os.path.join(os.fspath(out_dir), f"{model}_{key.rsplit('_', 1)[0]}.png")
        fig.savefig(path, dpi=100)
        paths.append(path)
    return paths


def plot_ae_vs_pca(table: dict[str, Any], path: str | os.PathLike, database_size: int | None = None) -> str:
    """Curves of position and orientation MSE against L for the autoencoder and PCA at one database size
    (default the largest), log scale; written as PNG to ``path``."""
    from matplotlib.figure import Figure

    sizes = table["database_sizes"]
    size = sizes[-1] if database_size is None else int(database_size)
    if size not in sizes:
        raise ValueError(f"database_size {size} is not in the table (it has {sizes})")
    fig = Figure(figsize=(9, 3.5))
    axes = fig.subplots(1, 2)
    for ax, (key, label) in zip(axes, (("position_mse_m2", "position MSE [m$^2$]"),
                                       ("orientation_mse_rad2", "orientation MSE [rad$^2$]"))):
        for model, style in (("autoencoder", "o-"), ("pca", "s--")):
            pts = sorted((r["latent_dim"], r[key]) for r in table["rows"]
                         if r["model"] == model and r["database_size"] == size and r.get(key) is not None)
            if pts:
                ax.plot(*zip(*pts), style, label=model)
        base = [b[key] for b in table.get("mean_throw", []) if b["database_size"] == size]
        if base:
            ax.axhline(base[0], color="gray", linestyle=":", label="mean throw (L = 0)")
        ax.set_yscale("log")
        ax.set_xlabel("latent size L")
        ax.set_ylabel(label)
        ax.legend()
    fig.suptitle(f"reconstruction error, database of {size}")
    fig.tight_layout()
    fig.savefig(os.fspath(path), dpi=100)
    return os.fspath(path)


def save_table(table: dict[str, Any], path: str | os.PathLike) -> None:
    """Write the study table as JSON."""
    tmp = os.fspath(path) + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(table, fh, indent=1)
    os.replace(tmp, os.fspath(path))  # an interrupted write never leaves half a table behind
