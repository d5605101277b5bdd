"""Joint-space dynamic movement primitive (structured-exploration paper eqs. 2-5, basis layout of the autoencoder paper).

Per DoF, with the phase ``x`` shared by all DoFs:

    tau dz/dt = alpha_z (beta_z (g - y) - z) + f(x)        (structured-exploration paper eq. 2)
    tau dy/dt = z                                          (structured-exploration paper eq. 3)
    tau dx/dt = -alpha_x x,  x(0) = 1                      (structured-exploration paper eq. 4)
    f(x) = sum_k w_k Psi_k(x) / sum_k Psi_k(x) * x         (structured-exploration paper eq. 5)

Integration (see :mod:`kinpractice.primitives._transformation`): the phase is
exact, ``x(t) = exp(-alpha_x t / tau)``; the linear transformation system is
discretized exactly with the matrix exponential, the forcing term being held
piecewise linear between samples, so the only error is O(dt^2) from that
interpolation. Single rollouts, batch rollouts and ``step`` use this one map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinpractice.primitives._basis import (
    basis_centers,
    basis_widths,
    forcing_features,
    forcing_values,
    phase_features_on_grid,
)
from kinpractice.primitives._trajectory import BatchTrajectory, Trajectory
from kinpractice.primitives._transformation import integrate_transformation, step_matrices
from kinpractice.primitives._validate import (
    check_gains,
    check_n_basis,
    check_positive,
    check_samples,
    check_times,
    differentiate,
    n_steps_for,
)

__all__ = ["DMP", "DMPState", "rollout_batch", "dmp_vector_layout"]


@dataclass
class DMPState:
    """State of a joint-space DMP between ``step`` calls.

    Attributes
    ----------
    x : float
        Phase, 1 at the start, decaying to 0.
    y : ndarray, shape (dof,)
        Position.
    z : ndarray, shape (dof,)
        Scaled velocity ``z = tau dy/dt`` (the transformation system's state;
        the velocity is ``z / tau``).
    """

    x: float
    y: np.ndarray
    z: np.ndarray


def dmp_vector_layout(n_basis: int, dof: int) -> dict[str, slice]:
    """Slices of the flat DMP parameter vector ``[w (DoF-major), tau, g]``.

    ``weights`` holds ``n_basis * dof`` values, all N weights of DoF 1 first,
    then DoF 2, ... (``vector[weights].reshape(dof, n_basis).T`` is the
    (n_basis, dof) weight matrix); ``tau`` one value in seconds; ``goal`` dof
    values. Total length ``n_basis * dof + 1 + dof``. This is the structured-exploration paper eq. 1's
    ``[w; tau; g]``.
    """
    n = check_n_basis(n_basis)
    if int(dof) != dof or dof < 1:
        raise ValueError(f"dof must be a positive integer, got {dof!r}")
    nw = n * int(dof)
    return {"weights": slice(0, nw), "tau": slice(nw, nw + 1), "goal": slice(nw + 1, nw + 1 + int(dof))}


def _split_vectors(vectors: np.ndarray, n_basis: int, dof: int | None = None):
    """(B, P) vectors -> weights (B, N, dof), tau (B,), goal (B, dof), with checks."""
    v = np.asarray(vectors, dtype=float)
    if v.ndim == 1:
        v = v[None]
    if v.ndim != 2:
        raise ValueError(f"vectors must have shape (B, P), got shape {v.shape}")
    n = check_n_basis(n_basis)
    p = v.shape[1]
    if dof is None:
        if (p - 1) % (n + 1) != 0 or p < n + 2:
            raise ValueError(
                f"a DMP vector with n_basis={n} has length n_basis*dof + 1 + dof = {n + 1}*dof + 1; got {p}"
            )
        dof = (p - 1) // (n + 1)
    layout = dmp_vector_layout(n, dof)
    if p != layout["goal"].stop:
        raise ValueError(f"a DMP vector with n_basis={n}, dof={dof} has length {layout['goal'].stop}, got {p}")
    if not np.all(np.isfinite(v)):
        raise ValueError("DMP vectors contain NaN or inf values; parameters must be finite")
    weights = v[:, layout["weights"]].reshape(v.shape[0], dof, n).transpose(0, 2, 1)
    tau = v[:, layout["tau"].start]
    if np.any(tau <= 0):
        raise ValueError(f"tau (movement duration, seconds) must be positive in every vector, got min {tau.min():g}")
    goal = v[:, layout["goal"]]
    return weights, tau, goal


# Features of many distinct taus are built in chunks of at most this many floats
# (about 64 MB), which bounds memory for large batches without slowing small ones.
_FEATURE_CHUNK = 8_000_000


def _rollout_core(weights, y0, goal, tau, dt, duration, alpha_z, beta_z, alpha_x):
    """Vectorized rollout of B DMPs from rest on a shared grid.

    weights (B, N, D), y0 (B, D), goal (B, D), tau (B,). Members sharing a tau
    share the phase grid (cached features, one BLAS product); distinct taus get
    their features in one vectorized pass. Each group of equal tau goes through
    one ``lfilter`` call. Internally time is the last axis; returns t (T,) and
    y, yd, ydd as (B, T, D) (transposed views, not C-contiguous).
    """
    b, n_basis, d = weights.shape
    n_samples = n_steps_for(duration, dt) + 1
    t = np.arange(n_samples) * dt
    k = alpha_z * beta_z
    taus, inverse = np.unique(tau, return_inverse=True)
    if taus.size == 1:
        _, feats = phase_features_on_grid(n_basis, alpha_x, dt, taus[0], n_samples)
        # (B*D, N) @ (N, T): one BLAS call for every member and DoF.
        u = (weights.transpose(0, 2, 1).reshape(b * d, n_basis) @ feats.T).reshape(b, d, n_samples)
    else:
        centers = basis_centers(n_basis, alpha_x)
        widths = basis_widths(n_basis, alpha_x)
        u = np.empty((b, d, n_samples))
        chunk = max(1, _FEATURE_CHUNK // (n_samples * n_basis))
        for lo in range(0, b, chunk):
            sel = slice(lo, min(b, lo + chunk))
            x = np.exp(-alpha_x * t[None, :] / tau[sel, None])
            u[sel] = forcing_values(x, weights[sel], centers, widths)
    u += k * goal[:, :, None]
    if taus.size == 1:
        y, z = integrate_transformation(u, y0, np.zeros((b, d)), alpha_z, beta_z, dt / taus[0])
    else:
        y = np.empty_like(u)
        z = np.empty_like(u)
        for gi, tau_g in enumerate(taus):
            idx = np.flatnonzero(inverse == gi)
            y[idx], z[idx] = integrate_transformation(u[idx], y0[idx], np.zeros((idx.size, d)), alpha_z, beta_z,
                                                      dt / tau_g)
    tau_b = tau[:, None, None]
    ydd = u
    ydd -= k * y
    ydd -= alpha_z * z
    ydd /= tau_b**2
    z /= tau_b
    # (B, T, D) views of the time-last arrays: no copy in the RL hot path.
    return t, y.transpose(0, 2, 1), z.transpose(0, 2, 1), ydd.transpose(0, 2, 1)


def rollout_batch(vectors, *, y0, n_basis: int, dt: float = 0.01, duration: float | None = None,
                  alpha_z: float = 48.0, beta_z: float | None = None, alpha_x: float = 2.0) -> BatchTrajectory:
    """Roll out B DMPs given as flat vectors, vectorized over batch and DoF.

    Parameters
    ----------
    vectors : array_like, shape (B, n_basis*dof + 1 + dof)
        Rows laid out as in :func:`dmp_vector_layout`; each row has its own
        weights, tau (seconds) and goal (learners perturb all three).
    y0 : array_like, shape (dof,) or (B, dof)
        Start positions (fixed by the task, not part of the vector).
    n_basis : int
        Basis functions per DoF.
    dt : float
        Sample (and integration) step in seconds.
    duration : float, optional
        Seconds to roll out; default the largest tau in the batch. Members
        with a shorter tau keep converging to their goal afterwards.
    alpha_z, beta_z, alpha_x : float
        Gains of the structured-exploration paper eqs. 2-4 (``beta_z=None`` means ``alpha_z / 4``).

    Returns
    -------
    BatchTrajectory
        ``t (T,)``, ``y, yd, ydd (B, T, dof)``; the same integrator (agreeing to rounding) as
        :meth:`DMP.rollout`.
    """
    az, bz, ax = check_gains(alpha_z, beta_z, alpha_x)
    weights, tau, goal = _split_vectors(vectors, n_basis)
    b, _, d = weights.shape
    y0 = np.asarray(y0, dtype=float)
    if y0.shape == (d,):
        y0 = np.broadcast_to(y0, (b, d))
    if y0.shape != (b, d) or not np.all(np.isfinite(y0)):
        raise ValueError(f"y0 must be finite with shape ({d},) or ({b}, {d}), got shape {y0.shape}")
    dt = check_positive(dt, "dt")
    duration = float(tau.max()) if duration is None else check_positive(duration, "duration")
    t, y, yd, ydd = _rollout_core(weights, y0, goal, tau, dt, duration, az, bz, ax)
    return BatchTrajectory(t, y, yd, ydd)


class DMP:
    """Joint-space DMP: the structured-exploration paper eqs. 2-5 with the basis layout of the autoencoder paper.

    Build one with :meth:`fit` (imitation of a demonstration) or
    :meth:`from_vector`; run it with :meth:`rollout`, :meth:`rollout_batch` or,
    closed loop, :meth:`step`.

    Parameters
    ----------
    weights : array_like, shape (n_basis, dof)
        Forcing-term weights ``w_k`` per DoF.
    y0 : array_like, shape (dof,)
        Start position.
    goal : array_like, shape (dof,)
        Goal ``g`` (the attractor).
    tau : float
        Temporal scaling, seconds (the demonstration's duration).
    alpha_z, beta_z, alpha_x : float
        Gains; defaults of the Jozef Stefan Institute: 48, alpha_z/4 (critical damping), 2.

    Attributes
    ----------
    weights, y0, goal, tau, alpha_z, beta_z, alpha_x
        As above (arrays copied, float).
    n_basis, dof : int
    centers, widths : ndarray, shape (n_basis,)
        ``c_k = exp(-alpha_x (k-1)/(N-1))``, ``h_k = 1/(c_{k+1}-c_k)^2``, ``h_N = h_{N-1}``.
    """

    def __init__(self, weights, y0, goal, tau: float, alpha_z: float = 48.0, beta_z: float | None = None,
                 alpha_x: float = 2.0):
        self.alpha_z, self.beta_z, self.alpha_x = check_gains(alpha_z, beta_z, alpha_x)
        w = np.array(weights, dtype=float)
        if w.ndim != 2:
            raise ValueError(f"weights must have shape (n_basis, dof), got shape {w.shape}")
        self.n_basis = check_n_basis(w.shape[0])
        self.dof = int(w.shape[1])
        if self.dof < 1:
            raise ValueError(f"weights must have at least one DoF column, got shape {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ValueError("weights contain NaN or inf values")
        self.weights = w
        self.y0 = self._vector(y0, "y0")
        self.goal = self._vector(goal, "goal")
        self.tau = check_positive(tau, "tau")
        self.centers = basis_centers(self.n_basis, self.alpha_x)
        self.widths = basis_widths(self.n_basis, self.alpha_x)

    def _vector(self, v, name: str) -> np.ndarray:
        a = np.array(v, dtype=float).reshape(-1) if np.ndim(v) <= 1 else np.array(v, dtype=float)
        if a.shape != (self.dof,):
            raise ValueError(f"{name} must have shape ({self.dof},), got shape {np.shape(v)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains NaN or inf values")
        return a

    def __repr__(self) -> str:
        return f"DMP(n_basis={self.n_basis}, dof={self.dof}, tau={self.tau:g} s)"

    # ------------------------------------------------------------------ imitation
    @classmethod
    def fit(cls, t, y, n_basis: int = 20, yd=None, ydd=None, alpha_z: float = 48.0, beta_z: float | None = None,
            alpha_x: float = 2.0) -> "DMP":
        """Imitate a demonstration by least squares on the target forcing term.

        ``tau = t[-1] - t[0]``, ``g = y[-1]``, ``y0 = y[0]``, phase
        ``x_j = exp(-alpha_x (t_j - t_0) / tau)`` and, per DoF (structured-exploration paper, after eq. 5),

            f_target_j = tau^2 ydd_j - alpha_z (beta_z (g - y_j) - tau yd_j),

        ``w = argmin sum_j (f_target_j - phi(x_j) . w)^2`` with
        ``phi(x) = Psi(x)/sum Psi(x) * x``, solved for all DoFs in one
        ``numpy.linalg.lstsq`` call.

        Parameters
        ----------
        t : array_like, shape (T,)
            Strictly increasing sample times in seconds (non-uniform spacing allowed), T >= 3.
        y : array_like, shape (T, dof) or (T,)
            Positions.
        n_basis : int
            Basis functions per DoF (20 for pouring in the structured-exploration paper).
        yd, ydd : array_like, shape (T, dof), optional
            Velocities and accelerations; when missing they are computed with
            ``numpy.gradient(edge_order=2)`` (second order on non-uniform grids).
        alpha_z, beta_z, alpha_x : float
            Gains (``beta_z=None`` means ``alpha_z / 4``).
        """
        t = check_times(t)
        n = t.shape[0]
        y = check_samples(y, n, "y")
        yd = differentiate(y, t) if yd is None else check_samples(yd, n, "yd", y.shape[1])
        ydd = differentiate(yd, t) if ydd is None else check_samples(ydd, n, "ydd", y.shape[1])
        n_basis = check_n_basis(n_basis)
        az, bz, ax = check_gains(alpha_z, beta_z, alpha_x)
        tau = float(t[-1] - t[0])
        goal = y[-1].copy()
        x = np.exp(-ax * (t - t[0]) / tau)
        feats = forcing_features(x, basis_centers(n_basis, ax), basis_widths(n_basis, ax))
        f_target = tau**2 * ydd - az * (bz * (goal - y) - tau * yd)
        weights, *_ = np.linalg.lstsq(feats, f_target, rcond=None)
        return cls(weights, y[0], goal, tau, az, bz, ax)

    # ------------------------------------------------------------------ vector form
    @staticmethod
    def vector_layout(n_basis: int, dof: int) -> dict[str, slice]:
        """Slices ``weights``, ``tau``, ``goal`` of the flat vector; see :func:`dmp_vector_layout`."""
        return dmp_vector_layout(n_basis, dof)

    def to_vector(self) -> np.ndarray:
        """Flat parameters ``[w_1 (N values of DoF 1), ..., w_dof, tau, g (dof)]``, length N*dof + 1 + dof."""
        return np.concatenate([self.weights.T.reshape(-1), [self.tau], self.goal])

    @classmethod
    def from_vector(cls, vector, y0, n_basis: int, **constants) -> "DMP":
        """Inverse of :meth:`to_vector`; ``y0`` (the task's start pose) is not in the vector.

        ``constants`` are ``alpha_z``, ``beta_z``, ``alpha_x`` as in the constructor.
        """
        v = np.asarray(vector, dtype=float)
        if v.ndim != 1:
            raise ValueError(f"vector must be 1-D, got shape {v.shape}")
        weights, tau, goal = _split_vectors(v[None], n_basis)
        return cls(weights[0], y0, goal[0], float(tau[0]), **constants)

    # ------------------------------------------------------------------ execution
    def forcing(self, x) -> np.ndarray:
        """Forcing term ``f(x)`` (structured-exploration paper eq. 5), shape x.shape + (dof,)."""
        return forcing_features(x, self.centers, self.widths) @ self.weights

    def rollout(self, dt: float = 0.01, duration: float | None = None, y0=None, goal=None,
                tau: float | None = None) -> Trajectory:
        """Open-loop rollout from rest at ``y0``.

        Parameters
        ----------
        dt : float
            Sample and integration step, seconds.
        duration : float, optional
            Seconds to roll out (default ``tau``); samples at ``k dt`` up to the
            first one at or after ``duration``.
        y0, goal : array_like, shape (dof,), optional
            Override start and goal.
        tau : float, optional
            Override the temporal scaling (``2 tau`` runs the same path at half speed).
        """
        dt = check_positive(dt, "dt")
        tau = self.tau if tau is None else check_positive(tau, "tau")
        duration = tau if duration is None else check_positive(duration, "duration")
        y0 = self.y0 if y0 is None else self._vector(y0, "y0")
        goal = self.goal if goal is None else self._vector(goal, "goal")
        t, y, yd, ydd = _rollout_core(self.weights[None], y0[None], goal[None], np.array([tau]), dt, duration,
                                      self.alpha_z, self.beta_z, self.alpha_x)
        return Trajectory(t, y[0], yd[0], ydd[0])

    def rollout_batch(self, vectors, dt: float = 0.01, duration: float | None = None, y0=None) -> BatchTrajectory:
        """:func:`rollout_batch` with this DMP's n_basis, gains and (default) start ``y0``."""
        return rollout_batch(vectors, y0=self.y0 if y0 is None else y0, n_basis=self.n_basis, dt=dt,
                             duration=duration, alpha_z=self.alpha_z, beta_z=self.beta_z, alpha_x=self.alpha_x)

    def initial_state(self, y0=None) -> DMPState:
        """At rest at ``y0`` (default the DMP's start) with phase 1."""
        y0 = self.y0 if y0 is None else self._vector(y0, "y0")
        return DMPState(1.0, y0.copy(), np.zeros(self.dof))

    def step(self, state: DMPState, dt: float, goal=None, tau: float | None = None) -> DMPState:
        """Advance ``state`` by ``dt`` seconds; ``goal`` and ``tau`` may change from call to call.

        The same exact first-order-hold map as :meth:`rollout` (with constant goal
        and tau a chain of ``step`` calls reproduces the rollout to rounding).
        A closed-loop caller may replace ``state.y`` with the measured position.
        """
        dt = check_positive(dt, "dt")
        tau = self.tau if tau is None else check_positive(tau, "tau")
        goal = self.goal if goal is None else self._vector(goal, "goal")
        y = self._vector(state.y, "state.y")
        z = self._vector(state.z, "state.z")
        x0 = float(state.x)
        if not np.isfinite(x0) or x0 < 0:
            raise ValueError(f"state.x (phase) must be finite and >= 0, got {state.x!r}")
        x1 = x0 * np.exp(-self.alpha_x * dt / tau)
        f = self.forcing(np.array([x0, x1]))
        k = self.alpha_z * self.beta_z
        u0 = f[0] + k * goal
        u1 = f[1] + k * goal
        phi, g0, g1 = step_matrices(self.alpha_z, self.beta_z, dt / tau)
        y_new = phi[0, 0] * y + phi[0, 1] * z + g0[0] * u0 + g1[0] * u1
        z_new = phi[1, 0] * y + phi[1, 1] * z + g0[1] * u0 + g1[1] * u1
        return DMPState(float(x1), y_new, z_new)

    def velocity(self, state: DMPState, tau: float | None = None) -> np.ndarray:
        """``dy/dt = z / tau`` of a state, units of y per second."""
        return np.asarray(state.z, dtype=float) / (self.tau if tau is None else check_positive(tau, "tau"))
