"""The latent pipeline's library objects: the ask/tell PoWER search, the exploration matrix, task setups."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from kinpractice.latent.search import PowerSearch, parameter_power
from kinpractice.latent.setup import ExplorationConfig, VectorBlock, exploration_matrix


def test_search_asks_the_start_first_then_samples_and_uses_each_proposal_once():
    rng = np.random.default_rng(3)
    seen = []

    def proposal(points, feedback):
        seen.append((len(points), list(feedback)))
        return np.array([5.0, 5.0]) if len(points) >= 2 else None

    s = PowerSearch([0.0, 0.0], rng=rng, sigma=0.1, n_best=2, decay=1.0, proposal=proposal)
    first = s.ask(1)
    # The start costs no draw: the generator is still where it was created.
    assert np.array_equal(first, [[0.0, 0.0]])
    assert rng.bit_generator.state == np.random.default_rng(3).bit_generator.state
    s.tell(first, [0.5], ["a"])
    x1 = s.ask(1)
    s.tell(x1, [0.2], ["b"])
    x2 = s.ask(1)
    assert np.array_equal(x2, [[5.0, 5.0]]) and s.proposed == [False, False]
    s.tell(x2, [0.9], ["c"])
    assert s.proposed == [False, False, True]
    # The same proposal again is not tried twice: a PoWER sample instead.
    x3 = s.ask(1)
    assert not np.array_equal(x3, [[5.0, 5.0]])
    assert seen[-1] == (3, ["a", "b", "c"])
    # PoWER's mean: reward-weighted average of the n_best = 2 best told points (0.9 at (5, 5), 0.5 at 0).
    np.testing.assert_allclose(s.mean, np.array([5.0, 5.0]) * 0.9 / 1.4, rtol=1e-12)


def test_search_batches_clips_and_checks_what_it_is_told():
    s = PowerSearch([0.0], rng=np.random.default_rng(0), sigma=10.0, bounds=(-1.0, 1.0))
    batch = s.ask(5)
    assert batch.shape == (5, 1) and batch[0, 0] == 0.0 and np.all(np.abs(batch) <= 1.0)
    with pytest.raises(ValueError, match="candidates"):
        s.tell(batch, [1.0, 1.0])
    with pytest.raises(ValueError, match="non-negative"):
        s.tell(batch[:1], [-1.0])
    with pytest.raises(ValueError, match="outside the search bounds"):
        PowerSearch([2.0], rng=np.random.default_rng(0), bounds=(-1.0, 1.0))


def test_parameter_power_is_the_search_driven_to_the_end():
    # The driver and a hand loop over the same object give the same floats (same generator draws).
    def evaluate(theta):
        return float(np.exp(-np.sum((theta - 1.0) ** 2)))

    hist = parameter_power(np.zeros(3), evaluate, 0.3, 12, np.random.default_rng(7), n_best=3, decay=0.95)
    s = PowerSearch(np.zeros(3), rng=np.random.default_rng(7), sigma=0.3, n_best=3, decay=0.95)
    rewards = []
    for _ in range(12):
        x = s.ask(1)
        rewards.append(evaluate(s.decode(x)[0]))
        s.tell(x, rewards[-1:])
    np.testing.assert_array_equal(hist.rewards, rewards)
    # It learns: the mean moved towards the optimum (1, 1, 1) from the start at 0.
    assert np.linalg.norm(s.mean - 1.0) < np.linalg.norm(np.zeros(3) - 1.0)


def test_exploration_matrix_scales_blocks_correlates_weights_and_adds_modes():
    blocks = [VectorBlock("w", "weights", slice(0, 10), 2.0, correlated=True),
              VectorBlock("tau", "duration", slice(10, 11), 1.0),
              VectorBlock("g", "goal_joints", slice(11, 13), 1.0)]
    cfg = ExplorationConfig(sigma={"weights": 0.1, "duration": 0.5}, smoothness=2.0)
    M = exploration_matrix(np.zeros(13), blocks, cfg)
    sd = np.sqrt(np.sum(M**2, axis=1))
    np.testing.assert_allclose(sd, [0.2] * 10 + [0.5, 0.0, 0.0], rtol=1e-12, atol=0)
    cov = M @ M.T
    # corr(k, k + 1) = exp(-1 / (2 s^2)) within the weight block (the 1e-9 jitter of the
    # Cholesky factor moves it by less than 1e-8); none across blocks.
    assert cov[4, 5] / cov[4, 4] == pytest.approx(np.exp(-1 / 8), abs=1e-8)
    assert cov[9, 10] == 0.0
    direction = np.arange(13.0)
    Mm = exploration_matrix(np.zeros(13), blocks, cfg.updated(modes={"lean": 0.3}), {"lean": direction})
    assert Mm.shape == (13, 14)
    np.testing.assert_array_equal(Mm[:, -1], 0.3 * direction)
    with pytest.raises(ValueError, match="not offered"):
        exploration_matrix(np.zeros(13), blocks, cfg.updated(modes={"lean": 0.3}), {})
    with pytest.raises(ValueError, match="unknown block kind"):
        ExplorationConfig(sigma={"wieghts": 0.1}).validate()


def test_pouring_setup_vector_blocks_and_tool_path_match_the_arm():
    from kinpractice.knowledge import dmp_layout
    from kinpractice.primitives import DMP
    from kinpractice.primitives.quaternion import qangle
    from kinpractice.sim import KinematicChain, pose_matrix
    from kinpractice.tasks.pouring.latent import JointDMPToolPath, pouring_latent_setup

    setup = pouring_latent_setup()
    t = np.linspace(0.0, 4.0, 401)
    home = setup.task.home_joint_angles()
    dmp = DMP.fit(t, home + 0.3 * np.sin(np.pi * t / 4.0)[:, None] * np.linspace(0.2, 1.0, 7), n_basis=20)
    theta, layout = dmp.to_vector(), dmp_layout(dmp)
    assert theta.shape == (148,)
    np.testing.assert_array_equal(setup.movement(theta, layout).to_vector(), theta)
    M = setup.noise_matrix(theta, layout, setup.exploration())
    sd = np.sqrt(np.sum(M**2, axis=1))
    w = np.abs(theta[:140].reshape(7, 20)).max(axis=1)
    np.testing.assert_allclose(sd[:140], np.repeat(0.01 * w, 20), rtol=1e-9)
    np.testing.assert_allclose(sd[140:], [0.05] + [0.01] * 7, rtol=1e-12)
    # The study's tool path is the arm's forward kinematics of the joint rollout at 201 phase points:
    # checked against KinematicChain.fk sample by sample (same chain, same floats up to rounding).
    p, q = JointDMPToolPath(layout, setup.task.config.base_position_m)(theta)
    assert p.shape == (201, 3) and q.shape == (201, 4)
    chain = KinematicChain(base_in_world=pose_matrix(setup.task.config.base_position_m, (1.0, 0.0, 0.0, 0.0)))
    y = np.asarray(dmp.rollout(dt=dmp.tau / 200, duration=dmp.tau).y)
    for k in (0, 57, 200):
        pk, qk = chain.fk(y[k])
        assert np.linalg.norm(p[k] - pk) < 1e-12 and qangle(q[k], qk) < 1e-7


def test_library_floors_import_no_simulator_or_task():
    code = ("import sys, kinpractice.learn.collection, kinpractice.latent.search, kinpractice.latent.setup, "
            "kinpractice.latent.study; bad = [m for m in sys.modules if m.startswith(('kinpractice.sim', "
            "'kinpractice.tasks', 'pybullet'))]; print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
