"""Autoencoder and PCA baseline of kinpractice.latent: training, manifold recovery, files, determinism."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
import torch

from kinpractice.latent.autoencoder import Autoencoder
from kinpractice.latent.pca import PCABaseline
from kinpractice.latent.synthetic import curved_manifold

torch.set_num_threads(1)

NOISE = 0.03  # std of the noise on every entry; the MSE noise floor is NOISE**2 = 9e-4


@pytest.fixture(scope="module")
def manifold_fit():
    """An L=3 autoencoder and PCA fitted to 600 vectors of a 3-factor curved manifold in R^164."""
    X, _, _ = curved_manifold(600, np.random.default_rng(0), noise=NOISE)
    Xt, Ct, _ = curved_manifold(300, np.random.default_rng(99), noise=NOISE)
    ae = Autoencoder(latent_dim=3, input_dim=164, seed=0)
    ae.fit(X, max_epochs=400, patience=60, batch_size=64, lr=3e-3)
    pca = PCABaseline(latent_dim=3).fit(X)
    return ae, pca, X, Xt, Ct


def test_training_reduces_validation_loss(manifold_fit):
    ae, *_ = manifold_fit
    h = ae.history_
    assert len(h["train_loss"]) == len(h["val_loss"]) == h["epochs_run"] + 1
    # Standardized data: an untrained net reconstructs about nothing, loss ~ 1 (measured 0.92).
    assert h["val_loss"][0] > 0.5
    # Measured best validation loss 0.022 (standardized units; per-dimension data variance 0.2
    # makes the 9e-4 noise floor 4.6e-3 there). 0.05 of the initial loss leaves a 2x margin.
    assert h["best_val_loss"] < 0.05 * h["val_loss"][0]
    assert h["best_val_loss"] == min(h["val_loss"])


def test_autoencoder_reconstructs_curved_manifold_near_noise_level(manifold_fit):
    ae, _, _, Xt, Ct = manifold_fit
    rec = ae.reconstruct(Xt)
    mse_noisy = np.mean((rec - Xt) ** 2)
    # The best a 3-D bottleneck can do against noisy held-out data is ~NOISE**2 (noise off
    # the manifold cannot be encoded). Measured 1.6e-3 = 1.8 NOISE**2: the rest is finite
    # training. 2.5 NOISE**2 bounds it; against the clean vectors the error must be below
    # the noise itself (measured 7.5e-4), i.e. the autoencoder denoises.
    assert mse_noisy < 2.5 * NOISE**2
    assert np.mean((rec - Ct) ** 2) < NOISE**2


def test_autoencoder_beats_pca_on_nonlinear_manifold(manifold_fit):
    ae, pca, _, Xt, _ = manifold_fit
    mse_ae = np.mean((ae.reconstruct(Xt) - Xt) ** 2)
    mse_pca = np.mean((pca.reconstruct(Xt) - Xt) ** 2)
    # Measured PCA 3.6e-2 vs AE 1.6e-3 (23x). PCA's error is the curvature it cannot follow and
    # does not shrink with training, so a 10x margin is safe against training variation.
    assert mse_pca > 10 * mse_ae


def test_pca_is_exact_on_linear_subspace():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(50, 4)) @ rng.normal(size=(4, 30)) + rng.normal(size=30) * 5
    pca = PCABaseline(latent_dim=4).fit(X)
    # Rank-4 data: reconstruction is exact up to float64 rounding of the SVD.
    np.testing.assert_allclose(pca.reconstruct(X), X, atol=1e-9)
    assert pca.encode(X[0]).shape == (4,) and pca.encode(X).shape == (50, 4)


def test_encode_decode_shapes_units_and_bounds(manifold_fit):
    ae, _, X, _, _ = manifold_fit
    z = ae.encode(X)
    assert z.shape == (600, 3) and ae.encode(X[0]).shape == (3,)
    assert ae.decode(z[0]).shape == (164,)
    low, high = ae.latent_bounds
    np.testing.assert_array_equal(low, z.min(axis=0))
    np.testing.assert_array_equal(high, z.max(axis=0))
    assert np.all(low >= -1.0) and np.all(high <= 1.0)  # tanh latent layer
    with pytest.raises(ValueError, match=r"\(164,\) or \(B, 164\)"):
        ae.encode(np.zeros(10))
    with pytest.raises(ValueError, match="non-finite"):
        ae.decode(np.array([0.0, np.nan, 0.0]))


def test_constant_dimension_is_reproduced():
    rng = np.random.default_rng(5)
    X, _, _ = curved_manifold(60, rng, dim=20, noise=0.01)
    X[:, 7] = 0.25  # e.g. a start pose that never changed in the database
    ae = Autoencoder(latent_dim=3, hidden=(16, 8), input_dim=20, seed=1)
    ae.fit(X, max_epochs=5, patience=5)
    assert np.all(np.isfinite(ae.scaler_.scale_)) and ae.scaler_.scale_[7] == ae.std_floor
    # The floored scale (1e-6) multiplies a network output of order 1, so the constant
    # comes back to within a few 1e-6 however badly the 5-epoch network fits.
    np.testing.assert_allclose(ae.reconstruct(X)[:, 7], 0.25, atol=1e-5)


def _small_fit(seed: int) -> Autoencoder:
    X, _, _ = curved_manifold(80, np.random.default_rng(11), dim=24, noise=0.01)
    ae = Autoencoder(latent_dim=2, hidden=(12, 6), input_dim=24, seed=seed)
    ae.fit(X, max_epochs=20, patience=20, batch_size=16)
    return ae


def test_same_seed_gives_same_weights_and_other_seed_differs():
    a, b, c = _small_fit(0), _small_fit(0), _small_fit(1)
    sa, sb, sc = (m._net.state_dict() for m in (a, b, c))
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert a.history_["val_loss"] == b.history_["val_loss"]
    assert not all(torch.equal(sa[k], sc[k]) for k in sa)


def test_save_load_round_trip_is_bitwise(tmp_path, manifold_fit):
    ae, pca, X, Xt, _ = manifold_fit
    path = tmp_path / "ae.npz"
    ae.save(path)
    back = Autoencoder.load(path, expected_input_dim=164)
    np.testing.assert_array_equal(back.encode(Xt), ae.encode(Xt))
    z = np.random.default_rng(0).uniform(-1, 1, size=(7, 3))
    np.testing.assert_array_equal(back.decode(z), ae.decode(z))
    np.testing.assert_array_equal(back.latent_bounds[0], ae.latent_bounds[0])
    assert back.hidden == (100, 50) and back.history_["best_epoch"] == ae.history_["best_epoch"]
    # The archive opens without pickle: only arrays and a JSON string.
    with np.load(path, allow_pickle=False) as arch:
        meta = json.loads(str(arch["__meta__"][()]))
    assert meta["format"] == "kinpractice.latent.autoencoder" and meta["input_dim"] == 164

    ppath = tmp_path / "pca.npz"
    pca.save(ppath)
    pback = PCABaseline.load(ppath, expected_input_dim=164)
    np.testing.assert_array_equal(pback.reconstruct(Xt), pca.reconstruct(Xt))


def test_corrupt_foreign_and_mismatched_files_are_refused(tmp_path, manifold_fit):
    ae, pca, *_ = manifold_fit
    good = tmp_path / "ae.npz"
    ae.save(good)

    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(ValueError, match="not a readable kinpractice.latent.autoencoder model file"):
        Autoencoder.load(corrupt)

    text = tmp_path / "notes.npz"
    text.write_text("just some text")
    with pytest.raises(ValueError, match="not a readable"):
        Autoencoder.load(text)

    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.ones(3))
    with pytest.raises(ValueError, match="no '__meta__' entry"):
        Autoencoder.load(foreign)

    pca_file = tmp_path / "pca.npz"
    pca.save(pca_file)
    with pytest.raises(ValueError, match="holds format 'kinpractice.latent.pca'"):
        Autoencoder.load(pca_file)

    # A file whose weights do not fit the architecture its metadata claims.
    tampered = tmp_path / "tampered.npz"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(tampered, "w") as zout:
        for item in zin.namelist():
            if item != "net.encoder.0.weight.npy":
                zout.writestr(item, zin.read(item))
    with pytest.raises(ValueError, match="lacks array 'net.encoder.0.weight'"):
        Autoencoder.load(tampered)

    with pytest.raises(ValueError, match=r"164 values, but 120 were expected"):
        Autoencoder.load(good, expected_input_dim=120)
    with pytest.raises(FileNotFoundError):
        Autoencoder.load(tmp_path / "missing.npz")


def test_default_architecture_is_the_papers():
    ae = Autoencoder()
    ae._build(ae.input_dim)
    layers = list(ae._net.encoder) + list(ae._net.decoder)
    linear = [m for m in layers if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linear] == [
        (164, 100), (100, 50), (50, 4), (4, 50), (50, 100), (100, 164)]
    # tanh after every layer except the output one (the latent layer is a hidden layer).
    kinds = ["tanh" if isinstance(m, torch.nn.Tanh) else "linear" for m in layers]
    assert kinds == ["linear", "tanh"] * 5 + ["linear"]


def test_fit_argument_errors():
    X = np.zeros((10, 164))
    with pytest.raises(ValueError, match="val_fraction"):
        Autoencoder(seed=0).fit(X, val_fraction=1.5)
    with pytest.raises(ValueError, match=r"\(164,\) or \(B, 164\)"):
        Autoencoder().fit(np.zeros((10, 100)))
    with pytest.raises(ValueError, match="not trained"):
        Autoencoder().encode(np.zeros(164))
