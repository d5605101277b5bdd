"""The pouring reward of the structured-exploration paper's eq. 7, from the sensor readings."""

from __future__ import annotations

import numpy as np

from kinpractice.tasks.pouring.config import TARGET_L


def reward_eq7(glass_l: float, spill_l: float, target_l: float = TARGET_L) -> float:
    """The structured-exploration paper eq. 7: R = 5 (0.2 - |0.2 - m_g| - m_s) clipped to [0, 1]; m_s below 0 (sensor noise) counts as 0."""
    return float(np.clip(5.0 * (target_l - abs(target_l - glass_l) - max(spill_l, 0.0)), 0.0, 1.0))

