"""Reward systems for throwing: exact, unsigned and signed (the autoencoder paper; Pahic et al., Humanoids 2018).

Pahic et al. compare a continuous reward computed from the measured landing
error with two discrete, user-like rewards: a grade of closeness only
(*unsigned*) and a grade plus the direction of the miss (*signed*). The
paper's own level boundaries were not available to us; the definitions below
are ours, stated exactly. All errors are in metres, on the floor, relative to
the basket centre:

``downrange`` = (landing - target) . u, u the unit vector from the throw origin
to the target (> 0: too long, < 0: too short);
``lateral`` = (landing - target) . (e_z x u) (> 0: left of the target, < 0: right);
``e = sqrt(downrange^2 + lateral^2)``.

Exact
    ``R = exp(-e / 0.5 m)``: 1 on the target, 0.82 at 0.1 m, 0.14 at 1 m; strictly
    decreasing, never 0, so PoWER's reward-weighted averaging always has a gradient.
Unsigned
    A grade ``G`` in {0, 1, 2, 3, 4} as a user would give it by eye:
    4 "in the basket" (``hit``), 3 "very close" (e < 0.2 m), 2 "close" (e < 0.3 m),
    1 "far" (e < 0.45 m), 0 "very far" (e >= 0.45 m or no landing). ``R = G / 4``.
    The grades span the errors learning actually meets: a learner starts 0.2-0.45 m
    from the target (test targets are at least 0.2 m from the start throw's landing,
    inside a box around it) and hits within the basket's 0.15 m, and each grade
    stands for an error 1.5 times the next better one's. Grades of 0.3 / 0.6 / 1.0 m
    put nearly every throw of a run into grade 3, a reward that is 0 or 1 in effect.
Signed
    The same grade plus the direction of the miss: ``downrange_direction`` in
    {-1 too short, 0, +1 too long} and ``lateral_direction`` in {-1 right, 0, +1 left},
    0 when the error along that axis is within the basket radius. The PoWER
    reward is ``R = G / 4`` as for unsigned (non-negative, as PoWER requires);
    the directions are for the learner: :func:`signed_error_estimate` turns a
    signed grade into an estimated error vector and :func:`bracketing_proposal`
    uses a too-short and a too-long rollout to propose the next parameters
    (regula falsi between an under- and an over-shoot, the idea of Nemec, Vuga
    and Ude, Advanced Robotics 2013, ref. [9] of the autoencoder paper).

A failed rollout (no landing, IK failure, limits) has reward 0 in every system.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REWARD_SYSTEMS = ("exact", "unsigned", "signed")

#: Length scale of the exact reward, metres.
EXACT_SCALE_M = 0.5
#: Upper bounds (metres) of the grades 3, 2, 1; grade 4 is a hit, 0 is beyond the last bound
#: (module docstring: 4/3, 2 and 3 basket radii of 0.15 m).
GRADE_BOUNDS_M = (0.2, 0.3, 0.45)
#: The learner's guess of the error of a grade-0 throw, which has no upper bound (metres).
FAR_ERROR_M = 0.6
MAX_GRADE = 4
GRADE_NAMES = {4: "in the basket", 3: "very close", 2: "close", 1: "far", 0: "very far"}


def check_reward_system(reward: str) -> str:
    if reward not in REWARD_SYSTEMS:
        raise ValueError(f"reward must be one of {REWARD_SYSTEMS}, got {reward!r}")
    return reward


def landing_errors(landing_xy_m, target_xy_m, origin_xy_m=(0.0, 0.0)) -> tuple[float, float]:
    """Signed (downrange, lateral) errors in metres of a landing spot (see module docstring)."""
    landing = np.asarray(landing_xy_m, dtype=float)
    target = np.asarray(target_xy_m, dtype=float)
    u = target - np.asarray(origin_xy_m, dtype=float)
    n = np.linalg.norm(u)
    if n <= 0:
        raise ValueError("the target must not coincide with the throw origin")
    u = u / n
    left = np.array([-u[1], u[0]])
    d = landing - target
    return float(d @ u), float(d @ left)


def exact_reward(downrange_m: float, lateral_m: float) -> float:
    """``R = exp(-sqrt(d^2 + l^2) / EXACT_SCALE_M)`` in (0, 1]."""
    return float(np.exp(-np.hypot(downrange_m, lateral_m) / EXACT_SCALE_M))


def grade(downrange_m: float, lateral_m: float, hit: bool) -> int:
    """The unsigned grade G in {0..4} (see module docstring)."""
    if hit:
        return MAX_GRADE
    e = float(np.hypot(downrange_m, lateral_m))
    for g, bound in zip((3, 2, 1), GRADE_BOUNDS_M):
        if e < bound:
            return g
    return 0


def unsigned_reward(downrange_m: float, lateral_m: float, hit: bool) -> float:
    """``R = G / 4``."""
    return grade(downrange_m, lateral_m, hit) / MAX_GRADE


@dataclass(frozen=True)
class SignedGrade:
    """A user-like signed judgement of one throw.

    Attributes
    ----------
    grade : int
        0..4 as :func:`grade`.
    downrange_direction : int
        -1 too short, +1 too long, 0 within the basket radius downrange.
    lateral_direction : int
        -1 right of the target, +1 left, 0 within the basket radius sideways.
    """

    grade: int
    downrange_direction: int
    lateral_direction: int

    @property
    def power_reward(self) -> float:
        """The non-negative reward PoWER uses: ``G / 4``."""
        return self.grade / MAX_GRADE


def signed_grade(downrange_m: float, lateral_m: float, hit: bool, basket_radius_m: float) -> SignedGrade:
    """Grade plus the direction of the miss (dead band: the basket radius)."""

    def sign(v: float) -> int:
        return 0 if abs(v) < basket_radius_m else int(np.sign(v))

    return SignedGrade(grade(downrange_m, lateral_m, hit), sign(downrange_m), sign(lateral_m))


def reward_for(system: str, downrange_m: float, lateral_m: float, hit: bool, basket_radius_m: float) -> float:
    """The reward of ``system`` for the given errors (what ``ThrowingTask.execute`` reports)."""
    check_reward_system(system)
    if system == "exact":
        return exact_reward(downrange_m, lateral_m)
    if system == "unsigned":
        return unsigned_reward(downrange_m, lateral_m, hit)
    return signed_grade(downrange_m, lateral_m, hit, basket_radius_m).power_reward


def grade_interval_m(g: int) -> tuple[float, float]:
    """Range of the landing error ``e`` (metres) a grade stands for; (0, inf) bounds the extremes."""
    if g == MAX_GRADE:
        return 0.0, GRADE_BOUNDS_M[0]
    if g == 0:
        return GRADE_BOUNDS_M[-1], np.inf
    bounds = (0.0,) + GRADE_BOUNDS_M
    i = MAX_GRADE - 1 - g  # grade 3 -> [0, 0.2), 2 -> [0.2, 0.3), 1 -> [0.3, 0.45)
    return bounds[i], bounds[i + 1]


def signed_error_estimate(sg: SignedGrade, far_error_m: float = FAR_ERROR_M) -> np.ndarray:
    """The learner's estimate of the (downrange, lateral) error in metres from a signed grade.

    The magnitude is the middle of the grade's interval (``far_error_m`` for
    grade 0, which has no upper bound; 0 for a hit), split over the axes whose
    direction is non-zero.
    """
    if sg.grade == MAX_GRADE:
        return np.zeros(2)
    lo, hi = grade_interval_m(sg.grade)
    magnitude = far_error_m if not np.isfinite(hi) else 0.5 * (lo + hi)
    direction = np.array([sg.downrange_direction, sg.lateral_direction], dtype=float)
    n = np.linalg.norm(direction)
    if n == 0:
        return np.zeros(2)
    return magnitude * direction / n


def bracketing_proposal(thetas, signed_grades, far_error_m: float = FAR_ERROR_M) -> np.ndarray | None:
    """Next parameter vector between the best too-short and the best too-long rollout.

    Among the rollouts judged too short and those judged too long (downrange
    direction -1 and +1), take the best-graded of each (the later one on a
    tie), estimate their downrange errors ``d_s < 0 < d_l`` with
    :func:`signed_error_estimate`, and return the regula-falsi point

        theta* = theta_s + (theta_l - theta_s) * |d_s| / (|d_s| + d_l)

    which lands on the target if the landing distance is locally linear in
    theta. Returns None until both an under- and an over-shoot were seen. A
    learner can use theta* as its next mean or as the centre of its
    exploration (e.g. PoWER's ask around it).

    Parameters
    ----------
    thetas : array (n, d)
        Parameters of past rollouts.
    signed_grades : sequence of SignedGrade, length n
    """
    thetas = np.asarray(thetas, dtype=float)
    if thetas.ndim != 2 or thetas.shape[0] != len(signed_grades):
        raise ValueError(f"thetas must be (n, d) with one row per signed grade, got {thetas.shape} "
                         f"and {len(signed_grades)} grades")
    best = {-1: None, 1: None}
    for i, sg in enumerate(signed_grades):
        side = sg.downrange_direction
        if side in best and (best[side] is None or sg.grade >= signed_grades[best[side]].grade):
            best[side] = i
    if best[-1] is None or best[1] is None:
        return None
    i_s, i_l = best[-1], best[1]
    d_s = abs(signed_error_estimate(signed_grades[i_s], far_error_m)[0])
    d_l = abs(signed_error_estimate(signed_grades[i_l], far_error_m)[0])
    frac = 0.5 if d_s + d_l == 0 else d_s / (d_s + d_l)
    return thetas[i_s] + (thetas[i_l] - thetas[i_s]) * frac
