"""Throws to the first success with misses counted, and the paired comparison of two learners.

A learning run that never succeeds within its budget of K roll-outs is counted as
K + 1 roll-outs (a lower bound on what it would have needed), so a learner that
misses is never rewarded for it by dropping the run.

Two learners compared on the same runs (the same target and the same run seed in
both) give paired values a_i, b_i; the difference d_i = a_i - b_i has the mean
d_bar and the sample standard deviation s (ddof 1), and its 95 % confidence
interval is the Student-t interval

    d_bar +- t_{0.975, n-1} s / sqrt(n),

which treats the n runs as independent draws of target and seed. With censored
values (misses at K + 1) the interval is about the censored means, which is what
the table reports.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["censored_first_hits", "paired_difference"]


def censored_first_hits(first_hit: Sequence[int | None], budget: int) -> np.ndarray:
    """Roll-outs to the first success per run (1-based), a miss (None) counted as ``budget + 1``."""
    if isinstance(budget, bool) or int(budget) != budget or budget < 1:
        raise ValueError(f"budget must be a positive number of roll-outs, got {budget!r}")
    out = []
    for f in first_hit:
        if f is not None and not (1 <= int(f) <= budget):
            raise ValueError(f"a first success must lie in 1..{budget} (the budget), got {f!r}")
        out.append(budget + 1 if f is None else int(f))
    return np.array(out, dtype=float)


def paired_difference(a, b, confidence: float = 0.95) -> dict[str, Any]:
    """Mean of ``a - b`` over paired runs with its Student-t confidence interval (module docstring).

    Returns ``{"n", "mean", "std", "ci_low", "ci_high", "confidence", "method"}``; with one
    pair, or all differences equal, the interval is the point itself (no spread to estimate).
    """
    from scipy import stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0:
        raise ValueError(f"paired values must be two 1-D arrays of the same non-zero length, got {a.shape} "
                         f"and {b.shape}")
    if not (0.0 < confidence < 1.0):
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    d = a - b
    n = d.size
    mean = float(d.mean())
    std = float(d.std(ddof=1)) if n > 1 else 0.0
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1) * std / np.sqrt(n)) if n > 1 and std > 0 else 0.0
    return {"n": int(n), "mean": mean, "std": std, "ci_low": mean - half, "ci_high": mean + half,
            "confidence": float(confidence), "method": "Student-t interval of the paired differences"}
