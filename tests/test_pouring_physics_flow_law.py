"""The bottle's flow law against an all-particle liquid in the task's own bottle, under the teacher's pours.

The stored reference (``tests/data/flow_law_reference.json``, written by
``scenarios/flow_law_reference.py --store-test-reference``): for 0.3, 0.65 and 1.0 l the
teacher's demonstrated pour in the task's scene (the bottle's tilt after every physics
step) and the poured volume of a position-based liquid (:mod:`kinpractice.tasks.pouring.fluid_reference`)
filling the task's bottle (body, shoulder, neck) driven along it. The reduced model, fed
the same tilts with the task's flow law (calibrated on these three fills), must stay within
its measured distance from it plus the reference's own spread (``TOLERANCES`` below,
measured by the scenario), and so must it on two fills, a glass position and a seed it was
not calibrated on (``tests/data/flow_law_heldout.json``).

The position-based liquid itself is checked against hydrostatics at a coarse lattice: it
levels out, holds what the bottle holds below its lip, conserves its particles.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from kinpractice.tasks.pouring import flow_reference as fr
from kinpractice.tasks.pouring.config import PouringConfig
from kinpractice.tasks.pouring.fluid_reference import BottleFluid, FluidSettings
from kinpractice.tasks.pouring.liquid import BottleShape, capacity_below_lip_l
from kinpractice.tasks.pouring.scene import tilt_rotation

DATA = Path(__file__).parent / "data" / "flow_law_reference.json"


@pytest.fixture(scope="module")
def stored():
    return json.loads(DATA.read_text())


def _compare(case, coefficient: float, exponent: float) -> dict:
    mod = fr.model_pour(case["tilt_every_step_rad"], case["volume_l"], case["time_step_s"], coefficient,
                        volume_exponent=exponent, initial_tilt_rad=case["initial_tilt_rad"])
    return fr.compare_pours(case["time_s"], case["poured_l"], mod[case["sample_step"]])


TASK_LAW = (PouringConfig().discharge_coefficient, PouringConfig().discharge_volume_exponent)


@pytest.fixture(scope="module")
def comparisons(stored):
    return {key: _compare(case, *TASK_LAW) for key, case in stored["cases"].items()}


# How far the task's law (C_d = 0.47 (V / 1 l)^0.69) is from the fluid reference at each fill,
# on these 20 Hz samples: RMS 9.0 / 7.5 / 7.1 ml, onset -0.35 / -0.10 / -0.25 s, final -10.3 /
# -19.6 / -13.0 ml at 0.3 / 0.65 / 1.0 l; plus the reference's own spread at 0.3 l
# ("fluid_spread" of benchmarks/results/flow_law_reference.json: another seed 0.7 ml RMS, twice
# the iterations 0.8 ml, 6 -> 5 -> 4 mm lattice 3.8 and 2.5 ml RMS, onset 0.08 s, final 5.4 and
# 4.1 ml), rounded up to 5 ml RMS, 0.1 s and 10 ml. A constant C_d cannot meet them: the best
# one (0.33) is 46 ml RMS off at 0.3 l, the former 0.4 61 ml.
TOLERANCES = {  # fill: (RMS l, |onset difference| s, |final difference| l)
    "0.3": (0.014, 0.45, 0.021),
    "0.65": (0.013, 0.20, 0.030),
    "1": (0.013, 0.35, 0.024),
}


def test_stored_reference_is_the_task_bottle_under_the_teacher_pours(stored):
    assert set(stored["cases"]) == {"0.3", "0.65", "1"}
    for key, case in stored["cases"].items():
        # The noisy task's trial adds a few ml to the nominal fill (3 ml std).
        assert abs(case["volume_l"] - float(key)) < 0.015
        tilt = np.degrees(case["tilt_every_step_rad"])
        # The teacher tilts past the lip angle of its fill and back upright.
        lip = next(d for d in np.arange(0.0, 180.0, 0.5) if capacity_below_lip_l(BottleShape(), np.radians(d))
                   <= case["volume_l"])
        assert tilt.max() > lip and tilt[-1] < 5.0
        # The reference poured: the fluid left the bottle through the neck.
        assert case["poured_l"][-1] > 0.05


@pytest.mark.parametrize("key", ["0.3", "0.65", "1"])
def test_reduced_model_pours_like_the_fluid_reference(comparisons, key):
    c = comparisons[key]
    rms, onset, final = TOLERANCES[key]
    assert c["rms_l"] <= rms, c
    assert abs(c["onset_difference_s"]) <= onset, c
    assert abs(c["final_difference_l"]) <= final, c


@pytest.mark.parametrize("law", [(0.5, 1.0), (2.0, 1.0), (None, 0.0)], ids=["half C_1", "twice C_1", "constant"])
def test_the_comparison_tells_a_wrong_flow_law(stored, law):
    """Half or twice the task's C_1, or the best constant C_d, breaks the RMS bound at some fill:
    the check is not blind to the law."""
    factor, exponent_factor = law
    if factor is None:
        coefficient, exponent = stored["fit"]["best_discharge_coefficient"], 0.0
    else:
        coefficient, exponent = factor * TASK_LAW[0], exponent_factor * TASK_LAW[1]
    over = [_compare(case, coefficient, exponent)["rms_l"] > TOLERANCES[key][0] for key, case in stored["cases"].items()]
    assert any(over)


def test_the_task_law_is_the_one_fitted_to_the_reference(stored):
    fit = stored["fit"]["law"]
    assert (fit["coefficient"], fit["volume_exponent"]) == pytest.approx(TASK_LAW)


def _fluid(deg: float, steps: int = 120, d0: float = 0.008, volume_l: float = 0.3):
    rot = tilt_rotation(np.radians(deg))
    fluid = BottleFluid(BottleShape(), volume_l, np.zeros(3), rot, FluidSettings(spacing_m=d0))
    for _ in range(steps):
        fluid.step(np.zeros(3), rot, 1.0 / 240.0)
    return fluid


def test_fluid_reference_stands_near_the_water_level():
    """Upright, 0.3 l: the surface (top particle centres + d0 / 2) near V / (pi r^2) = 54.1 mm.

    Four Jacobi iterations leave a position-based liquid slightly compressed under its own
    weight: measured 4.3 % low at d0 = 5 mm, 5.2 % at 6 mm, 4.6-5.9 % at 8 mm (0.5-2 s); a
    rigid-sphere heap at the task's 2 ml spheres stands higher, not lower. Bound: 7 % low,
    1 % high."""
    fluid = _fluid(0.0)
    assert fluid.n == int(round(0.3e-3 / 0.008**3)) and not fluid.left.any()
    surface = np.sort(fluid.x[:, 2])[-30:].mean() + 0.004
    water = 0.3e-3 / (np.pi * BottleShape().sections[0][2] ** 2)
    assert 0.93 * water < surface < 1.01 * water


def test_fluid_reference_holds_below_the_lip_and_drains_above_it():
    assert capacity_below_lip_l(BottleShape(), np.radians(60.0)) > 0.3
    held = _fluid(60.0)
    assert not held.left.any()
    # At 150 deg nothing stays below the lip (V_cap = 0): the liquid runs out through the
    # neck at once (measured: a quarter of it within 0.5 s at d0 = 8 mm).
    drained = _fluid(150.0)
    assert drained.poured_l() > 0.15 * 0.3
    assert np.count_nonzero(drained.left) * drained.unit_l == pytest.approx(drained.poured_l())


def test_fluid_reference_drains_an_orifice_with_the_textbook_coefficient():
    """Torricelli's set-up, the ground truth the reference is held to: a jar held upside down,
    its liquid running out through a round hole in a 2 mm plate. Water through a sharp-edged
    orifice has C_d ~ 0.61 (vena contracta). Measured: 0.53 with 5 particle spacings across
    the hole (40 mm hole, d0 = 8 mm, this test), 0.54 and 0.60 with 5.2 and 6.5 across the
    task's 26 mm neck (d0 = 5 and 4 mm): it converges towards the textbook value from below.
    Bounds 0.45-0.70."""
    from kinpractice.tasks.pouring.fluid_reference import orifice_discharge_coefficient

    out = orifice_discharge_coefficient(hole_radius_m=0.020, settings=FluidSettings(spacing_m=0.008))
    assert 0.45 <= out["discharge_coefficient"] <= 0.70, out


HELDOUT = Path(__file__).parent / "data" / "flow_law_heldout.json"


def test_the_law_holds_on_fills_and_a_glass_it_was_not_calibrated_on():
    """0.45 and 0.8 l, the glass at (0.55, 0.17) m, the teacher's seed 7 (``scenarios/flow_law_reference.py
    --volumes 0.45 0.8 --seed 7 --query-xy 0.55 0.17``, benchmarks/results/flow_law_heldout.json):
    measured RMS 9.4 / 6.7 ml, onset -0.20 / -0.15 s, final -17 / -20 ml. Held to the loosest of the
    calibration fills' bounds; and the law must beat the former constant C_d 0.4 (measured 43 / 4.7 ml RMS)
    on the mean."""
    cases = json.loads(HELDOUT.read_text())["cases"]
    assert set(cases) == {"0.45", "0.8"}
    rms_bound = max(t[0] for t in TOLERANCES.values())
    onset_bound = max(t[1] for t in TOLERANCES.values())
    final_bound = max(t[2] for t in TOLERANCES.values())
    law, constant = [], []
    for case in cases.values():
        c = _compare(case, *TASK_LAW)
        assert c["rms_l"] <= rms_bound and abs(c["onset_difference_s"]) <= onset_bound, c
        assert abs(c["final_difference_l"]) <= final_bound, c
        law.append(c["rms_l"])
        constant.append(_compare(case, 0.4, 0.0)["rms_l"])
    assert np.mean(law) < 0.5 * np.mean(constant), (law, constant)
