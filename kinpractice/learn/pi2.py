"""PI^2: Policy Improvement with Path Integrals, for DMP weights.

Theodorou, E., Buchli, J. and Schaal, S. (2010). "A generalized path integral
control approach to reinforcement learning", JMLR 11:3137-3181, Table 2
(PI^2 for parameterized policies, e.g. DMPs); the per-basis time averaging as
written by Stulp & Sigaud (2012) and in Theodorou's reference code.

For every DoF ``d`` the forcing term is linear in the weights,
``f_d(t) = g_t^T theta_d`` with the basis vector
``g_t[k] = Psi_k(x_t) x_t / sum_j Psi_j(x_t)`` (structured-exploration paper eq. 5). One epoch with
``K`` rollouts, exploration ``eps_{k,d}`` held constant over a rollout:

1. Projected noise   ``M_t eps = R^-1 g_t g_t^T eps / (g_t^T R^-1 g_t)``.
2. Cost-to-go        ``S_k(t_i) = sum_{j>=i} r_k(t_j)``  (terminal cost in the
   last step), plus, when ``control_cost_weight > 0``,
   ``1/2 sum_{j>=i} (theta + M_j eps)^T R (theta + M_j eps)`` summed over DoFs.
3. Probabilities     ``P_k(t_i) = exp(-h (S_k - min_k S)/(max_k S - min_k S))``,
   normalised over ``k``, with ``h = 10``; uniform when all ``S`` are equal.
4. Per time step     ``dtheta_{t_i} = sum_k P_k(t_i) M_{t_i} eps_k``.
5. Time averaging per basis function ``j``:
   ``dtheta[j] = sum_i (T - i) Psi_j(t_i) dtheta_{t_i}[j] / sum_i (T - i) Psi_j(t_i)``
   with ``i = 0..T-1`` (early steps weigh more: they influence more of the
   trajectory).
6. ``theta <- theta + dtheta``.

The time grid is the DMP's normalised time ``s = t / tau`` in [0, 1] (phase
``x = exp(-alpha_x s)``), so rollouts of different durations share one grid:
the structured-exploration paper eq. 6 compares trajectories at equal phase.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PI2", "phase_basis"]


def phase_basis(centers, widths, alpha_x: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Basis activations on the normalised time grid ``s_i = i / (n_steps - 1)``.

    Parameters
    ----------
    centers, widths : array_like, shape (N,)
        ``c_k`` and ``h_k`` of ``Psi_k(x) = exp(-h_k (x - c_k)^2)`` (structured-exploration paper eq. 5).
    alpha_x : float
        Phase decay, ``x(s) = exp(-alpha_x s)`` with ``s = t / tau`` (structured-exploration paper eq. 4).
    n_steps : int
        Number of time steps ``T`` (>= 2).

    Returns
    -------
    psi : ndarray, shape (T, N)
        Raw activations ``Psi_k(x(s_i))``.
    phase : ndarray, shape (T,)
        ``x(s_i)``.
    """
    c = np.asarray(centers, dtype=float)
    h = np.asarray(widths, dtype=float)
    if c.ndim != 1 or c.shape != h.shape or c.size == 0:
        raise ValueError(f"centers and widths must be 1-D of equal length, got {c.shape} and {h.shape}")
    if int(n_steps) != n_steps or n_steps < 2:
        raise ValueError(f"n_steps must be an integer >= 2, got {n_steps!r}")
    s = np.linspace(0.0, 1.0, int(n_steps))
    x = np.exp(-float(alpha_x) * s)
    psi = np.exp(-h[None, :] * (x[:, None] - c[None, :]) ** 2)
    return psi, x


class PI2:
    """Ask/tell PI^2 on a (dof, N) weight matrix, updated per DoF.

    Parameters
    ----------
    theta : array_like, shape (dof, N) or (N,)
        Initial weights (one row per DoF).
    sigma : float or array_like, shape (dof,)
        Standard deviation of the exploration noise on the weights (weight units).
    psi : array_like, shape (T, N)
        Raw basis activations ``Psi_k(x(t_i))`` on the time grid (see :func:`phase_basis`).
    phase : array_like, shape (T,)
        Phase ``x(t_i)``.
    rng : numpy.random.Generator
        The only source of randomness.
    h : float, default 10
        Sharpness of the exponentiated, min-max normalised cost-to-go.
    decay : float, default 1.0
        Factor in (0, 1] applied to ``sigma`` after every update.
    control_cost_weight : float, default 0.0
        Weight of the control cost ``1/2 theta^T R theta`` term in ``S``
        (0 leaves it out: the task costs alone drive the update).
    control_cost_matrix : array_like, shape (N, N), optional
        ``R`` (symmetric positive definite); identity by default. It also
        shapes the projection ``M_t``.
    """

    def __init__(
        self,
        theta,
        sigma,
        psi,
        phase,
        rng: np.random.Generator | None = None,
        h: float = 10.0,
        decay: float = 1.0,
        control_cost_weight: float = 0.0,
        control_cost_matrix=None,
    ) -> None:
        th = np.array(theta, dtype=float)
        self._squeeze = th.ndim == 1
        th = np.atleast_2d(th)
        if th.ndim != 2 or th.size == 0 or not np.all(np.isfinite(th)):
            raise ValueError(f"PI2 theta must be a finite (dof, N) or (N,) array, got shape {np.shape(theta)}")
        dof, n = th.shape
        psi = np.array(psi, dtype=float)
        phase = np.array(phase, dtype=float)
        if psi.ndim != 2 or psi.shape[1] != n or psi.shape[0] < 2:
            raise ValueError(f"PI2 psi must have shape (T >= 2, N={n}), got {psi.shape}")
        if phase.shape != (psi.shape[0],):
            raise ValueError(f"PI2 phase must have shape ({psi.shape[0]},) like psi's time axis, got {phase.shape}")
        s = np.array(sigma, dtype=float)
        s = np.full(dof, float(s)) if s.ndim == 0 else s
        if s.shape != (dof,) or not np.all(np.isfinite(s)) or np.any(s < 0):
            raise ValueError(f"PI2 sigma must be a non-negative scalar or shape ({dof},), got {np.shape(sigma)}")
        if rng is None or not isinstance(rng, np.random.Generator):
            raise ValueError("PI2 needs an explicit numpy.random.Generator as rng")
        if not (h > 0):
            raise ValueError(f"PI2 h must be positive, got {h!r}")
        if not (0.0 < decay <= 1.0):
            raise ValueError(f"PI2 decay must be in (0, 1], got {decay!r}")
        if control_cost_weight < 0:
            raise ValueError(f"PI2 control_cost_weight must be >= 0, got {control_cost_weight!r}")
        if control_cost_matrix is None:
            r_mat = np.eye(n)
        else:
            r_mat = np.array(control_cost_matrix, dtype=float)
            if r_mat.shape != (n, n) or not np.allclose(r_mat, r_mat.T):
                raise ValueError(f"PI2 control_cost_matrix must be symmetric ({n}, {n}), got shape {r_mat.shape}")
            if np.any(np.linalg.eigvalsh(r_mat) <= 0):
                raise ValueError("PI2 control_cost_matrix must be positive definite")
        self._theta = th
        self.sigma = s
        self.psi = psi
        self.phase = phase
        self.rng = rng
        self.h = float(h)
        self.decay = float(decay)
        self.control_cost_weight = float(control_cost_weight)
        self.control_cost_matrix = r_mat
        # g_t: the vector that multiplies the weights in f(x) (structured-exploration paper eq. 5).
        self.basis = psi * phase[:, None] / psi.sum(axis=1, keepdims=True)
        self._rinv_g = self.basis @ np.linalg.inv(r_mat)
        self._g_rinv_g = np.einsum("tn,tn->t", self.basis, self._rinv_g)
        steps = psi.shape[0]
        self._time_weights = (steps - np.arange(steps))[:, None] * psi
        self.n_updates = 0
        self.last_probabilities: np.ndarray | None = None

    @property
    def theta(self) -> np.ndarray:
        """Current weights, shape (dof, N) (or (N,) if created from a 1-D theta)."""
        return self._theta[0].copy() if self._squeeze else self._theta.copy()

    @property
    def n_steps(self) -> int:
        return self.psi.shape[0]

    def ask(self, n_rollouts: int) -> np.ndarray:
        """``n_rollouts`` exploratory weight sets ``theta + sigma_d eps``, shape (K, dof, N)."""
        if int(n_rollouts) != n_rollouts or n_rollouts < 1:
            raise ValueError(f"n_rollouts must be a positive integer, got {n_rollouts!r}")
        eps = self.rng.standard_normal((int(n_rollouts),) + self._theta.shape)
        out = self._theta[None] + self.sigma[None, :, None] * eps
        return out[:, 0] if self._squeeze else out

    def projected_noise(self, eps: np.ndarray) -> np.ndarray:
        """``M_t eps`` for eps of shape (K, dof, N); returns (K, dof, T, N)."""
        g_eps = np.einsum("kdn,tn->kdt", eps, self.basis)
        return g_eps[..., None] * (self._rinv_g / self._g_rinv_g[:, None])[None, None]

    def tell(self, thetas, costs) -> np.ndarray:
        """Update the weights from ``K`` rollouts and their per-time-step costs.

        Parameters
        ----------
        thetas : array_like, shape (K, dof, N) (or (K, N) for a 1-D theta)
            The weights each rollout was executed with; the exploration is
            ``thetas - theta``.
        costs : array_like, shape (K, T)
            Immediate cost of every rollout at every time step, the terminal
            cost included in the last step.

        Returns
        -------
        ndarray
            The update ``dtheta`` that was applied.
        """
        th = np.array(thetas, dtype=float)
        if self._squeeze and th.ndim == 2:
            th = th[:, None, :]
        if th.ndim != 3 or th.shape[1:] != self._theta.shape or th.shape[0] < 1:
            raise ValueError(f"PI2.tell thetas must have shape (K, {self._theta.shape[0]}, {self._theta.shape[1]}), got {np.shape(thetas)}")
        k = th.shape[0]
        c = np.array(costs, dtype=float)
        if c.shape != (k, self.n_steps):
            raise ValueError(f"PI2.tell costs must have shape (K={k}, T={self.n_steps}), got {c.shape}")
        if not (np.all(np.isfinite(th)) and np.all(np.isfinite(c))):
            raise ValueError("PI2.tell thetas and costs must be finite")
        eps = th - self._theta[None]
        m_eps = self.projected_noise(eps)
        if self.control_cost_weight > 0:
            u = self._theta[None, :, None, :] + m_eps
            quad = np.einsum("kdtn,nm,kdtm->kt", u, self.control_cost_matrix, u)
            c = c + 0.5 * self.control_cost_weight * quad
        cost_to_go = np.cumsum(c[:, ::-1], axis=1)[:, ::-1]
        lo = cost_to_go.min(axis=0, keepdims=True)
        span = cost_to_go.max(axis=0, keepdims=True) - lo
        # Where all rollouts cost the same, no rollout is preferred.
        scaled = np.where(span > 0, (cost_to_go - lo) / np.where(span > 0, span, 1.0), 0.0)
        expo = np.exp(-self.h * scaled)
        prob = expo / expo.sum(axis=0, keepdims=True)
        per_step = np.einsum("kt,kdtn->dtn", prob, m_eps)
        w = self._time_weights
        dtheta = np.einsum("tn,dtn->dn", w, per_step) / w.sum(axis=0)[None, :]
        self._theta = self._theta + dtheta
        self.sigma = self.sigma * self.decay
        self.n_updates += 1
        self.last_probabilities = prob
        return dtheta[0] if self._squeeze else dtheta
