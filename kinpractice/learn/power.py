"""PoWER: Policy learning by Weighting Exploration with the Returns.

Kober, J. and Peters, J. (2009). "Policy search for motor primitives in
robotics", NIPS 21; and Kober & Peters (2011), Machine Learning 84:171-203,
eq. (10) and their reference Matlab code (the "PoWER" sample code), which keeps
the best 10 rollouts so far for importance sampling.

Variant implemented here (episodic, terminal reward, parameter-space
exploration with a constant diagonal covariance)::

    theta_k = mean + sigma * eps_k,  eps_k ~ N(0, I)                 (ask)
    mean   <- mean + sum_{i in B} R_i (theta_i - mean) / sum_{i in B} R_i   (tell)

(with ``noise_matrix`` M: ``theta_k = mean + sigma * (M eps_k)``, eps_k ~ N(0, I_m),
a correlated exploration of covariance ``diag(sigma) M M^T diag(sigma)``; the
exploration covariance is a free choice of PoWER, Kober & Peters 2011 section 3)

where ``B`` is the set of the ``n_best`` rollouts with the highest rewards seen
so far (all iterations, the current one included) and ``R_i >= 0`` is the
return of rollout ``i`` (with ``h``: the importance weight
``exp(-h (R_max - R_i) / (R_max - R_min))`` over ``B`` instead of ``R_i``, the
exponentiated, min-max normalized transformation PI^2 applies to costs; a
transformation of the returns is allowed by PoWER, which needs only weights
that are non-negative and grow with the return, Kober & Peters 2011 section
3). The return for a terminal-reward task is the terminal
reward itself (the state-action value Q of Kober & Peters is the same for
every time step). Because the offsets are taken relative to the *current*
mean, the update equals the reward-weighted average of the kept rollouts,
``mean <- sum_B R_i theta_i / sum_B R_i``, so the result after a batch of
``tell`` calls does not depend on the order they came in. When every kept
reward is zero the mean is left unchanged (the reference code adds 1e-10 to
the denominator, which has the same effect).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PoWER"]


class PoWER:
    """Ask/tell PoWER optimizer with importance sampling over the best rollouts.

    Parameters
    ----------
    mean : array_like, shape (n,)
        Initial parameter estimate.
    sigma : float or array_like, shape (n,)
        Standard deviation of the Gaussian exploration noise, one value for all
        dimensions or one per dimension (in the units of the parameters).
    n_best : int, default 10
        How many of the highest-reward rollouts so far enter the update (10 in
        Kober's sample code).
    rng : numpy.random.Generator
        The only source of randomness.
    decay : float, default 1.0
        Factor in (0, 1] applied to ``sigma`` after every ``tell`` (1.0 keeps
        the exploration constant).
    noise_matrix : array_like, shape (n, m), optional
        Correlated exploration: :meth:`ask` returns ``mean + sigma * (M @ eps)``
        with eps ~ N(0, I_m) (m may be larger or smaller than n). None (default):
        independent noise, ``mean + sigma * eps``.
    h : float, optional
        Sharpness of the exponentiated importance weights (see the module
        docstring); None: the rewards themselves.
    memory : int, optional
        Keep the ``n_best`` best among only the last ``memory`` rollouts told
        (None: among all, as in Kober's sample code). With a noisy return, the
        best rollouts of the whole run are the luckiest draws, and once they
        are kept no later rollout near them scores higher, so the mean stays
        where they were; a window forgets them.

    Attributes
    ----------
    sigma : ndarray, shape (n,)
        Current exploration standard deviation.
    n_told : int
        Number of rollouts told so far.
    """

    def __init__(
        self,
        mean,
        sigma,
        n_best: int = 10,
        rng: np.random.Generator | None = None,
        decay: float = 1.0,
        noise_matrix=None,
        h: float | None = None,
        memory: int | None = None,
    ) -> None:
        m = np.array(mean, dtype=float)
        if m.ndim != 1 or m.size == 0 or not np.all(np.isfinite(m)):
            raise ValueError(f"PoWER mean must be a finite 1-D array with at least one value, got shape {m.shape}")
        s = np.broadcast_to(np.asarray(sigma, dtype=float), m.shape).copy() if np.ndim(sigma) == 0 else np.array(sigma, dtype=float)
        if s.shape != m.shape:
            raise ValueError(f"PoWER sigma must be a scalar or have shape {m.shape} like mean, got shape {s.shape}")
        if not np.all(np.isfinite(s)) or np.any(s < 0):
            raise ValueError(f"PoWER sigma must be finite and non-negative, got {s.tolist()}")
        if int(n_best) != n_best or n_best < 1:
            raise ValueError(f"PoWER n_best must be a positive integer, got {n_best!r}")
        if not (0.0 < decay <= 1.0):
            raise ValueError(f"PoWER decay must be in (0, 1], got {decay!r}")
        if rng is None or not isinstance(rng, np.random.Generator):
            raise ValueError("PoWER needs an explicit numpy.random.Generator as rng")
        if noise_matrix is not None:
            noise_matrix = np.array(noise_matrix, dtype=float)
            if noise_matrix.ndim != 2 or noise_matrix.shape[0] != m.size or noise_matrix.shape[1] == 0:
                raise ValueError(f"PoWER noise_matrix must have shape ({m.size}, m) with m >= 1, "
                                 f"got shape {noise_matrix.shape}")
            if not np.all(np.isfinite(noise_matrix)):
                raise ValueError("PoWER noise_matrix must be finite")
        if h is not None and not (np.isfinite(h) and h > 0):
            raise ValueError(f"PoWER h must be None or a positive number, got {h!r}")
        if memory is not None and (int(memory) != memory or memory < 1):
            raise ValueError(f"PoWER memory must be None or a positive integer (rollouts), got {memory!r}")
        self.h = None if h is None else float(h)
        self.memory = None if memory is None else int(memory)
        # With a memory: the last ``memory`` rollouts told, oldest first.
        self._recent: list[tuple[np.ndarray, float]] = []
        self.noise_matrix = noise_matrix
        self._mean = m
        self.sigma = s
        self.n_best = int(n_best)
        self.rng = rng
        self.decay = float(decay)
        self.n_told = 0
        # Kept rollouts sorted by decreasing reward; ties keep the earlier one first.
        self._thetas: list[np.ndarray] = []
        self._rewards: list[float] = []

    @property
    def mean(self) -> np.ndarray:
        """Current estimate of the parameters (a copy)."""
        return self._mean.copy()

    @property
    def dim(self) -> int:
        return self._mean.size

    @property
    def best(self) -> tuple[np.ndarray, float] | None:
        """``(theta, reward)`` of the highest-reward kept rollout (of all told, or of the last ``memory``), or None before any."""
        if not self._rewards:
            return None
        return self._thetas[0].copy(), self._rewards[0]

    @property
    def kept(self) -> tuple[np.ndarray, np.ndarray]:
        """The rollouts used in the update: thetas (k, n) and rewards (k,), best first."""
        if not self._rewards:
            return np.empty((0, self.dim)), np.empty(0)
        return np.array(self._thetas), np.array(self._rewards)

    def ask(self) -> np.ndarray:
        """Sample one exploratory parameter vector ``mean + sigma * N(0, I)`` (``mean + sigma * M N(0, I_m)``)."""
        if self.noise_matrix is None:
            return self._mean + self.sigma * self.rng.standard_normal(self.dim)
        return self._mean + self.sigma * (self.noise_matrix @ self.rng.standard_normal(self.noise_matrix.shape[1]))

    def tell(self, theta, reward: float) -> None:
        """Report the return of a rollout executed with ``theta`` and update the mean.

        ``theta`` need not come from :meth:`ask` (e.g. the initial rollout at the
        mean, or a sample clipped to bounds before execution): what was executed
        is what must be told.

        Raises
        ------
        ValueError
            If ``theta`` has the wrong shape or is not finite, or ``reward`` is
            negative or not finite (PoWER weights offsets by the returns, which
            must be non-negative).
        """
        th = np.array(theta, dtype=float)
        if th.shape != self._mean.shape or not np.all(np.isfinite(th)):
            raise ValueError(f"PoWER.tell needs a finite theta of shape {self._mean.shape}, got shape {th.shape}")
        r = float(reward)
        if not np.isfinite(r) or r < 0.0:
            raise ValueError(
                f"PoWER rewards must be finite and non-negative (it weights offsets by them), got {reward!r}"
            )
        if self.memory is None:
            pos = 0
            while pos < len(self._rewards) and self._rewards[pos] >= r:
                pos += 1
            self._thetas.insert(pos, th)
            self._rewards.insert(pos, r)
            del self._thetas[self.n_best :]
            del self._rewards[self.n_best :]
        else:
            self._recent = (self._recent + [(th, r)])[-self.memory :]
            # A stable sort by decreasing reward: of equal rewards the earlier rollout comes first.
            order = sorted(range(len(self._recent)), key=lambda i: -self._recent[i][1])[: self.n_best]
            self._thetas = [self._recent[i][0] for i in order]
            self._rewards = [self._recent[i][1] for i in order]
        self.n_told += 1
        self._update()
        self.sigma = self.sigma * self.decay

    def importance_weights(self) -> np.ndarray:
        """Weights of the kept rollouts in the update (best first): their rewards, or the exponentiated ones with ``h``."""
        rewards = np.array(self._rewards)
        if self.h is None or rewards.size == 0 or rewards.max() <= 0.0:
            return rewards
        span = rewards.max() - rewards.min()
        if span <= 0.0:
            return np.ones_like(rewards)
        return np.exp(-self.h * (rewards.max() - rewards) / span)

    def _update(self) -> None:
        weights = self.importance_weights()
        total = weights.sum()
        if total <= 0.0:
            return
        offsets = np.array(self._thetas) - self._mean
        self._mean = self._mean + weights @ offsets / total
