"""Linear baseline for the autoencoder: PCA at the same latent size L.

Same standardization and the same encode/decode API as
:class:`~kinpractice.latent.autoencoder.Autoencoder`, so a study can swap one
for the other. With standardized vectors x_n and the first L principal axes
V (L, D) and their mean m:

    encode  z = V (x_n - m)
    decode  x_n' = V^T z + m

This is the best linear L-dimensional reconstruction in the least-squares sense
(Eckart-Young), i.e. what the autoencoder must beat to justify its nonlinearity.
Principal axes come from scikit-learn's ``PCA(svd_solver="full")`` (deterministic);
encode/decode are plain numpy so a loaded model needs no scikit-learn object.
"""

from __future__ import annotations

import os

import numpy as np

from ._model_file import read_model_file, require_array, write_model_file
from .normalization import LatentCodec, Standardizer, as_batch

FORMAT_NAME = "kinpractice.latent.pca"
FORMAT_VERSION = 1


class PCABaseline(LatentCodec):
    """PCA of standardized parameter vectors with the autoencoder's API.

    Parameters
    ----------
    latent_dim : int
        L, number of principal components kept.
    std_floor : float
        Smallest per-dimension scale of the standardization, in parameter units.

    Attributes
    ----------
    components_ : ndarray (L, D)
    scaler_ : Standardizer
        Per-dimension mean and scale of the fitting data (stored with the model).
    explained_variance_ratio_ : ndarray (L,)
    latent_low_, latent_high_ : ndarray (L,)
        Range of the encoded fitting data (PCA codes are unbounded; this is where the data lies).
    """

    def __init__(self, latent_dim: int = 4, std_floor: float = 1e-6, input_layout: str | None = None) -> None:
        if int(latent_dim) != latent_dim or latent_dim < 1:
            raise ValueError(f"latent_dim must be a positive integer, got {latent_dim!r}")
        self.latent_dim = int(latent_dim)
        self.std_floor = float(std_floor)
        self.input_layout = input_layout
        self.input_dim: int | None = None

    def fit(self, X) -> "PCABaseline":
        from sklearn.decomposition import PCA

        X = np.asarray(X, dtype=float)
        if X.ndim != 2:
            raise ValueError(f"X must be a (n, D) array of parameter vectors, got shape {X.shape}")
        X, _ = as_batch(X, X.shape[1], "X")
        if self.latent_dim > min(X.shape):
            raise ValueError(
                f"PCA with L={self.latent_dim} needs at least L examples and L dimensions, got X of shape {X.shape}"
            )
        self.input_dim = X.shape[1]
        self.scaler_ = Standardizer(self.std_floor).fit(X)
        pca = PCA(n_components=self.latent_dim, svd_solver="full").fit(self.scaler_.transform(X))
        self.components_ = pca.components_.astype(float)
        self.pca_mean_ = pca.mean_.astype(float)
        self.explained_variance_ratio_ = pca.explained_variance_ratio_.astype(float)
        z = self.encode(X)
        self.latent_low_, self.latent_high_ = z.min(axis=0), z.max(axis=0)
        return self

    def _require_fitted(self) -> None:
        if not hasattr(self, "components_"):
            raise ValueError("the PCA baseline is not fitted: call fit(X) or PCABaseline.load(path) first")

    def encode(self, theta) -> np.ndarray:
        """Parameter vectors (B, D) or (D,) -> principal-component codes (B, L) or (L,)."""
        self._require_fitted()
        x, single = as_batch(theta, self.input_dim, "theta")
        z = (self.scaler_.transform(x) - self.pca_mean_) @ self.components_.T
        return z[0] if single else z

    def decode(self, z) -> np.ndarray:
        """Codes (B, L) or (L,) -> parameter vectors (B, D) or (D,) in their own units."""
        self._require_fitted()
        zz, single = as_batch(z, self.latent_dim, "latent code z")
        theta = self.scaler_.inverse_transform(zz @ self.components_ + self.pca_mean_)
        return theta[0] if single else theta

    def save(self, path: str | os.PathLike) -> None:
        """Write to one ``.npz`` file that loads without running code."""
        self._require_fitted()
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "input_dim": self.input_dim,
                "latent_dim": self.latent_dim, "std_floor": self.std_floor, "input_layout": self.input_layout}
        write_model_file(path, meta, {
            "pca.components": self.components_, "pca.mean": self.pca_mean_,
            "pca.explained_variance_ratio": self.explained_variance_ratio_,
            "norm.mean": self.scaler_.mean_, "norm.scale": self.scaler_.scale_,
            "latent.low": self.latent_low_, "latent.high": self.latent_high_,
        })

    @classmethod
    def load(cls, path: str | os.PathLike, expected_input_dim: int | None = None) -> "PCABaseline":
        """Read a file written by :meth:`save`; refuse a different input size if ``expected_input_dim`` is given."""
        path = os.fspath(path)
        meta, arrays = read_model_file(path, FORMAT_NAME, (FORMAT_VERSION,), fields={
            "input_dim": "count", "latent_dim": "count", "std_floor": "nonnegative"})
        try:
            D, L, floor = int(meta["input_dim"]), int(meta["latent_dim"]), float(meta["std_floor"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path!r}: PCA metadata is incomplete or malformed: {exc!r}") from exc
        if expected_input_dim is not None and D != expected_input_dim:
            raise ValueError(
                f"{path!r} encodes parameter vectors of {D} values, but {expected_input_dim} were expected"
            )
        model = cls(latent_dim=L, std_floor=floor, input_layout=meta.get("input_layout"))
        model.input_dim = D
        model.components_ = require_array(arrays, "pca.components", (L, D), path).astype(float)
        model.pca_mean_ = require_array(arrays, "pca.mean", (D,), path).astype(float)
        model.explained_variance_ratio_ = require_array(arrays, "pca.explained_variance_ratio", (L,), path).astype(float)
        model.scaler_ = Standardizer.from_arrays(require_array(arrays, "norm.mean", (D,), path),
                                                 require_array(arrays, "norm.scale", (D,), path), floor)
        model.latent_low_ = require_array(arrays, "latent.low", (L,), path).astype(float)
        model.latent_high_ = require_array(arrays, "latent.high", (L,), path).astype(float)
        return model
