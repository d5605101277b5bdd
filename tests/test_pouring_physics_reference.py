"""The all-particle reference against the reduced model: poured volume vs tilt.

Same jar, same kinematic tilt about the mouth (45 -> 115 deg at 10 deg/s), same
1 ml units. The reference is a hollow open-top jar of boxes filled with 120
frictionless spheres; the reduced model is the fill-level + orifice model.

Why an open jar: a heap of rigid spheres does not drain off a flat shoulder
(nothing pushes a sphere sideways off a ledge, water's pressure does), so a
bottle with a shoulder would measure the ledge, not the model.

Why the tolerance is in tilt: a heap of rigid spheres is a granular medium; it
holds a sloped surface where water levels (measured: at 80 deg the heap rises
3 cm above the lip, 99 ml held where water would hold 29 ml; 60 solver
iterations instead of 10 give 88 ml; 0.5 ml particles change the tilt at half
poured by only 0.7 deg, so it is not particle size). The reference therefore
pours *later*: measured at 5 deg/s it reaches 25/50/75 % poured 9.3/6.8/3.9 deg
after the reduced model, at this test's 10 deg/s 8.3/5.3/2.3 deg (largest volume
difference at one tilt: 39 ml of 120), and both are empty by 100 deg. The test allows the
reference to lag by up to 12 deg and to lead by at most 2 deg.
"""

import numpy as np
import pybullet as p
import pytest

from kinpractice.tasks.pouring.liquid import BottleShape, capacity_below_lip_l
from kinpractice.tasks.pouring.scene import build_stand_scene, mouth_pivot_pose

JAR = BottleShape(sections=((0.0, 0.10, 0.03),), empty_mass_kg=0.15)
VOLUME_L = 0.12
UNIT_L = 0.001
RATE_DEG_S = 10.0


def poured_vs_tilt(mode):
    client = p.connect(p.DIRECT)
    try:
        mouth = np.array([0.57, 0.0, 0.75 + 0.03 + 0.126 + 0.07])
        o, rot = mouth_pivot_pose(mouth, np.radians(45.0), JAR)
        scene = build_stand_scene(
            client, VOLUME_L, (0.6, 0.0), mode=mode, bottle_shape=JAR, unit_volume_l=UNIT_L, seed=0,
            bottle_origin_m=o, bottle_rotation=rot, settle_s=1.0,
            # The task's C_d(V) is calibrated on the task's bottle; this jar gets a constant C_d.
            **({"discharge_coefficient": 0.4, "discharge_volume_exponent": 0.0} if mode == "reduced" else {}),
        )
        ph = scene.physics
        assert ph.ground_truth().left_bottle == 0  # nothing lost while settling at 45 deg
        tilts, poured = [], []
        n = int(round((115.0 - 45.0) / RATE_DEG_S / ph.time_step_s))
        for k in range(n):
            deg = 45.0 + (115.0 - 45.0) * (k + 1) / n
            scene.set_bottle_pose(*mouth_pivot_pose(mouth, np.radians(deg), JAR))
            scene.step()
            if k % 6 == 0:
                tilts.append(np.degrees(ph.tilt_rad()))
                poured.append(ph.ground_truth().left_bottle * UNIT_L)
        return np.array(tilts), np.array(poured)
    finally:
        p.disconnect(client)


@pytest.fixture(scope="module")
def curves():
    return {mode: poured_vs_tilt(mode) for mode in ("particles", "reduced")}


def tilt_at_fraction(tilts, poured, fraction):
    return float(tilts[np.argmax(poured >= fraction * VOLUME_L)])


def test_neither_pours_before_the_lip(curves):
    # V_cap(theta) >= 0.12 l up to ~66 deg for this jar: nothing may leave by 62 deg.
    assert capacity_below_lip_l(JAR, np.radians(62.0)) > VOLUME_L
    for tilts, poured in curves.values():
        assert poured[tilts <= 62.0].max() == 0.0


def test_both_empty_the_jar(curves):
    for tilts, poured in curves.values():
        assert poured[tilts >= 112.0].min() >= 0.95 * VOLUME_L


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.75])
def test_reference_and_reduced_model_agree_in_tilt(curves, fraction):
    ref = tilt_at_fraction(*curves["particles"], fraction)
    red = tilt_at_fraction(*curves["reduced"], fraction)
    # Tolerance: see the module docstring (granular heap lags water by up to ~10 deg).
    assert -2.0 <= ref - red <= 12.0, (fraction, ref, red)


def test_task_bottle_takes_a_full_litre_of_particles():
    """The task's bottle (body, shoulder, neck) as the hollow all-particle body holds 1.0 l of 2 ml
    spheres: a square grid holds only ~0.85 l of them at once, so the fill lets each grid fall
    and stacks the next one above the heap (PouringPhysics._fill_bottle); none may end outside."""
    client = p.connect(p.DIRECT)
    try:
        scene = build_stand_scene(client, 1.0, (0.6, 0.0), mode="particles", unit_volume_l=0.002, settle_s=0.25,
                                  particle_visuals=False)
        truth = scene.physics.ground_truth()
        assert truth.initial == 500 and truth.bottle == 500
        ph = scene.physics
        origin, rot = ph.bottle_frame()
        local = (ph.pool.positions(np.arange(ph.pool.n_released)) - origin) @ rot
        # Every centre inside the inside cylinders less the sphere's radius; the walls are 12 boxes,
        # whose polygon's corners lie r (1 / cos 15 deg - 1) outside the circle, plus 0.5 mm.
        shape = BottleShape()
        radial = np.hypot(local[:, 0], local[:, 1])

        def within(r):
            return radial <= r / np.cos(np.pi / 12) - ph.pool.radius_m + 5e-4

        in_body = (local[:, 2] <= shape.sections[0][1]) & within(shape.sections[0][2])
        in_neck = (local[:, 2] > shape.sections[0][1]) & within(shape.mouth_radius_m)
        assert np.all(in_body | in_neck) and local[:, 2].max() < shape.mouth_z_m
    finally:
        p.disconnect(client)
