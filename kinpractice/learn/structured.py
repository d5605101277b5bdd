"""Reinforcement learning in the structured space of seed A (section III-B, steps 1-5).

Given a target query ``q`` and the generalization function ``G`` of eq. 1,
the search looks for a DMP that solves the task at ``q``:

1. ``M_0 = G(q)``; execute it; its reward initializes PoWER, its weights PI^2.
2. Stop if ``R >= threshold`` or the execution budget is spent.
3. ``K`` times: ``q'_k = q* + noise`` (PoWER sample, normalized query units),
   ``M_k = G(q'_k)`` plus exploration offsets on ``g`` and ``tau`` (PoWER) and
   on ``w`` (PI^2); execute; record ``R_k`` and the immediate costs.
4. PoWER updates ``(q*, dg, dtau)`` from the terminal rewards; PI^2 updates the
   weight offset ``dw`` from the costs of eq. 6 plus the terminal cost
   ``terminal_weight * (1 - R_k)`` at the last time step.
5. Execute ``G(q*)`` with the learned offsets; continue with step 2.

By default an exploratory rollout of step 3 that reaches the threshold also
ends the search (``StructuredSearchConfig.accept_exploration_rollouts``; set
it to False for the paper's literal order, where only steps 1 and 5 are
checked).

The search variables are offsets relative to the manifold of ``G``:
``M = G(q*) + [dw, dtau, dg]``, so that (as the paper intends) most of the
exploration happens in the low-dimensional query space, and every sample is
centred on the current estimate. The start ``y0`` of every rollout is
``G``'s start at the *target* query: exploring the query does not move the
robot's initial posture.

Immediate cost (seed A eq. 6), on the normalized time grid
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
from kinpractice.primitives import DMP

__all__ = ["StructuredSearchConfig", "SearchResult", "structured_search", "trajectory_costs"]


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
    accept_exploration_rollouts : bool
        Also accept an exploratory rollout of step 3 that reached the
        threshold (the best one of the epoch), ending the search before step 5.
        Every execution is a movement with a measured reward; one that solves
        the task need not be re-tested as a different movement. False follows
        the paper's steps literally (only the rewards of steps 1 and 5 are
        checked). On the synthetic reaching task (GPR, 15 searches) True
        needed 13 executions on average, False 20.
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
    accept_exploration_rollouts: bool = True

    def validate(self) -> None:
        if not (0.0 < self.threshold <= 1.0):
            raise ValueError(f"threshold must be in (0, 1] (rewards are in [0, 1]), got {self.threshold!r}")
        if int(self.max_executions) != self.max_executions or self.max_executions < 1:
            raise ValueError(f"max_executions must be a positive integer, got {self.max_executions!r}")
        if int(self.n_rollouts) != self.n_rollouts or self.n_rollouts < 2:
            raise ValueError(f"n_rollouts must be an integer >= 2 (PI^2 compares rollouts), got {self.n_rollouts!r}")
        if int(self.n_steps) != self.n_steps or self.n_steps < 2:
            raise ValueError(f"n_steps must be an integer >= 2, got {self.n_steps!r}")
        for name in ("duration_noise", "weight_noise", "kappa", "terminal_weight"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        for name in ("query_noise", "goal_noise", "gamma"):
            v = np.asarray(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)!r}")
        if not (self.min_duration > 0):
            raise ValueError(f"min_duration must be positive seconds, got {self.min_duration!r}")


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


def trajectory_costs(y, yd, y_ref, dt, kappa: float, gamma) -> np.ndarray:
    """Immediate cost of seed A eq. 6 per time step, times ``dt``.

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
    """Find a movement that solves ``task`` at ``query`` by the structured search of seed A.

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

    rewards: list[float] = []
    evaluations: list[float] = []
    best: dict[str, Any] = {}

    def record(movement, outcome, q_found, job_seed):
        r = float(outcome.reward)
        if not np.isfinite(r) or r < 0 or r > 1:
            raise ValueError(f"task {task.name!r} returned reward {r!r}; terminal rewards must be in [0, 1]")
        rewards.append(r)
        if not best or r > best["reward"]:
            best.update(reward=r, movement=movement, outcome=outcome, query_found=q_found, seed=job_seed)
        return r

    def result(accepted: bool, epochs: int) -> SearchResult:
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
        )

    # Step 1.
    seed0 = rollout_seed(seed, 0, 0)
    (out0,) = runner.map_execute(task, [(dmp0, q_target, seed0)])
    r0 = record(dmp0, out0, u_target, seed0)
    evaluations.append(r0)

    # PoWER over [q* (normalized), dg, dtau]; PI^2 over the weight offset dw.
    theta0 = np.concatenate([u_target, np.zeros(dof), [0.0]])
    sigma = np.concatenate(
        [_per_dim(cfg.query_noise, m, "query_noise"), _per_dim(cfg.goal_noise, dof, "goal_noise"), [cfg.duration_noise]]
    )
    power = PoWER(theta0, sigma, n_best=cfg.n_best, rng=rng, decay=cfg.power_decay)
    power.tell(theta0, r0)
    rms_w = np.sqrt(np.mean(np.asarray(w0) ** 2, axis=1))
    template = gen.template_
    psi, phase = phase_basis(template.centers, template.widths, template.alpha_x, cfg.n_steps)
    pi2 = PI2(np.zeros((dof, layout.n_basis)), cfg.weight_noise * rms_w, psi, phase, rng=rng,
              h=cfg.pi2_h, decay=cfg.pi2_decay)

    if r0 >= cfg.threshold:
        return result(True, 0)

    epoch = 0
    while True:
        remaining = cfg.max_executions - len(rewards)
        # An epoch needs at least two rollouts (PI^2 compares them) plus the evaluation of step 5.
        k = min(cfg.n_rollouts, remaining - 1)
        if k < 2:
            return result(False, epoch)
        epoch += 1

        # Step 3.
        thetas = np.array([power.ask() for _ in range(k)])
        thetas[:, :m] = np.clip(thetas[:, :m], 0.0, 1.0)
        w_offsets = pi2.ask(k)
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

        if cfg.accept_exploration_rollouts and rs.max() >= cfg.threshold:
            _notify(callback, epoch, rewards, best)
            return result(True, epoch)

        # Step 5.
        mean = power.mean
        u_star = np.clip(mean[:m], 0.0, 1.0)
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
        if r_star >= cfg.threshold:
            # The evaluated movement is the one accepted, even if an exploratory rollout scored higher.
            best.update(reward=r_star, movement=dmp_star, outcome=out_star, query_found=u_star, seed=seed_star)
            return result(True, epoch)


def _notify(callback, epoch, rewards, best) -> None:
    if callback is not None:
        callback({"epoch": epoch, "executions": len(rewards), "reward": rewards[-1], "best_reward": best["reward"]})
