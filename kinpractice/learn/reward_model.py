"""Where to evaluate next: a Gaussian-process model of one search's rewards over the query it explores.

PoWER's update is a reward-weighted average of the rollouts it kept, so the query it evaluates
lies among them: it cannot step past its best rollout along a slope, and under trial-to-trial
noise its best rollouts are also its luckiest. :func:`evaluation_query` instead fits a Gaussian
process to the rewards of every execution of the search so far, as a function of the query
each was generated from, and picks the query, within a few exploration stds of PoWER's mean,
where the model's predictive mean of the reward is highest: where the executions around it,
taken together, say the movement is best. (Not where the probability of reaching the threshold
is highest: while the model's mean lies below the threshold everywhere, that probability grows
with the model's uncertainty and leads to the edge of the trust region, away from the data.) The kernel is fixed, not fitted (a search has 5-40 executions, too few for a
marginal likelihood to settle its hyper-parameters), and is written in units of the search's
exploration std, so it means the same for any task:

- a smooth part, ``amplitude^2 RBF(length_scale)``, for a reward that rises to a crest
  and falls off (a pour that fills the glass too little or too much, a throw short or long);
- optionally a linear part, ``trend^2 z . z'`` around PoWER's mean, so that rewards rising
  along a direction extrapolate along it within the trust region (off by default: on pouring
  it walked the evaluations to the trust region's edge, next to a pour that misses the glass);
- white noise ``noise^2``, the variance of the reward from trial to trial.

The rewards enter centred on their mean (the model's prior mean).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import norm
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, DotProduct, WhiteKernel

__all__ = ["evaluation_query"]


def evaluation_query(
    queries,
    rewards,
    center,
    scale,
    threshold: float,
    rng: np.random.Generator,
    *,
    noise: float,
    radius: float = 2.0,
    length_scale: float = 2.0,
    amplitude: float = 0.2,
    trend: float = 0.0,
    n_candidates: int = 512,
) -> tuple[np.ndarray, float]:
    """The query of the highest predicted reward, and the model's probability that it reaches ``threshold``.

    Parameters
    ----------
    queries : array_like, shape (n, m)
        Normalized queries (in [0, 1]) the search's executions were generated from.
    rewards : array_like, shape (n,)
        Their terminal rewards.
    center : array_like, shape (m,)
        PoWER's mean (normalized query); the trust region is centred on it.
    scale : array_like, shape (m,)
        The exploration std per query dimension (normalized units); the model's unit of length.
        A dimension with std 0 is not explored and stays at ``center``.
    threshold : float
        The acceptance threshold.
    rng : numpy.random.Generator
        Draws the candidate queries.
    noise : float
        Std of one execution's reward from trial to trial (reward units).
    radius : float
        Half-width of the trust region, in exploration stds per dimension.
    length_scale, amplitude, trend : float
        The kernel's RBF length scale (exploration stds), the RBF part's std and the linear
        part's slope std (reward units per exploration std).
    n_candidates : int
        Queries drawn uniformly from the trust region; PoWER's mean and the executed queries
        inside the region are candidates too.

    Returns
    -------
    (ndarray of shape (m,), float)
        The chosen normalized query (clipped to [0, 1]) and the model's probability
        ``Phi((mu - threshold) / s)`` there (``s`` includes the trial noise).
    """
    u = np.atleast_2d(np.asarray(queries, dtype=float))
    r = np.asarray(rewards, dtype=float)
    c = np.asarray(center, dtype=float)
    s = np.asarray(scale, dtype=float)
    if u.shape[0] != r.shape[0] or u.shape[1] != c.shape[0] or s.shape != c.shape:
        raise ValueError(f"queries {u.shape}, rewards {r.shape}, center {c.shape} and scale {s.shape} do not agree "
                         "as (n, m), (n,), (m,), (m,)")
    if not (noise > 0 and radius > 0 and length_scale > 0 and amplitude > 0 and trend >= 0 and n_candidates >= 1):
        raise ValueError("noise, radius, length_scale and amplitude must be positive, trend >= 0 and n_candidates >= 1")
    explored = s > 0
    unit = np.where(explored, s, 1.0)

    def to_z(points):
        return np.where(explored, (points - c) / unit, 0.0)

    kernel = (ConstantKernel(amplitude ** 2, "fixed") * RBF(length_scale, "fixed")
              + WhiteKernel(noise ** 2, "fixed"))
    if trend > 0:
        kernel = kernel + ConstantKernel(trend ** 2, "fixed") * DotProduct(0.0, "fixed")
    level = float(r.mean())
    gp = GaussianProcessRegressor(kernel, optimizer=None, normalize_y=False)
    gp.fit(to_z(u), r - level)

    box = rng.uniform(-radius, radius, size=(int(n_candidates), c.size)) * np.where(explored, unit, 0.0)
    inside = np.all(np.abs(to_z(u)) <= radius, axis=1)
    candidates = np.clip(np.vstack([c[None], u[inside], c + box]), 0.0, 1.0)
    mu, sd = gp.predict(to_z(candidates), return_std=True)
    best = int(np.argmax(mu))
    return candidates[best].copy(), float(norm.cdf((mu[best] + level - threshold) / max(sd[best], 1e-12)))
