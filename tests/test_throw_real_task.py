"""The collection on the pybullet throwing task: a few rollouts, stored with the task's own measurements."""

from __future__ import annotations

import numpy as np
import pytest

from kinpractice.experiments import latent_collect as C
from kinpractice.knowledge import KnowledgeBase
from kinpractice.tasks.throwing.rewards import reward_for


def test_collect_on_throwing_task_stores_every_rollout(tmp_path):
    from kinpractice.tasks.throwing.latent import throwing_latent_setup

    setup = throwing_latent_setup()
    task = setup.task
    cfg = C.CollectConfig(iterations_per_target=2, batch_targets=2)
    with KnowledgeBase(tmp_path / "throws.db", create=True) as kb:
        res = C.collect_rollouts(setup, kb, 4, cfg)
        demo = kb.movements(task.name, "demonstration", with_trajectory=False)
        rollouts = kb.movements(task.name, "rollout", with_trajectory=False)
    assert res["done"] == 4 and len(rollouts) == 4 and len(demo) == 1
    for m in rollouts:
        assert m.parameters.shape == (164,)
        if m.extra["iteration"] == 0:
            # Every target starts from the demonstrated throw itself.
            assert np.array_equal(m.parameters, demo[0].parameters)
        if "failure" in m.extra:
            assert m.reward == 0.0
            continue
        meas = m.measurements
        # The stored reward is the task's exact reward of the stored landing errors (same formula,
        # same floats: 1e-12 allows only rounding).
        expected = reward_for("exact", meas["downrange_error_m"], meas["lateral_error_m"], bool(meas["hit"]),
                              task.scene.basket_inner_radius_m)
        assert m.reward == pytest.approx(expected, abs=1e-12)
        target = task.target_xy(m.query)
        assert meas["error_m"] == pytest.approx(np.hypot(meas["landing_x"] - target[0],
                                                         meas["landing_y"] - target[1]), abs=1e-9)
