"""PoWER in the latent space of an autoencoder, and its parameter-space counterpart, as ask/tell searches.

The autoencoder paper, section 4, eq. 12: PoWER learns the latent code theta_l;
every rollout executes the movement decoded by h,

    theta'_{n+1} = h(theta_l_{n+1}).

:class:`PowerSearch` is one such learner in any space: :meth:`~PowerSearch.ask`
returns candidates in the searched space (the start point first, then PoWER
samples, clipped to the search box), :meth:`~PowerSearch.decode` turns them into
parameter vectors to execute, and :meth:`~PowerSearch.tell` reports their
rewards (and, optionally, what else the rollout measured). The parameter-space
search is the same object with the identity as decoder, so a comparison of the
two spaces differs only in the space searched. :func:`latent_search` and
:func:`parameter_search` build them; :func:`latent_power` and
:func:`parameter_power` run one search to the end on a reward function.

A *proposal* hook lets a reward system that says more than a number steer the
search: ``proposal(points (k, d), feedback (k,)) -> point or None`` sees every
told candidate with its feedback (e.g. the direction of a miss) and may name
the next point to try; each proposed point is tried once, when it changed,
instead of a PoWER sample (the sample is still drawn, so the generator's
stream does not depend on the proposals).

Bounding the latent search: the latent layer is tanh, so every code the
encoder produces lies in (-1, 1)^L and the decoder was only trained there;
outside it, h extrapolates. Each sample is clipped componentwise to
``bounds = (low, high)``. PoWER is told the clipped sample -- the one whose
reward was measured -- and its mean update is a reward-weighted average of told
samples (Kober & Peters 2011, eq. 10 with importance sampling over the best
rollouts), so the mean stays inside the box as well.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from kinpractice.learn.power import PoWER

__all__ = ["PowerSearch", "SearchHistory", "latent_search", "parameter_search", "latent_box", "latent_power",
           "parameter_power"]

Proposal = Callable[[np.ndarray, Sequence[Any]], "np.ndarray | None"]


def _bounds(bounds, dim: int) -> tuple[np.ndarray, np.ndarray] | None:
    if bounds is None:
        return None
    low, high = (np.broadcast_to(np.asarray(b, dtype=float), (dim,)).copy() for b in bounds)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
        raise ValueError(f"search bounds must be finite with low < high in all {dim} dimensions, got {low} / {high}")
    return low, high


class PowerSearch:
    """One PoWER learner as an ask/tell object over a searched space with a decoder.

    Parameters
    ----------
    start : array_like (d,)
        Start point in the searched space; the first candidate asked is the start
        itself when ``evaluate_start``.
    rng : numpy.random.Generator
        The only source of randomness (exploration noise).
    sigma : float or array_like (d,)
        Exploration scale (PoWER's ``sigma``).
    noise_matrix : array_like (d, m) or None
        Correlated exploration ``mean + sigma * M eps`` (PoWER's ``noise_matrix``).
    n_best, decay
        Passed to :class:`~kinpractice.learn.power.PoWER`.
    bounds : (low, high) or None
        Box every candidate is clipped to, in the searched space's units.
    decoder : callable or None
        Searched point (d,) -> parameter vector (D,); None: the identity.
    proposal : callable or None
        The proposal hook (module docstring).
    evaluate_start : bool
        Whether the first candidate is the start point (no sample drawn for it).
    space : str
        Name of the searched space, for records (``"latent"``, ``"parameter"``).
    """

    def __init__(self, start, *, rng: np.random.Generator, sigma=1.0, noise_matrix=None, n_best: int = 10,
                 decay: float = 1.0, bounds=None, decoder: Callable[[np.ndarray], np.ndarray] | None = None,
                 proposal: Proposal | None = None, evaluate_start: bool = True, space: str = "parameter") -> None:
        start = np.array(start, dtype=float)
        if start.ndim != 1 or not np.all(np.isfinite(start)):
            raise ValueError(f"start point must be a finite 1-D array, got shape {start.shape}")
        self.box = _bounds(bounds, start.size)
        if self.box is not None and (np.any(start < self.box[0]) or np.any(start > self.box[1])):
            raise ValueError(f"start point {start} lies outside the search bounds {self.box[0]} / {self.box[1]}")
        self.start = start
        self.power = PoWER(start, sigma, n_best=n_best, rng=rng, decay=decay, noise_matrix=noise_matrix)
        self.decoder = decoder
        self.proposal = proposal
        self.evaluate_start = bool(evaluate_start)
        self.space = str(space)
        self.points: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.feedback: list[Any] = []
        self.proposed: list[bool] = []
        self._asked_proposal: list[bool] = []
        self._last_proposal: np.ndarray | None = None

    @property
    def n_told(self) -> int:
        return self.power.n_told

    @property
    def dim(self) -> int:
        return self.start.size

    @property
    def mean(self) -> np.ndarray:
        """PoWER's current mean in the searched space (a copy)."""
        return self.power.mean

    def _propose(self) -> np.ndarray | None:
        if self.proposal is None or not self.points:
            return None
        prop = self.proposal(np.array(self.points), list(self.feedback))
        if prop is None:
            return None
        prop = np.asarray(prop, dtype=float)
        if prop.shape != (self.dim,) or not np.all(np.isfinite(prop)):
            raise ValueError(f"the proposal hook must return a finite point of shape ({self.dim},) or None, "
                             f"got shape {prop.shape}")
        if self._last_proposal is not None and np.allclose(prop, self._last_proposal):
            return None
        self._last_proposal = prop
        return prop

    def ask(self, n: int = 1) -> np.ndarray:
        """``n`` candidates (n, d) to execute next, clipped to the box.

        Before anything was told the first is the start point (when
        ``evaluate_start``); afterwards the first may be the proposal hook's point.
        """
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"ask needs a positive number of candidates, got {n!r}")
        out, self._asked_proposal = [], []
        for i in range(int(n)):
            proposed = False
            if i == 0 and self.n_told == 0 and self.evaluate_start:
                x = self.start.copy()
            else:
                x = self.power.ask()
                if i == 0:
                    prop = self._propose()
                    if prop is not None:
                        x, proposed = prop, True
            if self.box is not None:
                x = np.clip(x, self.box[0], self.box[1])
            out.append(x)
            self._asked_proposal.append(proposed)
        return np.array(out)

    def decode(self, candidates) -> np.ndarray:
        """Parameter vectors (n, D) of candidates (n, d) (decoded one at a time, so a batch changes no float)."""
        c = np.atleast_2d(np.asarray(candidates, dtype=float))
        if self.decoder is None:
            return c.copy()
        return np.array([np.asarray(self.decoder(x), dtype=float) for x in c])

    def tell(self, candidates, rewards, feedback=None) -> None:
        """Report the rewards (>= 0) of executed candidates (n, d), in the order they were executed.

        ``feedback`` (one entry per candidate, or None) is what the proposal hook sees
        beside each point, e.g. the measurements of the rollout (None for a failed one).
        """
        c = np.atleast_2d(np.asarray(candidates, dtype=float))
        r = np.atleast_1d(np.asarray(rewards, dtype=float))
        if c.shape[1] != self.dim or len(r) != len(c):
            raise ValueError(f"tell needs candidates (n, {self.dim}) and n rewards, got {c.shape} and {r.shape}")
        fb = [None] * len(c) if feedback is None else list(feedback)
        if len(fb) != len(c):
            raise ValueError(f"tell got {len(fb)} feedback entries for {len(c)} candidates")
        asked = self._asked_proposal + [False] * (len(c) - len(self._asked_proposal))
        for x, value, f, p in zip(c, r, fb, asked):
            self.power.tell(x, float(value))
            self.points.append(x.copy())
            self.rewards.append(float(value))
            self.feedback.append(f)
            self.proposed.append(bool(p))
        self._asked_proposal = []


def latent_box(model, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The latent training range of ``model`` widened by ``margin`` of its span on each side, cut to (-1, 1)."""
    low, high = model.latent_bounds
    span = high - low
    return np.maximum(low - margin * span, -1.0), np.minimum(high + margin * span, 1.0)


def latent_search(model, theta0, *, sigma_fraction: float, rng: np.random.Generator, margin: float = 0.1,
                  n_best: int = 3, decay: float = 1.0, proposal: Proposal | None = None) -> PowerSearch:
    """PoWER over the latent codes of ``model`` (an autoencoder), starting at the code of ``theta0``.

    The search box is :func:`latent_box` (``margin``), the exploration of each
    latent variable ``sigma_fraction`` of its training range; every candidate is
    decoded by ``model.decode`` into a parameter vector.
    """
    if not (np.isfinite(sigma_fraction) and sigma_fraction >= 0):
        raise ValueError(f"latent exploration must be a finite fraction >= 0, got {sigma_fraction!r}")
    low, high = model.latent_bounds
    box = latent_box(model, margin)
    x0 = np.clip(model.encode(np.asarray(theta0, dtype=float)), *box)
    return PowerSearch(x0, rng=rng, sigma=1.0, noise_matrix=np.diag(sigma_fraction * (high - low)), n_best=n_best,
                       decay=decay, bounds=box, decoder=model.decode, proposal=proposal, space="latent")


def parameter_search(theta0, noise_matrix, *, rng: np.random.Generator, n_best: int = 3, decay: float = 1.0,
                     proposal: Proposal | None = None) -> PowerSearch:
    """PoWER directly over the parameter vector, exploring ``theta + M eps`` with ``M = noise_matrix``."""
    return PowerSearch(np.asarray(theta0, dtype=float), rng=rng, sigma=1.0, noise_matrix=noise_matrix,
                       n_best=n_best, decay=decay, proposal=proposal, space="parameter")


@dataclass
class SearchHistory:
    """Record of one PoWER run.

    Attributes
    ----------
    space : str
        ``"latent"`` or ``"parameter"``.
    z : ndarray (n, d)
        Points executed in the searched space (latent codes, or parameter vectors).
    thetas : ndarray (n, D)
        Parameter vectors executed (decoded z).
    rewards : ndarray (n,)
        Reward of each rollout (non-negative).
    means : ndarray (n + 1, d)
        PoWER mean before the first rollout and after each ``tell``.
    successes : ndarray of bool (n,) or None
        Success predicate per rollout, if one was given.
    first_success : int or None
        0-based index of the first successful rollout (rollouts until first
        success = first_success + 1), None if none succeeded.
    """

    space: str
    z: np.ndarray
    thetas: np.ndarray
    rewards: np.ndarray
    means: np.ndarray
    successes: np.ndarray | None
    first_success: int | None

    def to_json(self) -> dict[str, Any]:
        return {
            "space": self.space,
            "rewards": self.rewards.tolist(),
            "z": self.z.tolist(),
            "means": self.means.tolist(),
            "successes": None if self.successes is None else self.successes.tolist(),
            "first_success": self.first_success,
        }


def _run(search: PowerSearch, evaluate, n_iterations, success, stop_on_success, progress) -> SearchHistory:
    if isinstance(n_iterations, bool) or int(n_iterations) != n_iterations or n_iterations < 1:
        raise ValueError(f"n_iterations must be a positive integer, got {n_iterations!r}")
    zs, thetas, rewards, means, succ = [], [], [], [search.mean], []
    first = None
    for it in range(int(n_iterations)):
        z = search.ask(1)
        theta = search.decode(z)[0]
        reward = float(evaluate(theta))
        if not np.isfinite(reward) or reward < 0:
            raise ValueError(f"evaluate must return a finite reward >= 0 (PoWER weights by it), got {reward!r}")
        search.tell(z, [reward])
        zs.append(z[0])
        thetas.append(theta)
        rewards.append(reward)
        means.append(search.mean)
        if success is not None:
            ok = bool(success(theta, reward))
            succ.append(ok)
            if ok and first is None:
                first = it
        if progress is not None:
            progress({"iteration": it, "n_iterations": int(n_iterations), "reward": reward,
                      "best_reward": max(rewards), "first_success": first})
        if stop_on_success and first is not None:
            break
    return SearchHistory(space=search.space, z=np.array(zs), thetas=np.array(thetas), rewards=np.array(rewards),
                         means=np.array(means), successes=np.array(succ, dtype=bool) if success is not None else None,
                         first_success=first)


def latent_power(
    decoder: Callable[[np.ndarray], np.ndarray],
    z0,
    evaluate: Callable[[np.ndarray], float],
    sigma,
    n_iterations: int,
    rng: np.random.Generator,
    *,
    bounds=(-1.0, 1.0),
    n_best: int = 10,
    decay: float = 1.0,
    success: Callable[[np.ndarray, float], bool] | None = None,
    evaluate_start: bool = True,
    stop_on_success: bool = False,
    progress: Callable[[dict[str, Any]], None] | None = None,
    proposal: Proposal | None = None,
) -> SearchHistory:
    """PoWER over latent codes z, executing theta = h(z) (the autoencoder paper, eq. 12), one rollout at a time.

    Parameters
    ----------
    decoder : callable
        h: latent code (L,) -> parameter vector (D,), e.g. ``Autoencoder.decode``.
    z0 : array_like (L,)
        Initial latent code, e.g. the encoding of a demonstration.
    evaluate : callable
        Parameter vector (D,) -> reward >= 0 (one rollout).
    sigma : float or array_like (L,)
        Exploration standard deviation in latent units.
    n_iterations : int
        Number of rollouts, the first at ``z0`` itself if ``evaluate_start``.
    rng : numpy.random.Generator
    bounds : (low, high) or None
        Box the samples are clipped to (see module docstring); default the tanh range [-1, 1].
    n_best, decay
        Passed to :class:`~kinpractice.learn.power.PoWER`.
    success : callable or None
        ``success(theta, reward) -> bool`` marks successful rollouts (e.g. ball in the basket).
    stop_on_success : bool
        End the run at the first success.
    proposal : callable or None
        The proposal hook of :class:`PowerSearch` (it sees no feedback here: only points).
    """
    search = PowerSearch(np.asarray(z0, dtype=float), rng=rng, sigma=sigma, n_best=n_best, decay=decay,
                         bounds=bounds, decoder=decoder, proposal=proposal, evaluate_start=evaluate_start,
                         space="latent")
    return _run(search, evaluate, n_iterations, success, stop_on_success, progress)


def parameter_power(
    theta0,
    evaluate: Callable[[np.ndarray], float],
    sigma,
    n_iterations: int,
    rng: np.random.Generator,
    *,
    bounds=None,
    n_best: int = 10,
    decay: float = 1.0,
    success: Callable[[np.ndarray, float], bool] | None = None,
    evaluate_start: bool = True,
    stop_on_success: bool = False,
    progress: Callable[[dict[str, Any]], None] | None = None,
    proposal: Proposal | None = None,
) -> SearchHistory:
    """PoWER directly on parameter vectors (the CDMP space of the autoencoder paper): :func:`latent_power` with h = identity.

    ``sigma`` is in parameter units (scalar or (D,)); ``bounds`` defaults to none.
    """
    search = PowerSearch(np.asarray(theta0, dtype=float), rng=rng, sigma=sigma, n_best=n_best, decay=decay,
                         bounds=bounds, proposal=proposal, evaluate_start=evaluate_start, space="parameter")
    return _run(search, evaluate, n_iterations, success, stop_on_success, progress)
