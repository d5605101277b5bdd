"""Plain configuration of the pouring scene and the task's constants (metres, litres, seconds, newtons)."""

from __future__ import annotations

from dataclasses import dataclass, field

from kinpractice.tasks.pouring.liquid import DISCHARGE_COEFFICIENT, DISCHARGE_VOLUME_EXPONENT
from kinpractice.tasks.pouring.teacher import PourScript

TARGET_L = 0.2
N_BASIS = 20


@dataclass(frozen=True)
class PouringConfig:
    """Plain configuration of the pouring scene (metres, litres, seconds, newtons).

    The query rectangle (0.24 m x 0.10 m in front of the left arm) was
    chosen with the arm's kinematics: the teacher tilts the bottle to 118 deg
    to pour 0.2 l out of 0.3 l (the flow law's C_d falls as the bottle
    empties), and joint 7 reaches its limit at about 120 deg at y = 0.10 m
    (measured: the 0.3 l demonstrations at the y = 0.10 m corners left the
    limit by 1 mrad). At y >= 0.14 m the corner demonstrations keep joint 7
    0.047 rad inside (measured 0.651 of 0.698 rad at (0.62, 0.14, 0.3));
    widening x to 0.35-0.65 m put joint 1 on its limit at the (0.35, 0.10)
    corner. Over this width the joint-space average
    of the corner movements misses the glass centre by 2-3 cm (forward
    kinematics is not linear), which is what generalization must fix.
    """

    x_range_m: tuple[float, float] = (0.38, 0.62)
    y_range_m: tuple[float, float] = (0.14, 0.24)
    volume_range_l: tuple[float, float] = (0.3, 1.0)
    base_position_m: tuple[float, float, float] = (0.0, 0.0, 1.05)
    home_flange_m: tuple[float, float, float] = (0.50, 0.35, 1.04)
    table_top_z_m: float = 0.75
    table_center_xy_m: tuple[float, float] = (0.55, 0.15)
    table_half_xy_m: tuple[float, float] = (0.35, 0.45)
    grasp_height_m: float = 0.10
    lip_above_rim_m: float = 0.05
    lip_behind_centre_m: float = 0.02
    unit_volume_l: float = 0.002
    #: C_1 and k of the bottle's flow law C_d(V) = C_1 (V / 1 l)^k (:mod:`~kinpractice.tasks.pouring.liquid`),
    #: calibrated on the all-particle bottle of ``scenarios/flow_law_reference.py``.
    discharge_coefficient: float = DISCHARGE_COEFFICIENT
    discharge_volume_exponent: float = DISCHARGE_VOLUME_EXPONENT
    timestep_s: float = 1.0 / 240.0
    #: Constraint-solver iterations per step. The arm's motor, weld and contact rows take about 1 %
    #: of a rollout's stepping per iteration (callgrind); 50 -> 20 made rollouts ~30 % cheaper to step
    #: and moved, over the 8 corners x 3 rollout seeds, the glass reading by at most one 2 ml unit
    #: (5 of 24, mean +0.4 ml; with ideal sensors 8 of 16 poured one unit more, mean +1 ml), R by
    #: -0.0016 on average (seed-to-seed std 0.012; ideal sensors -0.005), the max tracking error by
    #: +0.5 mrad, and the ideal wrist F/T's error on the poured volume from 0.07 to 0.26 ml
    #: (``benchmarks/pouring_solver_iterations.py``).
    solver_iterations: int = 20
    hand_stiffness_n_m: float = 1500.0
    hand_damping_ns_m: float = 80.0
    hand_rot_stiffness_nm_rad: float = 20.0
    hand_rot_damping_nms_rad: float = 0.6
    hand_tremor_m: float = 0.0003
    null_space_stiffness_nm_rad: float = 5.0
    pre_settle_s: float = 0.5
    ft_average_steps: int = 60
    max_settle_s: float = 4.0
    rest_speed_m_s: float = 0.05
    dmp_dt_s: float = 0.01
    script: PourScript = field(default_factory=PourScript)

