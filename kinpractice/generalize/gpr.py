"""Gaussian process regression from queries to DMP parameters (Forte et al. 2012).

Forte, D., Gams, A., Morimoto, J. and Ude, A. (2012). "On-line motion
synthesis and adaptation using a trajectory database", Robotics and Autonomous
Systems 60(10):1327-1339; used as the generalization function G of the structured-exploration paper
eq. 1. One Gaussian process with a shared kernel maps the normalized query to
all normalized outputs ``[w, tau, g, y0]``; the posterior mean

    G(q) = k(q, Q) (K(Q, Q) + sigma_n^2 I)^-1 Y

is the prediction (Rasmussen & Williams 2006, eq. 2.23). The kernel is an
anisotropic squared exponential, a linear part and white noise,

    k(q, q') = s^2 exp(-1/2 sum_j (q_j - q'_j)^2 / l_j^2) + c^2 (1 + q^T q') + sigma_n^2 [q = q'],

with ``s``, ``l_j``, ``c`` and ``sigma_n`` chosen by maximizing the log marginal
likelihood. The linear part is a Bayesian linear model in the query (a
Gaussian prior on an offset and a slope per query dimension, Rasmussen &
Williams section 2.1.2) under the squared exponential: without it a process
whose length scale is of the order of the example spacing pulls every
prediction between the examples towards the mean movement. From the pouring
task's 8 corner demonstrations (tuning seeds 100 and 101, 18 in-between test
queries) GPR without the linear part missed the target fill by 0.066 and
0.048 l (spill 0.070 and 0.033 l), with it by 0.032 and 0.031 l (spill 0.016
and 0.007 l), as well as locally weighted linear regression; where the
examples vary smoothly but not linearly, the marginal likelihood leaves the
linear part small (the tests' trigonometric teacher). The hyperparameters are found by
scikit-learn's L-BFGS-B with restarts). Inputs are standardized
with the training mean and standard deviation.

Outputs are centred and divided per dimension by
``max(std_j, floor * magnitude_j)``, where ``magnitude_j`` is the RMS size of
the quantity ``j`` belongs to (the weights of one DoF, the duration, the joint
positions g and y0) over the examples. Plain per-dimension standardization
(scikit-learn's ``normalize_y``) blows up a dimension that hardly varies
among the examples: pouring demonstrations all end at the home posture, so
their goals differ by ~1e-4 rad, and a practised movement whose goal the
search moved by 0.01 rad then looks 50 standard deviations away; the
marginal likelihood explains that by shrinking a length scale to a fraction
of the example spacing, and between the examples G falls back to the mean
movement (on the pouring task, seed 1 of the practice benchmark: length scale
of x from 1.2 to 0.18, and G at a demonstrated-like query went from R = 0.98
to a pour that missed the glass). The floor (5 % by default, above the
structured search's exploration of 1-2 %) keeps differences that small from
choosing the hyperparameters.
"""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, DotProduct, WhiteKernel

from kinpractice.generalize._base import Generalizer

__all__ = ["GPRGeneralizer"]


class GPRGeneralizer(Generalizer):
    """``G: q -> [w, tau, g]`` by Gaussian process regression (structured-exploration paper eq. 1, after Forte et al.).

    Parameters
    ----------
    length_scale_bounds : (float, float), default (0.5, 1e2)
        Bounds of the RBF length scales, in standardized query units. The
        lower bound lies below the spacing of 40-50 examples spread over a
        3-D query box (~0.8); shorter scales are not determined by such
        examples, and with the linear part the marginal likelihood can then
        prefer "linear plus a spike at each example" (on the tests' returning
        teacher with one practised goal moved by 0.01 rad: length scale 0.01,
        weights at a new query 7.6 % of their range off; with the bound 0.85 %).
    amplitude_bounds : (float, float), default (1e-3, 1e3)
        Bounds of the signal variance ``s^2`` (standardized outputs).
    noise_level_bounds : (float, float), default (1e-10, 1e-3)
        Bounds of the WhiteKernel variance, in standardized output units; the
        low upper bound (a noise of 3 % of an output's scale) keeps the fit
        close to interpolating the examples, which are successful movements,
        not noisy measurements. At 1e-2, with the length-scale bound, the
        marginal likelihood of the tests' 3 x 3 reaching grid prefers the
        bound's noise to interpolation (relative std 0.2 at the examples).
        A task whose examples were accepted on one noisy trial raises the
        floor (``TaskSpec.generalizer_options``; pouring: 0.1).
    output_scale_floor : float, default 0.05
        Smallest output scale, as a fraction of the RMS magnitude of the
        quantity the output belongs to (module docstring).
    n_restarts_optimizer : int, default 1
        Extra random starts of the marginal-likelihood optimization.
    random_state : int, default 0
        Seed of those restarts, so the fit is deterministic.
    linear_part : bool, default True
        Add the linear kernel ``c^2 (1 + q^T q')`` (module docstring); its
        amplitude ``c^2`` has ``amplitude_bounds``.

    Attributes
    ----------
    gp_ : sklearn.gaussian_process.GaussianProcessRegressor
        The fitted process; ``gp_.kernel_`` holds the optimized hyperparameters.
    query_mean_, query_scale_ : ndarray (m,)
        Standardization of the queries.
    output_mean_, output_scale_ : ndarray (P + dof,)
        Centring and scaling of the outputs ``[w, tau, g, y0]``.
    """

    def __init__(
        self,
        length_scale_bounds: tuple[float, float] = (0.5, 1e2),
        amplitude_bounds: tuple[float, float] = (1e-3, 1e3),
        noise_level_bounds: tuple[float, float] = (1e-10, 1e-3),
        output_scale_floor: float = 0.05,
        n_restarts_optimizer: int = 1,
        random_state: int = 0,
        linear_part: bool = True,
    ) -> None:
        self.linear_part = bool(linear_part)
        if not (np.isfinite(output_scale_floor) and output_scale_floor > 0):
            raise ValueError(f"output_scale_floor must be a positive fraction, got {output_scale_floor!r}")
        self.output_scale_floor = output_scale_floor
        self.length_scale_bounds = length_scale_bounds
        self.amplitude_bounds = amplitude_bounds
        self.noise_level_bounds = noise_level_bounds
        self.n_restarts_optimizer = n_restarts_optimizer
        self.random_state = random_state

    def _fit_rows(self, X: np.ndarray, Y: np.ndarray) -> None:
        self.query_mean_ = X.mean(axis=0)
        std = X.std(axis=0)
        # A query dimension constant over the examples carries no information; scale 1 keeps it harmless.
        self.query_scale_ = np.where(std > 0, std, 1.0)
        Xn = (X - self.query_mean_) / self.query_scale_
        m = X.shape[1]
        low_noise = max(self.noise_level_bounds[0], 1e-10)
        kernel = ConstantKernel(1.0, self.amplitude_bounds) * RBF(
            length_scale=np.ones(m), length_scale_bounds=self.length_scale_bounds
        ) + WhiteKernel(noise_level=max(low_noise, 1e-6), noise_level_bounds=self.noise_level_bounds)
        if self.linear_part:
            kernel = kernel + ConstantKernel(1.0, self.amplitude_bounds) * DotProduct(sigma_0=1.0, sigma_0_bounds="fixed")
        self.output_mean_ = Y.mean(axis=0)
        self.output_scale_ = self._output_scales(Y)
        self.gp_ = GaussianProcessRegressor(
            kernel=kernel,
            normalize_y=False,
            n_restarts_optimizer=int(self.n_restarts_optimizer),
            random_state=self.random_state,
        )
        with warnings.catch_warnings():
            # Hyperparameters at a bound are expected with few examples (e.g. the noise at its floor).
            warnings.simplefilter("ignore", ConvergenceWarning)
            self.gp_.fit(Xn, (Y - self.output_mean_) / self.output_scale_)

    def _output_scales(self, Y: np.ndarray) -> np.ndarray:
        """``max(std_j, floor * magnitude_j)`` for the rows ``[w (dof x N), tau, g (dof), y0 (dof)]``."""
        n_w = self.n_basis_ * self.dof_
        magnitude = np.empty(Y.shape[1])
        w = Y[:, :n_w].reshape(Y.shape[0], self.dof_, self.n_basis_)
        magnitude[:n_w] = np.repeat(np.sqrt(np.mean(w**2, axis=(0, 2))), self.n_basis_)
        magnitude[n_w] = np.sqrt(np.mean(Y[:, n_w] ** 2))
        magnitude[n_w + 1:] = np.sqrt(np.mean(Y[:, n_w + 1:] ** 2))
        # An all-zero quantity (e.g. a DoF that never moves) still needs a positive scale.
        floor = self.output_scale_floor * np.where(magnitude > 0, magnitude, 1.0)
        return np.maximum(Y.std(axis=0), floor)

    def relative_std(self, queries) -> np.ndarray:
        """Posterior standard deviation over the prior one, ``sqrt(k(q,q) - k_q^T (K + s_n^2 I)^-1 k_q) / sqrt(k(q,q))``, shape (n,) or ().

        One kernel serves every output, so one number per query describes how
        far the examples leave ``G`` undetermined there (the white-noise term
        counts in both, so the ratio is ``~ s_n / s`` at a training query).
        """
        q, single = self._validate_queries(queries)
        Xn = (q - self.query_mean_) / self.query_scale_
        _, std = self.gp_.predict(Xn, return_std=True)
        std = np.asarray(std, dtype=float).reshape(q.shape[0], -1)[:, 0]
        prior = np.sqrt(self.gp_.kernel_.diag(Xn))
        ratio = np.clip(std / prior, 0.0, 1.0)
        return ratio[0] if single else ratio

    def _predict_rows(self, X: np.ndarray) -> np.ndarray:
        return self.gp_.predict((X - self.query_mean_) / self.query_scale_) * self.output_scale_ + self.output_mean_
