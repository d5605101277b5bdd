"""The pouring task has the nonlinearity that makes generalization worth something.

Four demonstrations at the corners of the query rectangle (1.0 l in the
bottle); the DMP whose parameters are the plain average of the four is
replayed with the glass at the centre of the rectangle. Joint-space averaging
is not Cartesian averaging (forward kinematics is nonlinear), so the lip of
the bottle ends up 2-3 cm away from where the teacher would hold it and the
stream partly misses the glass. ``scenarios/record_pouring_demos.py`` prints
the same check for every pair and quadruple of neighbours.
"""

from __future__ import annotations

import numpy as np

from kinpractice.primitives import DMP
from kinpractice.tasks.pouring.records import fit_demonstration
from kinpractice.tasks.pouring.task import N_BASIS, PouringTask


def test_average_of_corner_demonstrations_is_not_good_enough():
    # Ideal sensors and identical trials: the claim is about the joint-space average itself,
    # and the development measurement below was made without sensor noise.
    task = PouringTask(sensors="ideal")
    corners = [q for q in task.corner_queries() if q[2] == 1.0]
    vectors = [fit_demonstration(task.demonstrate(q, seed=k)).to_vector() for k, q in enumerate(corners)]
    centre = np.array([np.mean(task.config.x_range_m), np.mean(task.config.y_range_m), 1.0])
    average = DMP.from_vector(np.mean(vectors, axis=0), task.home_joint_angles(), N_BASIS)
    out = task.execute(average, centre, seed=0)
    assert out.failure is None
    m = out.measurements
    # Measured in development: R = 0.38 with 0.08 l spilled (the corners replay at R >= 0.96).
    # R below 0.7 means at least 0.06 l off target or spilled: clearly "not good enough"
    # next to the 0.9 at which the structured-exploration paper's learner stops.
    assert out.reward < 0.7
    assert m["spill_l_true"] > 0.02
    # The sensors see the spill too (the reward uses them): F/T minus scale within 3 ml of the truth.
    assert abs(m["spill_l"] - m["spill_l_true"]) < 0.003
