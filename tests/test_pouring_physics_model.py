"""The reduced in-bottle liquid model alone (pure numpy, no pybullet)."""

import numpy as np
import pytest

from kinpractice.tasks.pouring.liquid import (
    BottleShape,
    ReducedLiquid,
    capacity_below_lip_l,
    discharge_coefficient_at,
    free_surface_level_m,
    lip_height_m,
    volume_below_m3,
)

SHAPE = BottleShape()
DT = 1.0 / 240.0


def onset_angle_rad(shape: BottleShape, volume_l: float) -> float:
    """Smallest tilt at which V_cap(theta) < volume (bisection on the table; V_cap is nonincreasing)."""
    lo, hi = 0.0, np.pi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if capacity_below_lip_l(shape, mid) >= volume_l:
            lo = mid
        else:
            hi = mid
    return hi


def hold(volume_l: float, theta: float, seconds: float) -> ReducedLiquid:
    liquid = ReducedLiquid(SHAPE, volume_l)
    for _ in range(int(round(seconds / DT))):
        liquid.step(theta, DT)
    return liquid


def test_capacity_table_against_direct_integration():
    # The table interpolates in theta (0.5 deg rows) and uses a 256-point rule; a
    # direct 4000-point integration at off-grid angles must agree within 1 % of the
    # bottle capacity (the rule's error is first order where the plane meets a
    # vertical wall at 90 deg; elsewhere it is ~1e-4).
    for deg in (0.0, 17.3, 45.2, 63.1, 77.7, 89.3, 95.4, 111.1, 150.0, 180.0):
        th = np.radians(deg)
        direct = volume_below_m3(SHAPE, th, [lip_height_m(SHAPE, th)], n_quad=4000)[0] * 1e3
        assert capacity_below_lip_l(SHAPE, th) == pytest.approx(direct, abs=0.01 * SHAPE.capacity_l)
    # Upright the bottle holds its whole capacity, upside down nothing.
    assert capacity_below_lip_l(SHAPE, 0.0) == pytest.approx(SHAPE.capacity_l, rel=1e-3)
    assert capacity_below_lip_l(SHAPE, np.pi) == pytest.approx(0.0, abs=1e-9)


def test_free_surface_level_inverts_volume():
    # Level from the table, volume recomputed directly: within 2 ml (table resolution).
    for deg, v in ((30.0, 0.9), (85.0, 0.5), (120.0, 0.2)):
        th = np.radians(deg)
        s = free_surface_level_m(SHAPE, th, v)
        assert volume_below_m3(SHAPE, th, [s], n_quad=2000)[0] * 1e3 == pytest.approx(v, abs=0.002)


@pytest.mark.parametrize("volume_l", [0.3, 0.65, 1.0])
def test_no_outflow_below_lip_angle(volume_l):
    onset = onset_angle_rad(SHAPE, volume_l)
    below = hold(volume_l, onset - np.radians(1.0), 3.0)
    assert below.units == below.initial_units and below.last_flow_m3_s == 0.0
    above = hold(volume_l, onset + np.radians(3.0), 3.0)
    assert above.units < above.initial_units


def test_more_tilt_pours_more():
    poured = [hold(0.6, np.radians(d), 2.0).initial_units - hold(0.6, np.radians(d), 2.0).units for d in (90, 100, 110, 130)]
    assert all(b > a for a, b in zip(poured, poured[1:])), poured


def test_more_fill_pours_earlier_and_more_at_the_same_tilt():
    onsets = [onset_angle_rad(SHAPE, v) for v in (0.3, 0.6, 1.0)]
    assert onsets[0] > onsets[1] > onsets[2]
    # The default bottle starts pouring at ~71 deg with 1.0 l and ~91 deg with 0.3 l:
    # far enough apart (> 15 deg) that the right movement really depends on v.
    assert np.degrees(onsets[0] - onsets[2]) > 15.0
    poured = [(lambda L: L.initial_units - L.units)(hold(v, np.radians(100.0), 1.5)) for v in (0.3, 0.6, 1.0)]
    assert poured[0] < poured[1] < poured[2], poured


def test_bookkeeping_is_integer_exact():
    liquid = ReducedLiquid(SHAPE, 0.537, unit_volume_l=0.002)
    assert liquid.initial_units == 268  # 0.537 l quantized to whole 2 ml units
    released = 0
    for k in range(2000):
        n, _ = liquid.step(np.radians(60 + 0.05 * k), DT)
        released += n
        assert liquid.units + released == liquid.initial_units
    assert released > 0


def test_validation_messages():
    with pytest.raises(ValueError, match="contiguous"):
        BottleShape(sections=((0.0, 0.1, 0.03), (0.12, 0.15, 0.01)))
    with pytest.raises(ValueError, match="volume_l must be in"):
        ReducedLiquid(SHAPE, 2.0)
    with pytest.raises(ValueError, match="unit_volume_l"):
        ReducedLiquid(SHAPE, 0.5, unit_volume_l=0.0)
    with pytest.raises(ValueError, match="dt must be"):
        ReducedLiquid(SHAPE, 0.5).step(1.0, 0.0)
    with pytest.raises(ValueError, match="discharge_volume_exponent must be in"):
        ReducedLiquid(SHAPE, 0.5, discharge_volume_exponent=-0.5)


def test_discharge_coefficient_falls_as_the_bottle_empties():
    """C_d(V) = C_1 (V / 1 l)^k: C_1 at a litre, lower with less left, capped at 1, none when empty."""
    assert discharge_coefficient_at(1.0, 0.47, 0.69) == pytest.approx(0.47)
    assert discharge_coefficient_at(0.3, 0.47, 0.69) == pytest.approx(0.47 * 0.3**0.69)
    assert discharge_coefficient_at(0.3, 0.47, 0.0) == pytest.approx(0.47)
    assert discharge_coefficient_at(50.0, 0.47, 0.69) == 1.0
    assert discharge_coefficient_at(0.0, 0.47, 0.69) == 0.0


def test_the_flow_law_is_orifice_flow_at_the_volume_left():
    """One step with the law releases what the constant-C_d law at C_d(V) releases at the same tilt and fill."""
    theta = np.radians(110.0)
    for volume_l in (0.35, 0.8):
        law = ReducedLiquid(SHAPE, volume_l, unit_volume_l=1e-5, discharge_coefficient=0.47, discharge_volume_exponent=0.69)
        const = ReducedLiquid(SHAPE, volume_l, unit_volume_l=1e-5,
                              discharge_coefficient=discharge_coefficient_at(law.continuous_volume_l, 0.47, 0.69),
                              discharge_volume_exponent=0.0)
        law.step(theta, DT)
        const.step(theta, DT)
        assert law.last_flow_m3_s > 0 and law.last_flow_m3_s == pytest.approx(const.last_flow_m3_s, rel=1e-12)
