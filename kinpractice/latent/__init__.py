"""Latent spaces of movement-primitive parameters (the autoencoder paper): deep autoencoder, PCA baseline,
the reconstruction study of Fig. 3, PoWER search in the latent space (ask/tell), and
:class:`~kinpractice.latent.setup.LatentSetup`, what the pipeline needs from a task.

torch is imported by :mod:`kinpractice.latent.autoencoder` only; importing this
package does not import torch until :class:`Autoencoder` is used.
"""

from __future__ import annotations

__all__ = ["Autoencoder", "PCABaseline", "Standardizer", "PowerSearch", "latent_search", "parameter_search",
           "latent_power", "parameter_power", "SearchHistory", "LatentSetup", "ExplorationConfig"]


def __getattr__(name: str):
    # Lazy so that `kinpractice --help` and the PoWER search stay free of the torch import.
    if name == "Autoencoder":
        from .autoencoder import Autoencoder

        return Autoencoder
    if name == "PCABaseline":
        from .pca import PCABaseline

        return PCABaseline
    if name == "Standardizer":
        from .normalization import Standardizer

        return Standardizer
    if name in ("PowerSearch", "latent_search", "parameter_search", "latent_power", "parameter_power",
                "SearchHistory"):
        from . import search

        return getattr(search, name)
    if name in ("LatentSetup", "ExplorationConfig"):
        from . import setup

        return getattr(setup, name)
    raise AttributeError(f"module 'kinpractice.latent' has no attribute {name!r}")
