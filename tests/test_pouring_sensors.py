"""The pouring sensor and world models against the simulator's ground truth.

One scene (pybullet DIRECT) serves many sensor instances with their own
seeds: every :class:`ScaleDisplay` and :class:`WristForceReader` reads the
same simulated scale and wrist joint, so the spread of their errors is the
model's alone. The tolerances are statistical bounds for 20 draws, derived
from the model's own numbers in each test.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from kinpractice.tasks.pouring.rig import PouringScene
from kinpractice.tasks.pouring.sensors import (
    ScaleDisplay,
    SensorModel,
    TrialVariation,
    WristForceReader,
    resolve_sensor_model,
)
from kinpractice.tasks.pouring.task import PouringConfig, PouringTask

N = 20
MODEL = SensorModel()


def test_model_names_and_validation():
    assert resolve_sensor_model("ideal").is_ideal and not resolve_sensor_model("noisy").is_ideal
    assert resolve_sensor_model(MODEL) is MODEL
    with pytest.raises(ValueError, match="sensors must be one of"):
        resolve_sensor_model("perfect")
    with pytest.raises(ValueError, match="scale_noise_kg must be a finite number >= 0"):
        SensorModel(scale_noise_kg=-1.0)
    with pytest.raises(ValueError, match="sensors must be one of"):
        PouringTask(sensors="exact")
    assert PouringTask(sensors="ideal").sensor_model.describe()["name"] == "ideal"


def test_trial_variation_is_seeded_and_has_the_model_spread():
    assert TrialVariation.draw(SensorModel.ideal(), 5).is_none
    a, b = TrialVariation.draw(MODEL, 7), TrialVariation.draw(MODEL, 7)
    assert a.glass_offset_m == b.glass_offset_m and a.volume_offset_l == b.volume_offset_l
    draws = [TrialVariation.draw(MODEL, s) for s in range(400)]
    glass = np.array([d.glass_offset_m for d in draws]).ravel()
    volume = np.array([d.volume_offset_l for d in draws])
    grasp = np.array([d.grasp_offset_m for d in draws]).ravel()
    # The sample std of n normals has relative standard error 1/sqrt(2n) (2.5 % for 800 values,
    # 3.5 % for 400): 15 % is more than 4 standard errors.
    assert np.std(glass) == pytest.approx(MODEL.glass_position_std_m, rel=0.15)
    assert np.std(volume) == pytest.approx(MODEL.volume_std_l, rel=0.15)
    assert np.std(grasp) == pytest.approx(MODEL.grasp_offset_std_m, rel=0.15)
    tilt = [math.degrees(math.acos(min(1.0, d.grasp_rotation[2, 2]))) for d in draws]
    # Two independent 1-degree rotations: the tilt of the axis is Rayleigh, mean 1.25 degrees.
    assert np.mean(tilt) == pytest.approx(math.sqrt(math.pi / 2), rel=0.15)


@pytest.fixture(scope="module")
def scene():
    with PouringScene(PouringConfig(), (0.5, 0.15), 0.3, seed=0, renderable=False) as sc:
        yield sc


def test_scale_reads_a_known_load_within_its_noise(scene):
    cfg = scene.config
    displays = [ScaleDisplay(MODEL, scene.scale, cfg.timestep_s, seed=s) for s in range(N)]
    for d in displays:
        scene.world.add_post_step(d.sample)
    scene.arm.hold()
    scene.world.step(int(0.5 / cfg.timestep_s))
    for d in displays:
        d.tare()
    scene.scale.tare()
    # 0.2 kg into the glass body, as frozen particles add theirs.
    glass_kg = p.getDynamicsInfo(scene.glass_body, -1, physicsClientId=scene.world.client_id)[0]
    p.changeDynamics(scene.glass_body, -1, mass=glass_kg + 0.2, physicsClientId=scene.world.client_id)
    scene.world.step(int(0.5 / cfg.timestep_s))
    truth = scene.scale.read_kg()
    assert truth == pytest.approx(0.2, abs=2e-4)  # the simulated scale itself (60-step mean)
    readings = np.array([d.read_kg() for d in displays])
    for d in displays:
        scene.world.remove_post_step(d.sample)
    # Whole grams, as a kitchen scale shows.
    np.testing.assert_allclose(readings * 1000, np.round(readings * 1000), atol=1e-9)
    err_g = (readings - truth) * 1000
    # Per reading: tare and read noise (0.5 g each) and the 1 g quantization: std
    # sqrt(2 * 0.25 + 1/12) = 0.76 g; the display's residual lag after 0.5 + 2.5 s is
    # 0.2 kg * 0.29 * exp(-6.25) = 0.1 g. Mean of 20 within 0.1 g + 3 std / sqrt(20) = 0.6 g;
    # the sample std of 20 lies within 0.5x-1.5x of the model's with probability > 0.999.
    sigma = math.sqrt(2 * 0.5**2 + 1 / 12)
    assert abs(err_g.mean()) < 0.1 + 3 * sigma / math.sqrt(N)
    assert 0.5 * sigma < err_g.std(ddof=1) < 1.5 * sigma


def test_scale_weighs_liquid_lying_on_its_pan(scene):
    cfg = scene.config
    on_pan = {"kg": 0.0}
    display = ScaleDisplay(MODEL, scene.scale, cfg.timestep_s, seed=0, extra_load_kg=lambda: on_pan["kg"])
    ideal = ScaleDisplay(SensorModel.ideal(), scene.scale, cfg.timestep_s, seed=0, extra_load_kg=lambda: on_pan["kg"])
    for d in (display, ideal):
        scene.world.add_post_step(d.sample)
    scene.world.step(12)
    display.tare(), ideal.tare()
    before = display.read_kg()
    on_pan["kg"] = 0.010
    scene.world.step(12)
    after = display.read_kg()
    for d in (display, ideal):
        scene.world.remove_post_step(d.sample)
    # 10 g of spilled liquid on the pan: the noisy scale shows it (to its 0.76 g std, 4 std
    # bound), the ideal model, like the simulator, does not weigh what it cannot feel.
    assert abs((after - before) - 0.010) < 0.004
    assert ideal.read_kg() == pytest.approx(scene.scale.read_kg() - ideal.tare_kg + scene.scale.tare_kg, abs=1e-12)


def test_wrist_force_difference_is_within_noise_and_drift(scene):
    clock = {"t": 0.0}
    readers = [WristForceReader(MODEL, scene.ft, lambda: clock["t"], seed=s) for s in range(N)]
    scene.arm.hold()
    scene.world.step(60)
    truth = scene.ft.measure(60).force_n
    before = np.array([r.measure_force_n(60) for r in readers])
    clock["t"] = 10.0  # ten seconds of bias drift between the readings, as over a rollout
    after = np.array([r.measure_force_n(60) for r in readers])
    truth_after = scene.ft.measure(60).force_n
    # At rest the simulated force does not change (< 1 mN): the difference's truth is ~0.
    assert np.max(np.abs(truth_after - truth)) < 1e-3
    diff = (before - after)[:, 2]
    # Per axis: white noise 0.06 N and the 1/16 N quantization over 60 samples, twice, plus
    # the random walk 0.005 N/sqrt(s) over 10 s: std = 0.0195 N (2 g). Bounds as for the scale.
    sigma = math.sqrt(2 * (0.06**2 + (1 / 16) ** 2 / 12) / 60 + 0.005**2 * 10)
    assert abs(diff.mean()) < 3 * sigma / math.sqrt(N)
    assert 0.5 * sigma < diff.std(ddof=1) < 1.5 * sigma
    # Each reading carries the constant bias (0.5 N std), which the difference cancels.
    assert np.std(before[:, 2] - truth[2]) > 0.2


def test_ideal_scene_reads_the_simulator_and_noisy_scene_varies_the_world():
    cfg = PouringConfig()
    with PouringScene(cfg, (0.5, 0.15), 0.3, seed=3, renderable=False, sensors=SensorModel.ideal()) as sc:
        assert sc.display is None and sc.force_reader is None
        assert sc.glass_xy_m == (0.5, 0.15) and sc.volume_l == 0.3
    with PouringScene(cfg, (0.5, 0.15), 0.3, seed=3, renderable=False, sensors=MODEL) as sc:
        v = TrialVariation.draw(MODEL, 3)
        assert sc.glass_xy_m == pytest.approx((0.5 + v.glass_offset_m[0], 0.15 + v.glass_offset_m[1]))
        assert sc.volume_l == pytest.approx(0.3 + v.volume_offset_l)
        pos = p.getBasePositionAndOrientation(sc.glass_body, physicsClientId=sc.world.client_id)[0]
        assert pos[:2] == pytest.approx(sc.glass_xy_m, abs=1e-6)
        # The bottle is where the varied grasp holds it.
        assert sc.grasp_broken_reason() is None


def test_ideal_task_gives_the_readings_of_the_model_free_simulator():
    """With ``sensors="ideal"`` nothing is drawn and nothing is added: the scale reads the glass's
    constraint force and the F/T the holder's, so the readings are the simulator's own, within
    what a force reading misses of the particle count (measured at this query and seed: scale
    +2.0e-6 l, F/T -8.7e-5 l; the F/T's error over the corners is 0.07-0.26 ml,
    ``PouringConfig.solver_iterations``); bounds 1e-5 l and 3e-4 l. Two trial seeds give the same
    readings to 1e-14 l (ideal: trials do not vary; the particles' release spots do)."""
    from kinpractice.tasks.pouring.reward import reward_eq7
    from kinpractice.tasks.pouring.task import fit_demonstration

    task = PouringTask(sensors="ideal")
    q = np.array([0.38, 0.14, 0.3])
    dmp = fit_demonstration(task.demonstrate(q, seed=0))
    outs = [task.execute(dmp, q, seed=s) for s in (0, 1)]
    m = outs[0].measurements
    assert abs(m["glass_l"] - m["glass_l_true"]) < 1e-5
    assert abs(m["poured_l"] - m["poured_l_true"]) < 3e-4
    assert m["spill_l"] == pytest.approx(m["poured_l"] - m["glass_l"], abs=1e-12)
    assert outs[0].reward == pytest.approx(reward_eq7(m["glass_l"], max(m["spill_l"], 0.0)), abs=1e-9)
    assert outs[1].measurements["glass_l"] == pytest.approx(m["glass_l"], abs=1e-14)
    assert outs[1].measurements["poured_l"] == pytest.approx(m["poured_l"], abs=1e-12)
