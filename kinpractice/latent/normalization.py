"""Per-dimension standardization of parameter vectors, shared by the autoencoder and PCA.

A CDMP parameter vector (the autoencoder paper's eq. 11) mixes units: forcing-term weights
(metres or radians per second squared, scaled by tau^2, often hundreds) next to
start and goal poses (metres, or quaternion-log radians, below one). Without
standardization the loss would be dominated by the weights and the poses would
be ignored. Dimensions that never vary in the database (e.g. a fixed start
pose) have zero spread; their scale is floored so the transform stays finite
and the decoded value stays at the database mean up to ``floor`` times the
network's output error.
"""

from __future__ import annotations

import numpy as np


def as_batch(x, dim: int, what: str) -> tuple[np.ndarray, bool]:
    """Return ``x`` as a finite float64 array of shape (B, dim) and whether it was one vector.

    Raises ValueError naming ``what`` and the expected shapes otherwise.
    """
    arr = np.asarray(x, dtype=float)
    single = arr.ndim == 1
    if single:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise ValueError(f"{what} must have shape ({dim},) or (B, {dim}), got {np.shape(x)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} holds non-finite values (NaN or inf)")
    return arr, single


class Standardizer:
    """x_n = (x - mean) / scale with scale = max(std, floor) per dimension.

    Parameters
    ----------
    floor : float
        Smallest allowed scale, in the units of the parameter vector.
    """

    def __init__(self, floor: float = 1e-6) -> None:
        if not (np.isfinite(floor) and floor > 0):
            raise ValueError(f"std floor must be a positive finite number, got {floor}")
        self.floor = float(floor)

    def fit(self, X: np.ndarray) -> "Standardizer":
        X = np.asarray(X, dtype=float)
        self.mean_ = X.mean(axis=0)
        self.scale_ = np.maximum(X.std(axis=0), self.floor)
        return self

    @classmethod
    def from_arrays(cls, mean: np.ndarray, scale: np.ndarray, floor: float) -> "Standardizer":
        out = cls(floor)
        mean = np.asarray(mean, dtype=float)
        scale = np.asarray(scale, dtype=float)
        if mean.shape != scale.shape or mean.ndim != 1:
            raise ValueError(f"normalization mean and scale must be equal-length vectors, got {mean.shape} and {scale.shape}")
        if np.any(scale <= 0):
            raise ValueError("normalization scale must be positive in every dimension")
        out.mean_, out.scale_ = mean, scale
        return out

    def transform(self, X: np.ndarray) -> np.ndarray:
        return (X - self.mean_) / self.scale_

    def inverse_transform(self, Xn: np.ndarray) -> np.ndarray:
        return Xn * self.scale_ + self.mean_


class LatentCodec:
    """What every encoder/decoder pair here shares: ``encode``/``decode`` given, the rest derived."""

    def reconstruct(self, theta) -> np.ndarray:
        """h(g(theta)), same shape as ``theta``."""
        return self.decode(self.encode(theta))

    @property
    def latent_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the encoded fitting data, each (L,): where a latent search should stay."""
        self._require_fitted()
        return self.latent_low_.copy(), self.latent_high_.copy()
