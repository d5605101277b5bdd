"""Reinforcement learning in the structured space of the structured-exploration paper (section III-B, steps 1-5).

Given a target query ``q`` and the generalization function ``G`` of eq. 1,
the search looks for a DMP that solves the task at ``q``:

1. ``M_0 = G(q)``; execute it; its reward initializes PoWER, its weights PI^2.
2. Stop if ``R >= threshold`` or the execution budget is spent (or, with
   ``stop_without_reward``, when no execution has scored above 0).
3. ``K`` times: ``q'_k = q* + noise`` (PoWER sample, normalized query units),
   ``M_k = G(q'_k)`` plus exploration offsets on ``g`` and ``tau`` (PoWER) and
   on ``w`` (PI^2); execute; record ``R_k`` and the immediate costs.
4. PoWER updates ``(q*, dg, dtau)`` from the terminal rewards; PI^2 updates the
   weight offset ``dw`` from the costs of eq. 6 plus the terminal cost
   ``terminal_weight * (1 - R_k)`` at the last time step.
5. Execute ``G(q*)`` with the learned offsets; continue with step 2.

Acceptance follows the paper's order by default (``acceptance="paper"``):
only the executions of steps 1 and 5 are checked, so what is accepted is the
updated movement that step 5 executed. ``acceptance="any-rollout"`` also
accepts the best exploratory rollout of step 3 when it reaches the
threshold (fewer executions, but the accepted movement is a random
perturbation, not the search's estimate).

An accepted movement must also be similar to the database, as the paper
asks of new movements: its mean squared jerk (:func:`mean_squared_jerk`) is
at most ``jerk_tolerance`` times the largest of the generalizer's example
movements, and its RMS joint distance to ``G(q)`` (the distance term of
eq. 6) at most ``max_reference_rms_rad``. A movement that reaches the
threshold but fails either check is not accepted and the search goes on.

The search variables are offsets relative to the manifold of ``G``:
``M = G(q*) + [dw, dtau, dg]``, so that (as the paper intends) most of the
exploration happens in the low-dimensional query space, and every sample is
centred on the current estimate. The start ``y0`` of every rollout is
``G``'s start at the *target* query: exploring the query does not move the
robot's initial posture.

Immediate cost (structured-exploration paper eq. 6), on the normalized time grid
``s_j = j / (T - 1)`` (equal phase ``x = exp(-alpha_x s)`` for every rollout,
``t_j = s_j tau``)::

    r(s_j) = (kappa ||y(s_j) - y~(s_j)||^2 + yd(s_j)^T Gamma yd(s_j)) * dt,   dt = tau~ / (T - 1)

with ``y~`` the rollout of ``G(q)`` at the target query and ``y``, ``yd`` the
commanded (DMP) trajectory of the rollout: eq. 6 is about the shape of the
movement, and the command does not depend on how well a controller tracks it.
Multiplying by ``dt`` (the reference's, the same for every rollout) makes the
sum an integral that does not change with ``T``.

Every execution of the task is counted (step 1, the ``K`` rollouts of each
epoch and the evaluation of step 5). Rollout seeds come from
``rollout_seed(seed, epoch, index)`` (step 1 is epoch 0, index 0; the
evaluation of epoch ``e`` has index ``K``), the exploration noise from
``SeedSequence(seed)``; so a search is reproducible whatever the backend.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from kinpractice.learn.backends import BACKENDS, make_backend, rollout_seed
from kinpractice.learn.pi2 import PI2, phase_basis
from kinpractice.learn.power import PoWER
from kinpractice.learn.reward_model import evaluation_query
from kinpractice.primitives import DMP

__all__ = ["ACCEPTANCE_MODES", "EVALUATION_MODES", "PRACTICE_ORDERS", "SEARCH_VARIANTS", "StructuredSearchConfig", "SearchResult", "mean_squared_jerk", "structured_search",
           "trajectory_costs"]

#: How a search may accept a movement (see the module docstring).
ACCEPTANCE_MODES = ("paper", "any-rollout")
#: Which query step 5 evaluates (``StructuredSearchConfig.evaluation``).
EVALUATION_MODES = ("power-mean", "reward-model")
#: In which order an expansion practises its design points (``StructuredSearchConfig.order``).
PRACTICE_ORDERS = ("sequence", "certain-first")


@dataclass
class StructuredSearchConfig:
    """Hyperparameters of the structured search.

    Attributes
    ----------
    threshold : float
        Accept a movement whose terminal reward ``R >= threshold``.
    max_executions : int
        Budget of task executions (every execution counts).
    n_rollouts : int
        ``K``, exploratory rollouts per epoch (>= 2; PI^2 compares rollouts).
    query_noise : float or sequence
        Std of the query exploration, in normalized query units (fraction of
        each dimension's range in the task's query space).
    goal_noise : float or sequence
        Std of the goal offset ``dg``, units of the DMP's ``y`` (radians).
    duration_noise : float
        Std of the duration offset ``dtau``, seconds.
    weight_noise : float
        Std of the PI^2 weight exploration, as a fraction of each DoF's RMS
        weight in ``G(q)`` (weights have the units of the forcing term, which
        vary from DoF to DoF). "Small", as the paper says: most of the
        exploration is in query space.
    n_best : int
        Rollouts kept for PoWER's importance sampling (10 as in Kober's
        sample code). On the synthetic reaching task of the tests (GPR from 9
        demonstrations, 15 searches) 5 needed 13.1 executions on average, 10
        needed 14.0: the choice matters little.
    power_decay, pi2_decay : float
        Factors applied to the exploration after every PoWER tell / PI^2 update.
    pi2_h : float
        ``h`` of PI^2's exponentiated cost (10 in Theodorou et al.).
    kappa : float
        Weight of the distance to the reference in eq. 6, 1/(rad^2 s).
    gamma : float or sequence
        Diagonal of the regularization matrix ``Gamma`` of eq. 6, s/rad^2.
    terminal_weight : float
        Weight of the terminal cost ``1 - R`` in PI^2's last time step.
    n_steps : int
        ``T``, time steps of PI^2's normalized time grid.
    min_duration : float
        Lower bound on ``tau`` of any rollout, seconds.
    weight_noise_correlation : float
        Correlation length of the weight exploration across neighbouring
        basis functions, in basis functions (0: independent). Independent
        offsets of neighbouring weights put bumps between the basis centres
        (on the synthetic reaching task: 4-5 times the demonstrations'
        squared jerk after one search); offsets correlated over ~2 basis
        functions (Gaussian correlation) perturb the movement's shape
        smoothly, and PI^2's update, a weighted average of the noise, stays
        smooth too. Each offset keeps its standard deviation.
    taper_start : bool
        Scale the weight noise down on the basis functions active at the
        movement's start (none on the first), so exploration adds no step to
        the commanded acceleration when the robot starts from rest.
    acceptance : {"paper", "any-rollout"}
        "paper": only the executions of steps 1 and 5 can be accepted (the
        paper's order: the updated movement is executed, and that is what is
        accepted). "any-rollout": also the best exploratory rollout of
        step 3 that reached the threshold, ending the search before step 5.
        On the synthetic reaching task (GPR, 15 searches) "any-rollout"
        needed 13 executions on average, "paper" 20.
    jerk_tolerance : float or None
        An accepted movement's mean squared jerk may be at most this times
        the largest of the generalizer's examples (None: not checked).
    max_reference_rms_rad : float or None
        An accepted movement's RMS joint distance to ``G(q)`` on the
        normalized time grid, radians, may be at most this (None: not checked).
    power_h : float or None
        Sharpness of PoWER's exponentiated importance weights
        (:class:`~kinpractice.learn.power.PoWER` ``h``); None: the rewards
        themselves. Kept rollouts whose rewards all lie within a few
        hundredths of each other (0.6-0.97 after one epoch of a pour) weigh
        almost alike with raw rewards, so the step-5 movement lands near
        their centroid, which is about ``G(q)`` again, while one of the
        explored movements already reached the threshold.
    uncertainty_scaled : bool
        Scale all exploration (query, goal, duration and weights) by the
        generalizer's relative predictive standard deviation at the target
        over its mean over the query space (64 fixed Sobol points), clipped
        to ``[uncertainty_floor, uncertainty_cap]``: where the examples
        determine ``G`` better than on average, ``G(q)`` is closer to a
        solution and a smaller step finds it; the ``*_noise`` values are the
        exploration at a query of typical uncertainty. The ratio, not the
        std itself, because the std's level depends on the fitted length
        scales (on the synthetic reaching task 0.04-0.13 everywhere between
        the demonstrations, on pouring 0.1-0.6). A generalizer without a
        predictive distribution (LWR) explores with the full noise.
    uncertainty_floor, uncertainty_cap : float
        Bounds of that scale and of ``exploration_residual``'s (an std ~0 at
        an example's query would stop exploration altogether).
    exploration_residual : float or None
        Scale each epoch's exploration (query, goal, duration and weights) by
        ``(1 - R_e) / exploration_residual``, clipped to ``[uncertainty_floor,
        uncertainty_cap]``, where ``R_e`` is the reward of the latest
        evaluation (step 1 or 5), the execution of the mean the epoch explores
        around (None: constant exploration). ``1 - R`` measures how far that
        movement is from solving the task, and the idea is a step as large as
        the remaining error: the ``*_noise`` values are the exploration for a
        movement at ``1 - R = exploration_residual``, and once an update has
        brought the mean close, the next rollouts stay close instead of
        scattering as far as the first epoch's did. Measured on pouring
        (whole expansions of tuning seeds 102 and 103,
        ``benchmarks/tune_pouring_expansion.py``) it did not help: 0.1 gave
        8.08 / 9.12 executions per accepted movement, 0.2 8.71 / 10.58,
        constant exploration 8.67 / 9.12; there the trial-to-trial noise of
        the reward, not the step size, limits the search. Again at R >= 0.90
        with GPR's floor 0.01 and 2 rollouts near the threshold, the scale
        capped at 1 (``uncertainty_cap = 1``: only smaller steps), tuning seeds
        100-107: 0.2 gave 4.42 / 6.41 / 5.29 / 3.96 / 4.00 / 3.54 / 5.96 / 4.83
        (mean 4.80, 2 design points rejected on seed 101) against 3.50 / 4.25 /
        4.25 / 4.38 / 5.04 / 4.88 / 6.88 / 4.79 (4.74) without; 0.3 on seeds
        104-107 4.92 / 5.08 / 7.04 / 5.50.
    n_rollouts_close : int or None
        ``K`` of an epoch whose mean is already close to the threshold: when the
        latest evaluation (step 1 or 5) scored ``R >= threshold - close_margin``,
        the epoch explores with this many rollouts instead of ``n_rollouts``
        (None: always ``n_rollouts``). Close to the threshold, whether the next
        evaluation passes depends on one noisy trial more than on how far the
        epoch moved the mean, and the rollouts that move it cost as much as the
        evaluation that can accept it. Measured on pouring (whole expansions of
        tuning seeds 100-103, ``benchmarks/tune_pouring_expansion.py``) at
        R >= 0.95 it did not help: 2 rollouts within 0.05 of the threshold gave
        4.96 / 8.79 / 8.17 / 9.26 executions per accepted movement, within 0.10
        5.96 / 12.30 / 11.52 / 8.50, always 4 5.58 / 12.62 / 7.67 / 7.46. At
        R >= 0.90 with the GPR's noise floor at 0.01, 2 within 0.05 gave
        3.50 / 4.25 / 4.25 / 4.38 against 3.29 / 4.54 / 3.71 / 5.79 (pouring's
        default since).
    close_margin : float
        How far below the threshold an evaluation counts as close (reward units).
    reading_limits : dict of str to float, or None
        Upper bounds on an accepted execution's sensor readings
        (``Outcome.measurements``), e.g. ``{"spill_l": 0.005}``: a movement that
        reaches the threshold but reads more than a bound is not accepted and
        the search goes on. The reward weighs its parts together (pouring's
        eq. 7 takes 0.02 l of spill as it takes 0.02 l of fill error); a limit
        asks for one part on its own. Readings only: the simulator's ground
        truth (keys ending in ``_true``) is not the learner's to see.
    evaluation : {"power-mean", "reward-model"}
        The query of the movement step 5 evaluates: "power-mean", PoWER's mean
        (the paper); "reward-model", the query within ``model_radius``
        exploration stds of PoWER's mean where a Gaussian-process model of the
        search's rewards so far over the explored query predicts the highest reward
        (:func:`~kinpractice.learn.reward_model.evaluation_query`). The goal and
        duration offsets and the weights stay PoWER's and PI^2's either way, and
        the evaluation is told to PoWER like any execution. On pouring it did
        not help (tuning seed 102: 11.38 executions per accepted movement against
        7.67). In the searches of tuning seed 101, explored pours that miss the
        glass (R = 0) lie 1.5-2.5 cm from pours that score 0.9 and more.
    reward_noise : float
        With "reward-model": the std of one execution's reward from trial to
        trial that the model assumes (reward units).
    model_radius : float
        With "reward-model": half-width of the region searched around PoWER's
        mean, in exploration stds per query dimension.
    order : {"sequence", "certain-first"}
        In which order :func:`~kinpractice.learn.expansion.expand_database`
        practises the design points (the set stays the uniform design):
        "sequence" the design's own order; "certain-first" always the
        unfinished point where the generalizer's relative predictive std is
        smallest (LWR: nearest to a query in the database), so each search
        starts where ``G`` is best determined and the database grows
        outwards from what it knows.
    power_memory : int or None
        PoWER keeps its ``n_best`` among only the last this many executions of
        the search (:class:`~kinpractice.learn.power.PoWER` ``memory``; None:
        among all of them). A trial's reward varies from trial to trial, and
        the kept executions that score highest early on may be lucky draws:
        with exponentiated weights the mean sits on them, and no later
        execution near them scores higher, so the search explores around the
        same point epoch after epoch. Measured on pouring (whole expansions of
        the tuning seeds 100-107, 24 new movements, R >= 0.90, GPR's floor 0.01,
        ``benchmarks/tune_pouring_expansion.py``) it did not save executions:
        executions per accepted movement with 6: 3.46 / 3.96 / 5.67 / 4.92 / 3.42 /
        3.42 / 4.88 / 8.25 (mean 4.74), 12: 3.50 / 4.25 / 4.62 / 4.38 / 5.33 / 5.58
        / 5.71 / 5.50 (4.86), all kept: 3.50 / 4.25 / 4.25 / 4.38 / 5.04 / 4.88 /
        6.88 / 4.79 (4.74). With 6, GPR's spill after expansion stayed at most
        0.0013 l on every tuning seed (all kept: 0.011 l on two), and pouring
        takes 6 (``PouringSpec.search_config``).
    stop_without_reward : int or None
        Give up after this many epochs if no execution so far has scored above
        0 (None: spend the whole budget). With every reward 0, PoWER's
        importance weights are all 0 and its mean stays at the start, so every
        further epoch draws from the same distribution that has failed so far.
    """

    threshold: float = 0.9
    max_executions: int = 40
    n_rollouts: int = 4
    query_noise: Any = 0.05
    goal_noise: Any = 0.01
    duration_noise: float = 0.02
    weight_noise: float = 0.02
    n_best: int = 10
    power_decay: float = 1.0
    pi2_decay: float = 1.0
    pi2_h: float = 10.0
    kappa: float = 1.0
    gamma: Any = 1e-3
    terminal_weight: float = 1.0
    n_steps: int = 50
    min_duration: float = 0.05
    weight_noise_correlation: float = 2.0
    taper_start: bool = True
    acceptance: str = "paper"
    jerk_tolerance: float | None = 1.0
    max_reference_rms_rad: float | None = 0.25
    power_h: float | None = None
    uncertainty_scaled: bool = False
    uncertainty_floor: float = 0.25
    uncertainty_cap: float = 2.0
    exploration_residual: float | None = None
    n_rollouts_close: int | None = None
    close_margin: float = 0.05
    reading_limits: dict | None = None
    evaluation: str = "power-mean"
    reward_noise: float = 0.02
    model_radius: float = 2.0
    order: str = "sequence"
    power_memory: int | None = None
    stop_without_reward: int | None = None

    def validate(self) -> None:
        if not (0.0 < self.threshold <= 1.0):
            raise ValueError(f"threshold must be in (0, 1] (rewards are in [0, 1]), got {self.threshold!r}")
        if int(self.max_executions) != self.max_executions or self.max_executions < 1:
            raise ValueError(f"max_executions must be a positive integer, got {self.max_executions!r}")
        if int(self.n_rollouts) != self.n_rollouts or self.n_rollouts < 2:
            raise ValueError(f"n_rollouts must be an integer >= 2 (PI^2 compares rollouts), got {self.n_rollouts!r}")
        if int(self.n_steps) != self.n_steps or self.n_steps < 2:
            raise ValueError(f"n_steps must be an integer >= 2, got {self.n_steps!r}")
        for name in ("duration_noise", "weight_noise", "kappa", "terminal_weight", "weight_noise_correlation"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("query_noise", "goal_noise", "gamma"):
            v = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)!r}")
        if not (self.min_duration > 0):
            raise ValueError(f"min_duration must be positive seconds, got {self.min_duration!r}")
        if self.acceptance not in ACCEPTANCE_MODES:
            raise ValueError(f"acceptance must be one of {ACCEPTANCE_MODES}, got {self.acceptance!r}")
        if self.power_h is not None and not (np.isfinite(self.power_h) and self.power_h > 0):
            raise ValueError(f"power_h must be None or a positive number, got {self.power_h!r}")
        if not (np.isfinite(self.uncertainty_floor) and 0.0 < self.uncertainty_floor <= 1.0):
            raise ValueError(f"uncertainty_floor must be in (0, 1], got {self.uncertainty_floor!r}")
        if not (np.isfinite(self.uncertainty_cap) and self.uncertainty_cap >= 1.0):
            raise ValueError(f"uncertainty_cap must be a finite number >= 1, got {self.uncertainty_cap!r}")
        v = self.exploration_residual
        if v is not None and not (np.isfinite(v) and 0.0 < v <= 1.0):
            raise ValueError(f"exploration_residual must be None or in (0, 1] (a reward gap 1 - R), got {v!r}")
        v = self.n_rollouts_close
        if v is not None and (int(v) != v or v < 2):
            raise ValueError(f"n_rollouts_close must be None or an integer >= 2 (PI^2 compares rollouts), got {v!r}")
        if not (np.isfinite(self.close_margin) and 0.0 <= self.close_margin <= 1.0):
            raise ValueError(f"close_margin must be in [0, 1] (a reward difference), got {self.close_margin!r}")
        if self.reading_limits is not None:
            if not isinstance(self.reading_limits, dict):
                raise ValueError(f"reading_limits must be None or a dict of reading name to bound, got {self.reading_limits!r}")
            for name, bound in self.reading_limits.items():
                if not isinstance(name, str) or name.endswith("_true"):
                    raise ValueError(f"reading_limits must name sensor readings, not the simulator's truth, got {name!r}")
                if not (isinstance(bound, (int, float)) and np.isfinite(bound)):
                    raise ValueError(f"reading_limits[{name!r}] must be a finite number, got {bound!r}")
        if self.evaluation not in EVALUATION_MODES:
            raise ValueError(f"evaluation must be one of {EVALUATION_MODES}, got {self.evaluation!r}")
        for name in ("reward_noise", "model_radius"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        v = self.power_memory
        if v is not None and (int(v) != v or v < 1):
            raise ValueError(f"power_memory must be None or a positive integer (executions), got {v!r}")
        if self.order not in PRACTICE_ORDERS:
            raise ValueError(f"order must be one of {PRACTICE_ORDERS}, got {self.order!r}")
        v = self.stop_without_reward
        if v is not None and (int(v) != v or v < 1):
            raise ValueError(f"stop_without_reward must be None or a positive number of epochs, got {v!r}")
        for name in ("jerk_tolerance", "max_reference_rms_rad"):
            v = getattr(self, name)
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be None or a positive number, got {v!r}")


_DEFAULTS = StructuredSearchConfig()
#: Named settings of what the search takes from the structure (``kinpractice practice|reproduce --search``):
#: "plain" is the search as the paper writes it, every exploration and weighting setting at the
#: library's defaults (K in every epoch, the query, goal, duration and weight exploration, raw rewards as
#: PoWER's weights over its 10 best rollouts, the design's order); "informed" uses exponentiated PoWER weights and the generalizer's
#: predictive std to order the practice (certain-first), and a task's own step sizes stay as its
#: ``search_config`` sets them (the exploration scaling by the predictive std,
#: ``uncertainty_scaled``, is left out: on the synthetic reaching task it changed nothing
#: measurable, 27.5 vs 25.9 executions at 16 queries).
SEARCH_VARIANTS = {
    "plain": {"power_h": None, "uncertainty_scaled": False, "order": "sequence",
              **{name: getattr(_DEFAULTS, name) for name in
                 ("n_rollouts", "n_rollouts_close", "close_margin", "n_best", "power_memory", "query_noise",
                  "goal_noise", "duration_noise", "weight_noise")}},
    "informed": {"power_h": 10.0, "order": "certain-first"},
}


@dataclass
class SearchResult:
    """What a structured search found.

    Attributes
    ----------
    accepted : bool
        ``reward >= threshold`` was reached within the budget.
    movement : DMP
        The accepted movement, or the best one executed when not accepted.
    reward : float
        Terminal reward of ``movement``.
    outcome : Outcome
        The execution of ``movement``.
    executions : int
        Task executions used (every one counted).
    rewards : list of float
        Terminal reward of every execution, in order.
    evaluation_rewards : list of float
        Rewards of step 1 and of every step-5 evaluation.
    query : ndarray (m,)
        The target query (task units).
    query_found : ndarray (m,)
        PoWER's estimate ``q*`` of the query whose generalization (plus the
        learned offsets) solves the task at ``query`` (task units).
    epochs : int
        Learning epochs run (steps 3-5).
    seed : int
        The run seed.
    rollout_seed : int
        Seed of the execution that gave ``outcome``.
    acceptance : str
        The acceptance mode the search ran with.
    jerk : float
        Squared jerk of ``movement`` on normalized time (rad^2, :func:`mean_squared_jerk`).
    jerk_limit : float
        The largest mean squared jerk it could be accepted with (inf when not checked).
    reference_rms_rad : float
        RMS joint distance of ``movement`` to ``G(query)``, radians.
    shape_rejections : int
        Executions that reached the threshold but were not accepted because
        the movement was not similar to the database (jerk or distance).
    limit_rejections : int
        Executions that reached the threshold but read more than a bound of
        ``reading_limits``.
    exploration_scale : float
        Factor the configured exploration was multiplied by (1 unless
        ``uncertainty_scaled``).
    residual_scales : list of float
        The factor ``exploration_residual`` applied in each epoch, on top of
        ``exploration_scale`` (empty when it is None).
    """

    accepted: bool
    movement: Any
    reward: float
    outcome: Any
    executions: int
    rewards: list = field(default_factory=list)
    evaluation_rewards: list = field(default_factory=list)
    query: np.ndarray | None = None
    query_found: np.ndarray | None = None
    epochs: int = 0
    seed: int = 0
    rollout_seed: int = 0
    acceptance: str = "paper"
    jerk: float = float("nan")
    jerk_limit: float = float("inf")
    reference_rms_rad: float = float("nan")
    shape_rejections: int = 0
    limit_rejections: int = 0
    exploration_scale: float = 1.0
    residual_scales: list = field(default_factory=list)


#: Fraction of a movement's normalized time left out at its start by :func:`mean_squared_jerk`.
JERK_SKIP_START = 0.05


def mean_squared_jerk(dmp, dt: float = 0.005, skip_start: float = JERK_SKIP_START) -> float:
    """Mean squared jerk of a DMP's trajectory on its normalized time ``s = t / tau``, rad^2.

    ``1 / (1 - s0) * integral over s in [s0, 1] of ||d^3 y / ds^3||^2 ds``
    (``d^3 y / ds^3 = tau^3 d^3 y / dt^3``): the duration is normalized away,
    so a movement that is only faster or slower scores the same, and what is
    left measures the shape. The jerk is taken by central differences of the
    rollout's accelerations at step ``dt`` seconds. The first ``skip_start``
    of the movement is left out: a DMP starts with a step in its commanded
    acceleration (``f(0) + alpha (beta (g - y0))``) whose transient makes up
    ~98 % of the whole integral for a fitted demonstration, and would hide
    the kinks and bumps between the basis centres that exploring the
    weights leaves in a movement.
    """
    if not (dt > 0):
        raise ValueError(f"dt must be positive seconds, got {dt!r}")
    if not (0.0 <= skip_start < 1.0):
        raise ValueError(f"skip_start must be a fraction in [0, 1), got {skip_start!r}")
    traj = dmp.rollout(dt, dmp.tau)
    if len(traj.t) < 3:
        raise ValueError(f"a movement of {dmp.tau} s gives fewer than 3 samples at dt = {dt} s")
    jerk = np.gradient(np.asarray(traj.ydd, dtype=float), dt, axis=0)
    keep = np.asarray(traj.t) >= skip_start * float(dmp.tau)
    return float(np.mean(np.sum(jerk[keep] ** 2, axis=1)) * float(dmp.tau) ** 6)


def trajectory_costs(y, yd, y_ref, dt, kappa: float, gamma) -> np.ndarray:
    """Immediate cost of the structured-exploration paper eq. 6 per time step, times ``dt``.

    Parameters
    ----------
    y, yd : array_like, shape (K, T, dof) or (T, dof)
        Positions (rad) and velocities (rad/s) of the rollouts on the normalized time grid.
    y_ref : array_like, shape (T, dof)
        Reference positions ``y~`` on the same grid.
    dt : float or array_like, shape (K,)
        Time step of each rollout, seconds (``tau / (T - 1)``).
    kappa : float
        Weight of ``||y - y~||^2``.
    gamma : float or array_like, shape (dof,) or (dof, dof)
        Regularization matrix ``Gamma`` (a scalar or diagonal means ``Gamma = diag``).

    Returns
    -------
    ndarray, shape (K, T) (or (T,))
        ``(kappa ||y - y~||^2 + yd^T Gamma yd) * dt``.
    """
    y = np.asarray(y, dtype=float)
    yd = np.asarray(yd, dtype=float)
    single = y.ndim == 2
    y, yd = np.atleast_3d(y[None] if single else y), np.atleast_3d(yd[None] if single else yd)
    ref = np.asarray(y_ref, dtype=float)
    if y.shape != yd.shape or ref.shape != y.shape[1:]:
        raise ValueError(f"y {y.shape}, yd {yd.shape} and y_ref {ref.shape} must agree as (K, T, dof) and (T, dof)")
    dof = y.shape[2]
    g = np.asarray(gamma, dtype=float)
    if g.ndim == 0:
        g = np.eye(dof) * g
    elif g.ndim == 1:
        g = np.diag(g)
    if g.shape != (dof, dof):
        raise ValueError(f"gamma must be a scalar, ({dof},) or ({dof}, {dof}), got {np.shape(gamma)}")
    dist = np.sum((y - ref[None]) ** 2, axis=-1)
    reg = np.einsum("ktd,de,kte->kt", yd, g, yd)
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (y.shape[0],))
    cost = (float(kappa) * dist + reg) * dt[:, None]
    return cost[0] if single else cost


_GRID_SUBSTEPS = 8


def _grid_rollout(dmp, n_steps: int):
    """Positions and velocities of ``dmp`` at ``t_j = j tau / (T - 1)``, j = 0..T-1.

    Integrated ``_GRID_SUBSTEPS`` times finer than the grid and subsampled: on
    the coarse grid alone (tau/49 for T = 50) the integrator's error reaches
    ~0.3 % of the joint range, comparable to the differences PI^2 ranks.
    """
    dt = dmp.tau / (n_steps - 1)
    traj = dmp.rollout(dt / _GRID_SUBSTEPS, dmp.tau)
    y, yd = traj.y[::_GRID_SUBSTEPS], traj.yd[::_GRID_SUBSTEPS]
    if len(y) < n_steps:
        raise ValueError(f"rollout gave {len(y)} grid samples, expected {n_steps} on [0, tau]")
    return y[:n_steps], yd[:n_steps], dt


class _Layout:
    """Split and join the DMP vector ``[w (DoF-major, N*dof), tau, g (dof)]`` (``DMP.vector_layout``)."""

    def __init__(self, n_basis: int, dof: int) -> None:
        self.n_basis, self.dof = n_basis, dof
        self.slices = DMP.vector_layout(n_basis, dof)

    def split(self, p: np.ndarray):
        s = self.slices
        w = p[..., s["weights"]].reshape(p.shape[:-1] + (self.dof, self.n_basis))
        return w, p[..., s["tau"].start], p[..., s["goal"]]

    def join(self, w: np.ndarray, tau, g: np.ndarray) -> np.ndarray:
        return np.concatenate([np.reshape(w, self.n_basis * self.dof), [float(tau)], np.reshape(g, self.dof)])


def _noise_correlation_factor(n_basis: int, length: float) -> np.ndarray:
    """``L`` with ``L L^T = C``, ``C_ij = exp(-(i - j)^2 / (2 length^2))`` (unit diagonal), shape (N, N)."""
    if length == 0:
        return np.eye(n_basis)
    i = np.arange(n_basis)
    corr = np.exp(-0.5 * ((i[:, None] - i[None, :]) / float(length)) ** 2)
    # A Gaussian correlation matrix is positive definite but badly conditioned: a small jitter
    # (then renormalized to unit variance) keeps the Cholesky factor real.
    corr = corr + 1e-9 * np.eye(n_basis)
    chol = np.linalg.cholesky(corr)
    return chol / np.linalg.norm(chol, axis=1, keepdims=True)


def _uncertainty_probe(m: int) -> np.ndarray:
    """64 fixed points spread over the unit query cube (scrambled Sobol, seed 0) where the typical predictive std is taken."""
    from scipy.stats import qmc

    return qmc.Sobol(d=m, scramble=True, seed=0).random_base2(6)


def _per_dim(value, n: int, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        return np.full(n, float(v))
    if v.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have {n} values, got shape {v.shape}")
    return v.copy()


def structured_search(
    task,
    generalizer,
    query,
    *,
    config: StructuredSearchConfig | None = None,
    seed: int = 0,
    backend: Any = "process",
    callback: Callable[[dict], None] | None = None,
) -> SearchResult:
    """Find a movement that solves ``task`` at ``query`` by the structured search of the structured-exploration paper.

    Parameters
    ----------
    task : Task
        The task (``query_space``, ``execute(movement, query, seed) -> Outcome``).
    generalizer : Generalizer
        A fitted generalization function ``G`` (GPR or LWR).
    query : array_like, shape (m,)
        Target query in the task's units.
    config : StructuredSearchConfig, optional
        Hyperparameters (defaults when None).
    seed : int
        Run seed (rollout seeds and exploration noise derive from it).
    backend : str or backend object, default 'process'
        Where rollouts run: 'process' (local pool, one worker per CPU),
        'serial', 'ray', or an object with ``map_execute`` (reuse one across
        searches: starting a pool costs about a second). A backend created
        from a name is closed at the end.
    callback : callable, optional
        Called after every epoch with a dict ``{"epoch", "executions", "reward",
        "best_reward"}``.

    Returns
    -------
    SearchResult
    """
    cfg = config or StructuredSearchConfig()
    cfg.validate()
    space = task.query_space
    q_target = space.validate(query)
    own_backend = isinstance(backend, str)
    runner = make_backend(backend) if own_backend else backend
    if not hasattr(runner, "map_execute"):
        raise ValueError(f"backend must be a name ({', '.join(BACKENDS)}) or an object with map_execute, got {backend!r}")
    try:
        return _search(task, generalizer, q_target, cfg, int(seed), runner, callback)
    finally:
        if own_backend:
            runner.close()


def _search(task, gen, q_target, cfg, seed, runner, callback) -> SearchResult:
    space = task.query_space
    m = space.dim
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    layout = _Layout(gen.n_basis_, gen.dof_)
    dof = gen.dof_
    u_target = space.normalize(q_target)

    params0, start = gen.predict_parameters(q_target)
    w0 = layout.split(params0)[0]
    dmp0 = gen.to_dmp(params0, start)
    y_ref, _, dt_ref = _grid_rollout(dmp0, cfg.n_steps)

    scale = 1.0
    if cfg.uncertainty_scaled:
        rel = gen.relative_std(q_target)
        if rel is not None:
            typical = float(np.mean(gen.relative_std(space.denormalize(_uncertainty_probe(m)))))
            scale = float(np.clip(float(rel) / max(typical, 1e-12), cfg.uncertainty_floor, cfg.uncertainty_cap))

    rewards: list[float] = []
    executed_u: list[np.ndarray] = []
    evaluations: list[float] = []
    best: dict[str, Any] = {}
    shape_rejections = [0]
    limit_rejections = [0]
    residual_scales: list[float] = []
    if cfg.jerk_tolerance is None:
        jerk_limit = float("inf")
    else:
        # The generalizer's examples are the database: demonstrations and movements accepted before.
        jerk_limit = cfg.jerk_tolerance * max(
            mean_squared_jerk(gen.to_dmp(p, y0)) for p, y0 in zip(gen.parameters_, gen.starts_))

    def shape(movement, y_grid=None) -> tuple[float, float]:
        """(mean squared jerk, RMS joint distance to G(q) in radians) of a movement."""
        if y_grid is None:
            y_grid = _grid_rollout(movement, cfg.n_steps)[0]
        rms = float(np.sqrt(np.mean(np.sum((np.asarray(y_grid) - y_ref) ** 2, axis=1))))
        return mean_squared_jerk(movement), rms

    def within_limits(outcome) -> bool:
        for name, bound in (cfg.reading_limits or {}).items():
            if name not in outcome.measurements:
                raise ValueError(f"reading_limits names {name!r}, which task {task.name!r} does not read "
                                 f"(it reads: {', '.join(sorted(outcome.measurements)) or 'nothing'})")
            if not outcome.measurements[name] <= bound:
                return False
        return True

    def similar(jerk: float, rms: float) -> bool:
        return jerk <= jerk_limit and (cfg.max_reference_rms_rad is None or rms <= cfg.max_reference_rms_rad)

    def accept(movement, outcome, q_found, job_seed, reward, y_grid=None) -> bool:
        """Accept a movement that reached the threshold if it is similar to the database and reads within the limits."""
        if not within_limits(outcome):
            limit_rejections[0] += 1
            return False
        jerk, rms = shape(movement, y_grid)
        if not similar(jerk, rms):
            shape_rejections[0] += 1
            return False
        best.update(reward=reward, movement=movement, outcome=outcome, query_found=q_found, seed=job_seed,
                    jerk=jerk, reference_rms_rad=rms)
        return True

    def record(movement, outcome, q_found, job_seed):
        r = float(outcome.reward)
        if not np.isfinite(r) or r < 0 or r > 1:
            raise ValueError(f"task {task.name!r} returned reward {r!r}; terminal rewards must be in [0, 1]")
        rewards.append(r)
        executed_u.append(np.asarray(q_found, dtype=float))
        if not best or r > best["reward"]:
            best.clear()
            best.update(reward=r, movement=movement, outcome=outcome, query_found=q_found, seed=job_seed)
        return r

    def result(accepted: bool, epochs: int) -> SearchResult:
        if "jerk" not in best:
            best["jerk"], best["reference_rms_rad"] = shape(best["movement"])
        return SearchResult(
            accepted=accepted,
            movement=best["movement"],
            reward=best["reward"],
            outcome=best["outcome"],
            executions=len(rewards),
            rewards=list(rewards),
            evaluation_rewards=list(evaluations),
            query=q_target.copy(),
            query_found=space.denormalize(best["query_found"]),
            epochs=epochs,
            seed=seed,
            rollout_seed=best["seed"],
            acceptance=cfg.acceptance,
            jerk=float(best["jerk"]),
            jerk_limit=float(jerk_limit),
            reference_rms_rad=float(best["reference_rms_rad"]),
            shape_rejections=int(shape_rejections[0]),
            limit_rejections=int(limit_rejections[0]),
            exploration_scale=float(scale),
            residual_scales=list(residual_scales),
        )

    # Step 1.
    seed0 = rollout_seed(seed, 0, 0)
    (out0,) = runner.map_execute(task, [(dmp0, q_target, seed0)])
    r0 = record(dmp0, out0, u_target, seed0)
    evaluations.append(r0)

    # PoWER over [q* (normalized), dg, dtau]; PI^2 over the weight offset dw.
    theta0 = np.concatenate([u_target, np.zeros(dof), [0.0]])
    sigma = scale * np.concatenate(
        [_per_dim(cfg.query_noise, m, "query_noise"), _per_dim(cfg.goal_noise, dof, "goal_noise"), [cfg.duration_noise]]
    )
    power = PoWER(theta0, sigma, n_best=cfg.n_best, rng=rng, decay=cfg.power_decay, h=cfg.power_h,
                  memory=cfg.power_memory)
    power.tell(theta0, r0)
    rms_w = np.sqrt(np.mean(np.asarray(w0) ** 2, axis=1))
    template = gen.template_
    psi, phase = phase_basis(template.centers, template.widths, template.alpha_x, cfg.n_steps)
    pi2 = PI2(np.zeros((dof, layout.n_basis)), scale * cfg.weight_noise * rms_w, psi, phase, rng=rng,
              h=cfg.pi2_h, decay=cfg.pi2_decay)

    # Its own stream, so that the reward model's candidates leave the exploration's draws as they are.
    model_rng = (np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
                 if cfg.evaluation == "reward-model" else None)

    corr_factor = _noise_correlation_factor(layout.n_basis, cfg.weight_noise_correlation)
    # The forcing term at s = 0 is g_0^T w (normalized activations): an offset there is a step in
    # the commanded acceleration while the robot is at rest, a jolt no demonstration has (on the
    # synthetic reaching task it made 99 % of an explored movement's squared jerk). The weight
    # noise is scaled by 1 - g_0[k] / max(g_0), zero on the basis function centred at the start.
    g0 = psi[0] * phase[0] / np.sum(psi[0])
    start_taper = 1.0 - g0 / np.max(g0) if cfg.taper_start else np.ones_like(g0)

    if r0 >= cfg.threshold and accept(dmp0, out0, u_target, seed0, r0, y_ref):
        return result(True, 0)

    epoch = 0
    while True:
        remaining = cfg.max_executions - len(rewards)
        n_k = cfg.n_rollouts
        if cfg.n_rollouts_close is not None and evaluations[-1] >= cfg.threshold - cfg.close_margin:
            n_k = cfg.n_rollouts_close
        # An epoch needs at least two rollouts (PI^2 compares them) plus the evaluation of step 5.
        k = min(n_k, remaining - 1)
        if k < 2:
            return result(False, epoch)
        epoch += 1
        if cfg.exploration_residual is not None:
            factor = float(np.clip((1.0 - evaluations[-1]) / cfg.exploration_residual,
                                   cfg.uncertainty_floor, cfg.uncertainty_cap))
            # Relative to the previous epoch's factor, so PoWER's and PI^2's own decay still applies.
            change = factor / (residual_scales[-1] if residual_scales else 1.0)
            power.sigma = power.sigma * change
            pi2.sigma = pi2.sigma * change
            residual_scales.append(factor)

        # Step 3.
        thetas = np.array([power.ask() for _ in range(k)])
        thetas[:, :m] = np.clip(thetas[:, :m], 0.0, 1.0)
        raw = pi2.ask(k)
        # Correlate each rollout's weight noise across the basis functions, and taper it where
        # the basis is active at the start (same draws).
        w_offsets = pi2.theta[None] + ((raw - pi2.theta[None]) @ corr_factor.T) * start_taper
        base, _ = gen.predict_parameters(space.denormalize(thetas[:, :m]))
        bw, btau, bg = layout.split(base)
        taus = btau + thetas[:, m + dof]
        taus = np.maximum(taus, cfg.min_duration)
        thetas[:, m + dof] = taus - btau
        movements = [
            gen.to_dmp(layout.join(bw[i] + w_offsets[i], taus[i], bg[i] + thetas[i, m : m + dof]), start)
            for i in range(k)
        ]
        jobs = [(mv, q_target, rollout_seed(seed, epoch, i)) for i, mv in enumerate(movements)]
        outcomes = runner.map_execute(task, jobs)
        rs = np.array([record(mv, out, thetas[i, :m], job[2]) for i, (mv, out, job) in enumerate(zip(movements, outcomes, jobs))])

        # Step 4.
        for i in range(k):
            power.tell(thetas[i], rs[i])
        grids = [_grid_rollout(mv, cfg.n_steps) for mv in movements]
        ys = np.array([gr[0] for gr in grids])
        yds = np.array([gr[1] for gr in grids])
        # One dt for every rollout: eq. 6 compares movements at equal phase, and a
        # per-rollout factor tau_k / (T - 1) would let the explored duration
        # (PoWER's business) reorder the costs PI^2 ranks the weights by.
        costs = trajectory_costs(ys, yds, y_ref, dt_ref, cfg.kappa, cfg.gamma)
        costs[:, -1] += cfg.terminal_weight * (1.0 - rs)
        pi2.tell(w_offsets, costs)

        if cfg.acceptance == "any-rollout":
            for i in np.argsort(-rs, kind="stable"):
                if rs[i] < cfg.threshold:
                    break
                if accept(movements[i], outcomes[i], thetas[i, :m], jobs[i][2], float(rs[i]), ys[i]):
                    _notify(callback, epoch, rewards, best)
                    return result(True, epoch)

        # Step 5.
        mean = power.mean
        u_star = np.clip(mean[:m], 0.0, 1.0)
        if cfg.evaluation == "reward-model":
            u_star, _ = evaluation_query(np.array(executed_u), rewards, mean[:m], power.sigma[:m], cfg.threshold,
                                         model_rng, noise=cfg.reward_noise, radius=cfg.model_radius)
        p_star, _ = gen.predict_parameters(space.denormalize(u_star))
        sw, stau, sg = layout.split(p_star)
        tau_star = max(stau + mean[m + dof], cfg.min_duration)
        dmp_star = gen.to_dmp(layout.join(sw + pi2.theta, tau_star, sg + mean[m : m + dof]), start)
        seed_star = rollout_seed(seed, epoch, k)
        (out_star,) = runner.map_execute(task, [(dmp_star, q_target, seed_star)])
        r_star = record(dmp_star, out_star, u_star, seed_star)
        evaluations.append(r_star)
        power.tell(np.concatenate([u_star, mean[m : m + dof], [tau_star - stau]]), r_star)
        _notify(callback, epoch, rewards, best)
        # The evaluated movement is the one accepted, even if an exploratory rollout scored higher.
        if r_star >= cfg.threshold and accept(dmp_star, out_star, u_star, seed_star, r_star):
            return result(True, epoch)
        if cfg.stop_without_reward is not None and epoch >= cfg.stop_without_reward and max(rewards) <= 0.0:
            return result(False, epoch)


def _notify(callback, epoch, rewards, best) -> None:
    if callback is not None:
        callback({"epoch": epoch, "executions": len(rewards), "reward": rewards[-1], "best_reward": best["reward"]})
