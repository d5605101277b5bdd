"""Reconstruction study of the autoencoder paper Fig. 3 (kinpractice.latent.study) on a synthetic database."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from kinpractice.latent.study import plot_ae_vs_pca, plot_study_heatmaps, reconstruction_study, save_table
from kinpractice.latent.synthetic import curved_manifold
from kinpractice.primitives.quaternion import qangle, quaternion_from_rotvec

torch.set_num_threads(1)

T, K = 40, 25
_t = np.linspace(0.0, 1.0, T)
_PHI = np.exp(-((_t[:, None] - np.linspace(0, 1, K)[None, :]) ** 2) / (2 * 0.04**2))
_PHI /= _PHI.sum(axis=1, keepdims=True)


def synthetic_rollout(theta):
    """theta (164,) -> a smooth pose trajectory: 3 x 25 basis weights for position (0.1 m per
    unit), 3 x 25 for the rotation vector (0.2 rad per unit); the last 14 entries are ignored."""
    pos = _PHI @ theta[:75].reshape(3, K).T * 0.1
    rotvec = _PHI @ theta[75:150].reshape(3, K).T * 0.2
    return pos, quaternion_from_rotvec(rotvec)


def test_synthetic_rollout_orientation_error_is_rotation_angle():
    theta = np.zeros(164)
    theta[75:100] = 1.0  # rotation of 0.2 rad about x everywhere
    _, q = synthetic_rollout(theta)
    _, q0 = synthetic_rollout(np.zeros(164))
    np.testing.assert_allclose(qangle(q, q0), 0.2, atol=1e-12)


@pytest.fixture(scope="module")
def table():
    X, _, _ = curved_manifold(200, np.random.default_rng(2), noise=0.01)
    events = []
    tab = reconstruction_study(
        X, synthetic_rollout, database_sizes=(40, 160, 10_000), latent_sizes=(1, 3), n_test=40, seed=0,
        training={"max_epochs": 150, "patience": 30, "val_fraction": 0.2, "batch_size": 32, "lr": 3e-3},
        progress=events.append,
    )
    return tab, events


def test_study_table_layout(table):
    tab, events = table
    # 10_000 is clipped to the 160 vectors left after holding out 40 for the test set.
    assert tab["database_sizes"] == [40, 160] and tab["latent_sizes"] == [1, 3]
    assert len(tab["rows"]) == 2 * 2 * 2 and len(events) == 8 and events[-1]["done"] == 8
    json.dumps(tab)  # JSON-able as returned
    for row in tab["rows"]:
        assert row["position_mse_m2"] > 0 and row["orientation_mse_rad2"] > 0


def _err(tab, model, size, L, key):
    (row,) = [r for r in tab["rows"] if (r["model"], r["database_size"], r["latent_dim"]) == (model, size, L)]
    return row[key]


def test_errors_fall_with_latent_size(table):
    tab, _ = table
    # The data have 3 latent factors: L=1 cannot hold them. Measured ratios L=1 / L=3 at 160
    # examples: autoencoder 21x (position) / 22x (orientation), PCA 4.1x / 5.3x; a factor 2
    # is a coarse check of the trend that survives training variation.
    for model in ("autoencoder", "pca"):
        for key in ("position_mse_m2", "orientation_mse_rad2", "parameter_mse_standardized"):
            assert _err(tab, model, 160, 1, key) > 2 * _err(tab, model, 160, 3, key)
    # At L=3 the autoencoder follows the curved manifold, PCA cannot (measured 6.4x).
    assert _err(tab, "pca", 160, 3, "position_mse_m2") > 2 * _err(tab, "autoencoder", 160, 3, "position_mse_m2")


def test_plots_are_written(table, tmp_path):
    tab, _ = table
    paths = plot_study_heatmaps(tab, tmp_path / "plots")
    paths.append(plot_ae_vs_pca(tab, tmp_path / "curves.png"))
    save_table(tab, tmp_path / "table.json")
    assert json.loads((tmp_path / "table.json").read_text())["rows"] == tab["rows"]
    for p in paths:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"


def test_study_rejects_bad_rollouts():
    X, _, _ = curved_manifold(30, np.random.default_rng(0), noise=0.0)
    with pytest.raises(ValueError, match=r"positions \(T, 3\) and quaternions \(T, 4\)"):
        reconstruction_study(X, lambda th: (np.zeros((5, 2)), np.zeros((5, 4))), database_sizes=(10,),
                             latent_sizes=(2,), n_test=5, models=("pca",))
    with pytest.raises(ValueError, match="n_test"):
        reconstruction_study(X, synthetic_rollout, n_test=29)


def test_study_with_cartesian_dmp_rollout_pca_exact_on_linear_family():
    """The default decode_rollout (CartesianDMP, the autoencoder paper's 164-vector) inside the study.

    A throw family that is linear in two factors (forcing weights only; start and goal pose
    fixed) is reproduced exactly by PCA with L=2, so the trajectory errors must vanish to
    rounding, while L=1 loses one factor.
    """
    from kinpractice.latent.study import cartesian_dmp_rollout
    from kinpractice.primitives import cartesian_vector_layout

    layout = cartesian_vector_layout(25)
    rng = np.random.default_rng(8)
    base = np.zeros(164)
    base[layout["weights"]] = rng.normal(size=150) * 20.0
    base[layout["p0"]], base[layout["goal_p"]] = [0.4, 0.3, 1.0], [0.7, 0.3, 1.3]
    base[layout["q0"]] = [1.0, 0.0, 0.0, 0.0]
    base[layout["goal_o"]] = quaternion_from_rotvec(np.array([0.0, -0.8, 0.2]))
    directions = np.zeros((2, 164))
    directions[:, layout["weights"]] = rng.normal(size=(2, 150)) * 20.0
    X = base + rng.uniform(-1, 1, size=(40, 2)) @ directions

    roll = cartesian_dmp_rollout(tau=0.8, dt=0.02)
    p_batch, q_batch = roll.batch(X[:2])
    p_one, q_one = roll(X[1])
    # Same integrator, batched vs single: equal to rounding.
    np.testing.assert_allclose(p_batch[1], p_one, atol=1e-12)
    np.testing.assert_allclose(q_batch[1], q_one, atol=1e-12)
    np.testing.assert_allclose(p_one[0], [0.4, 0.3, 1.0], atol=1e-12)

    tab = reconstruction_study(X, roll, database_sizes=(30,), latent_sizes=(1, 2), n_test=10, models=("pca",))
    exact = _err(tab, "pca", 30, 2, "position_mse_m2"), _err(tab, "pca", 30, 2, "orientation_mse_rad2")
    lossy = _err(tab, "pca", 30, 1, "position_mse_m2"), _err(tab, "pca", 30, 1, "orientation_mse_rad2")
    # Rank-2 data: PCA reconstruction differs from the input by float64 rounding (~1e-14 on
    # weights of ~20), which the rollout maps to errors far below 1e-20 m^2 / rad^2
    # (measured 8e-33 / 3e-33). L=1 measured 5.8e-5 m^2 / 3.7e-5 rad^2.
    assert exact[0] < 1e-20 and exact[1] < 1e-20
    assert lossy[0] > 1e-8 and lossy[1] > 1e-8
