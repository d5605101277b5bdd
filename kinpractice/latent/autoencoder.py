"""Deep autoencoder of movement-primitive parameter vectors (the autoencoder paper, sections 3-4).

Architecture (the autoencoder paper, section 4, Fig. 1), for input size D = 164 by default:

    encoder g:  D -> 100 -> 50 -> L      every layer y = tanh(W x + b)
    decoder h:  L -> 50 -> 100 -> D      tanh on the hidden layers, linear output

"Activation function for each hidden layer is tanh", and the latent layer is a
hidden layer, so the latent code lies in (-1, 1)^L; the range actually reached
by the training data is recorded in ``latent_low_`` / ``latent_high_`` for a
learner that searches the latent space.

Training (the paper's eqs. 9-10) minimises the reconstruction error over the
database, theta* = argmin 1/n sum_i L(theta_i, h(g(theta_i))). The paper names
L the Euclidean distance; this implementation uses the *mean squared error*
over the standardized coordinates, i.e. ||theta_n - h(g(theta_n))||^2 / D: the
squared distance has the same minimisers for an exact fit, is smooth at zero,
and is the usual autoencoder loss. Vectors are standardized per dimension
(:class:`~kinpractice.latent.normalization.Standardizer`), the split into
training and validation sets is drawn from a numpy Generator, optimisation is
Adam with mini-batches and early stopping on the validation loss (the weights of
the best validation epoch are kept). Weight initialisation uses
``torch.manual_seed(seed)`` inside a forked RNG so the caller's torch RNG is
untouched; on CPU the same seed gives bitwise-equal weights.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Sequence

import numpy as np
import torch
from torch import nn

from ._model_file import read_model_file, require_array, write_model_file
from .normalization import LatentCodec, Standardizer, as_batch

FORMAT_NAME = "kinpractice.latent.autoencoder"
FORMAT_VERSION = 1

#: Default sizes of the autoencoder paper, section 4: 164 inputs, hidden 100 and 50 on each side of the latent layer.
SEED_B_INPUT_DIM = 164
SEED_B_HIDDEN = (100, 50)


def _mlp(sizes: Sequence[int], tanh_last: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2 or tanh_last:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


class _Network(nn.Module):
    def __init__(self, input_dim: int, hidden: tuple[int, ...], latent_dim: int) -> None:
        super().__init__()
        self.encoder = _mlp([input_dim, *hidden, latent_dim], tanh_last=True)
        self.decoder = _mlp([latent_dim, *reversed(hidden), input_dim], tanh_last=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.encoder(x))


class Autoencoder(LatentCodec):
    """Autoencoder g/h of parameter vectors with standardization and latent bounds.

    Parameters
    ----------
    latent_dim : int
        L, the size of the latent layer (the paper varies it from 2 to 10).
    hidden : tuple of int
        Hidden sizes between input and latent layer; the decoder mirrors them.
    input_dim : int or None
        D, the length of a parameter vector (default 164, the autoencoder paper's throwing vector, eq. 11);
        None takes it from the data in :meth:`fit`.
    seed : int
        Seeds weight initialisation, the train/validation split and mini-batch order.
    std_floor : float
        Smallest per-dimension scale of the standardization, in parameter units.
    input_layout : str or None
        Free-text description of what the D entries are, stored in saved files.

    Attributes
    ----------
    history_ : dict
        ``train_loss`` / ``val_loss`` per epoch (entry 0 is the untrained network),
        ``best_epoch``, ``epochs_run``, ``n_train``, ``n_val``, ``stopped_early``.
    latent_low_, latent_high_ : ndarray (L,)
        Per-dimension range of the encoded fitting data, within [-1, 1].
    scaler_ : Standardizer
        Per-dimension mean and scale of the fitting data (stored with the model).
    """

    def __init__(
        self,
        latent_dim: int = 4,
        hidden: Sequence[int] = SEED_B_HIDDEN,
        input_dim: int | None = SEED_B_INPUT_DIM,
        seed: int = 0,
        std_floor: float = 1e-6,
        input_layout: str | None = None,
    ) -> None:
        if int(latent_dim) != latent_dim or latent_dim < 1:
            raise ValueError(f"latent_dim must be a positive integer, got {latent_dim!r}")
        hidden = tuple(int(h) for h in hidden)
        if any(h < 1 for h in hidden):
            raise ValueError(f"hidden sizes must be positive integers, got {hidden}")
        if input_dim is not None and (int(input_dim) != input_dim or input_dim < 1):
            raise ValueError(f"input_dim must be a positive integer or None, got {input_dim!r}")
        self.latent_dim = int(latent_dim)
        self.hidden = hidden
        self.input_dim = None if input_dim is None else int(input_dim)
        self.seed = int(seed)
        self.std_floor = float(std_floor)
        self.input_layout = input_layout
        self._net: _Network | None = None

    # ------------------------------------------------------------------ training
    def _build(self, input_dim: int) -> None:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            self._net = _Network(input_dim, self.hidden, self.latent_dim)
        self._net.eval()

    def fit(
        self,
        X,
        max_epochs: int = 2000,
        patience: int = 100,
        val_fraction: float = 0.2,
        batch_size: int = 32,
        lr: float = 1e-3,
        min_delta: float = 0.0,
        progress: Callable[[dict[str, Any]], None] | None = None,
    ) -> dict[str, Any]:
        """Train on parameter vectors ``X`` (n, D) and return ``history_``.

        Parameters
        ----------
        max_epochs : int
            Upper bound on passes over the training set.
        patience : int
            Stop after this many epochs without a validation loss below
            ``best - min_delta``; the best epoch's weights are restored.
        val_fraction : float
            Share of the examples (at least one) held out for early stopping, in (0, 1).
        progress : callable or None
            Called after every epoch with ``{"epoch", "max_epochs", "train_loss", "val_loss", "best_val_loss"}``.

        Training runs on one torch thread (restored afterwards): this network's
        matrices are too small to gain from intra-op threads, and on a loaded
        2-core machine two threads made a step of batch 32 16x slower (32 ms
        against 2 ms, measured); one thread also makes the result independent
        of the machine's thread count.
        """
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return self._fit(X, max_epochs, patience, val_fraction, batch_size, lr, min_delta, progress)
        finally:
            torch.set_num_threads(threads)

    def _fit(self, X, max_epochs, patience, val_fraction, batch_size, lr, min_delta, progress) -> dict[str, Any]:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2:
            raise ValueError(f"X must be a (n, D) array of parameter vectors, got shape {X.shape}")
        if self.input_dim is None:
            self.input_dim = X.shape[1]
        X, _ = as_batch(X, self.input_dim, "X")
        if not (0.0 < val_fraction < 1.0):
            raise ValueError(f"val_fraction must lie in (0, 1), got {val_fraction}")
        n = X.shape[0]
        n_val = max(1, int(round(val_fraction * n)))
        if n - n_val < 2:
            raise ValueError(f"need at least {n_val + 2} examples for a {val_fraction} validation split, got {n}")
        for name, value in (("max_epochs", max_epochs), ("patience", patience), ("batch_size", batch_size)):
            if int(value) != value or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not (lr > 0 and np.isfinite(lr)):
            raise ValueError(f"lr must be a positive finite number, got {lr}")

        rng = np.random.default_rng(self.seed)
        order = rng.permutation(n)
        val_idx, train_idx = order[:n_val], order[n_val:]
        self.scaler_ = Standardizer(self.std_floor).fit(X)  # same statistics as PCABaseline.fit
        Xn = torch.as_tensor(self.scaler_.transform(X), dtype=torch.float32)
        x_train, x_val = Xn[train_idx], Xn[val_idx]

        self._build(self.input_dim)
        net = self._net
        optimizer = torch.optim.Adam(net.parameters(), lr=lr)
        # Halving the step when validation stalls lets Adam settle into the
        # minimum instead of hovering at the noise level of its own steps.
        scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
            optimizer, factor=0.5, patience=max(1, int(patience) // 4))
        loss_fn = nn.MSELoss()

        def evaluate(x: torch.Tensor) -> float:
            with torch.no_grad():
                return float(loss_fn(net(x), x))

        train_hist, val_hist = [evaluate(x_train)], [evaluate(x_val)]
        best_val, best_epoch = val_hist[0], 0
        best_state = {k: v.clone() for k, v in net.state_dict().items()}
        since_best = 0
        n_train = len(train_idx)
        stopped_early = False
        for epoch in range(1, int(max_epochs) + 1):
            net.train()
            perm = torch.as_tensor(rng.permutation(n_train))
            for start in range(0, n_train, int(batch_size)):
                batch = x_train[perm[start : start + int(batch_size)]]
                optimizer.zero_grad()
                loss = loss_fn(net(batch), batch)
                loss.backward()
                optimizer.step()
            net.eval()
            train_hist.append(evaluate(x_train))
            val_hist.append(evaluate(x_val))
            scheduler.step(val_hist[-1])
            if val_hist[-1] < best_val - min_delta:
                best_val, best_epoch, since_best = val_hist[-1], epoch, 0
                best_state = {k: v.clone() for k, v in net.state_dict().items()}
            else:
                since_best += 1
            if progress is not None:
                progress({"epoch": epoch, "max_epochs": int(max_epochs), "train_loss": train_hist[-1],
                          "val_loss": val_hist[-1], "best_val_loss": best_val})
            if since_best >= patience:
                stopped_early = True
                break
        net.load_state_dict(best_state)
        net.eval()

        z = self.encode(X)
        self.latent_low_, self.latent_high_ = z.min(axis=0), z.max(axis=0)
        self.history_ = {
            "train_loss": train_hist,
            "val_loss": val_hist,
            "best_epoch": best_epoch,
            "best_val_loss": best_val,
            "epochs_run": len(train_hist) - 1,
            "stopped_early": stopped_early,
            "n_train": n_train,
            "n_val": n_val,
            "loss": "mean squared error of standardized parameters",
        }
        return self.history_

    # ------------------------------------------------------------------ mapping
    def _require_fitted(self) -> _Network:
        if self._net is None or not hasattr(self, "scaler_"):
            raise ValueError("the autoencoder is not trained: call fit(X) or Autoencoder.load(path) first")
        return self._net

    def encode(self, theta) -> np.ndarray:
        """g: parameter vectors (B, D) or (D,), in their own units -> latent codes (B, L) or (L,)."""
        net = self._require_fitted()
        x, single = as_batch(theta, self.input_dim, "theta")
        with torch.no_grad():
            z = net.encoder(torch.as_tensor(self.scaler_.transform(x), dtype=torch.float32))
        z = z.numpy().astype(float)
        return z[0] if single else z

    def decode(self, z) -> np.ndarray:
        """h: latent codes (B, L) or (L,) -> parameter vectors (B, D) or (D,) in their own units."""
        net = self._require_fitted()
        zz, single = as_batch(z, self.latent_dim, "latent code z")
        with torch.no_grad():
            xn = net.decoder(torch.as_tensor(zz, dtype=torch.float32))
        theta = self.scaler_.inverse_transform(xn.numpy().astype(float))
        return theta[0] if single else theta

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> None:
        """Write weights, normalization, latent bounds and architecture to one ``.npz`` file.

        The file loads with ``numpy.load(allow_pickle=False)``: no code runs on load.
        """
        net = self._require_fitted()
        meta = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "input_dim": self.input_dim,
            "hidden": list(self.hidden),
            "latent_dim": self.latent_dim,
            "activation": "tanh hidden and latent layers, linear output",
            "seed": self.seed,
            "std_floor": self.std_floor,
            "input_layout": self.input_layout,
            "history": {k: v for k, v in self.history_.items()} if hasattr(self, "history_") else None,
        }
        arrays = {f"net.{k}": v.detach().numpy() for k, v in net.state_dict().items()}
        arrays.update({
            "norm.mean": self.scaler_.mean_,
            "norm.scale": self.scaler_.scale_,
            "latent.low": self.latent_low_,
            "latent.high": self.latent_high_,
        })
        write_model_file(path, meta, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike, expected_input_dim: int | None = None) -> "Autoencoder":
        """Read a file written by :meth:`save`.

        Parameters
        ----------
        expected_input_dim : int or None
            If given, refuse a model whose parameter-vector length differs
            (e.g. 164 for the autoencoder paper's throwing CDMP).

        Raises
        ------
        ValueError
            Corrupt or foreign file, inconsistent contents, or input size mismatch.
        """
        path = os.fspath(path)
        meta, arrays = read_model_file(path, FORMAT_NAME, (FORMAT_VERSION,), fields={
            "input_dim": "count", "latent_dim": "count", "hidden": "counts", "seed": "seed",
            "std_floor": "nonnegative"})
        try:
            input_dim, latent_dim = int(meta["input_dim"]), int(meta["latent_dim"])
            hidden = tuple(int(h) for h in meta["hidden"])
            seed, floor = int(meta["seed"]), float(meta["std_floor"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path!r}: autoencoder metadata is incomplete or malformed: {exc!r}") from exc
        if expected_input_dim is not None and input_dim != expected_input_dim:
            raise ValueError(
                f"{path!r} encodes parameter vectors of {input_dim} values, but {expected_input_dim} "
                f"were expected: the model was trained for a different movement representation"
            )
        # The stored arrays, not the metadata alone, say how large the network is: checking them
        # first keeps a file that claims huge layers from allocating them.
        norm_mean = require_array(arrays, "norm.mean", (input_dim,), path)
        norm_scale = require_array(arrays, "norm.scale", (input_dim,), path)
        latent_low = require_array(arrays, "latent.low", (latent_dim,), path)
        latent_high = require_array(arrays, "latent.high", (latent_dim,), path)
        state = {}
        for part, sizes in (("encoder", [input_dim, *hidden, latent_dim]),
                            ("decoder", [latent_dim, *reversed(hidden), input_dim])):
            # nn.Sequential numbers a Linear and the Tanh after it: the j-th Linear is entry 2 j.
            for j, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
                for name, shape in (("weight", (b, a)), ("bias", (b,))):
                    key = f"{part}.{2 * j}.{name}"
                    arr = require_array(arrays, f"net.{key}", shape, path)
                    state[key] = torch.from_numpy(np.ascontiguousarray(arr, dtype=np.float32))
        model = cls(latent_dim=latent_dim, hidden=hidden, input_dim=input_dim, seed=seed,
                    std_floor=floor, input_layout=meta.get("input_layout"))
        model._build(input_dim)
        model._net.load_state_dict(state, strict=True)
        model._net.eval()
        model.scaler_ = Standardizer.from_arrays(norm_mean, norm_scale, floor)
        model.latent_low_ = latent_low.astype(float)
        model.latent_high_ = latent_high.astype(float)
        if meta.get("history") is not None:
            model.history_ = meta["history"]
        return model
