"""The contract between learners and tasks.

The structured-exploration paper (section V): only the query space and the terminal reward are specific
to an action. A :class:`Task` is the one door into the simulator; ``learn``
and ``generalize`` see tasks only through this protocol and never import
``sim`` or ``pybullet``.

A Task must be picklable (plain configuration in attributes, no live pybullet
client), so that rollouts can run in worker processes: ``execute`` builds a
fresh world in the calling process for every rollout.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class QuerySpace:
    """Box-shaped query space: names, units and inclusive bounds per dimension."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        if not (len(self.units) == len(self.low) == len(self.high) == n) or n == 0:
            raise ValueError(
                f"QuerySpace needs equally many names, units, low and high bounds (got "
                f"{len(self.names)}, {len(self.units)}, {len(self.low)}, {len(self.high)})"
            )
        if any(lo >= hi for lo, hi in zip(self.low, self.high)):
            raise ValueError(f"QuerySpace bounds need low < high in every dimension, got {self.low} / {self.high}")

    @property
    def dim(self) -> int:
        return len(self.names)

    def validate(self, query: Any, *, tolerance: float = 1e-9) -> np.ndarray:
        """Return ``query`` as a float array of shape (dim,), or raise ValueError saying what is wrong."""
        q = np.asarray(query, dtype=float)
        if q.shape != (self.dim,):
            raise ValueError(
                f"query must have {self.dim} values ({', '.join(self.names)}), got shape {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            raise ValueError(f"query must be finite, got {q.tolist()}")
        low, high = np.asarray(self.low), np.asarray(self.high)
        bad = (q < low - tolerance) | (q > high + tolerance)
        if np.any(bad):
            parts = [
                f"{n}={v:g} {u} not in [{lo:g}, {hi:g}]"
                for n, u, v, lo, hi, b in zip(self.names, self.units, q, low, high, bad)
                if b
            ]
            raise ValueError("query outside the task's query space: " + "; ".join(parts))
        return q

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` queries drawn uniformly from the box, shape (n, dim)."""
        return rng.uniform(self.low, self.high, size=(n, self.dim))

    def normalize(self, queries: np.ndarray) -> np.ndarray:
        low, high = np.asarray(self.low), np.asarray(self.high)
        return (np.asarray(queries, dtype=float) - low) / (high - low)

    def denormalize(self, unit: np.ndarray) -> np.ndarray:
        low, high = np.asarray(self.low), np.asarray(self.high)
        return low + np.asarray(unit, dtype=float) * (high - low)


@dataclass
class Outcome:
    """What one rollout of a task gave.

    Attributes
    ----------
    reward : float
        Terminal reward R in [0, 1], computed from the sensor readings only.
    measurements : dict
        The readings R was computed from (e.g. ``glass_l`` from the scale) and
        the simulator's ground truth beside them (keys ending in ``_true``), so
        every run shows the sensor error.
    trajectory : dict
        The executed trajectory as arrays (at least ``t`` and ``q`` joint
        positions); tasks may add tool poses.
    failure : str or None
        Why the rollout broke (NaN state, joint limits, dropped tool...);
        ``None`` when it ran to the end. A failed rollout has ``reward == 0``.
    """

    reward: float
    measurements: dict[str, float] = field(default_factory=dict)
    trajectory: dict[str, np.ndarray] = field(default_factory=dict)
    failure: str | None = None

    @property
    def failed(self) -> bool:
        return self.failure is not None


@runtime_checkable
class Task(Protocol):
    """What every task offers (a protocol: no inheritance needed)."""

    name: str
    query_space: QuerySpace

    def execute(self, movement: Any, query: np.ndarray, seed: int = 0) -> Outcome:
        """One rollout of ``movement`` (a DMP or CartesianDMP) at ``query`` in a fresh world."""
        ...

    def demonstrate(self, query: np.ndarray, seed: int = 0) -> Any:
        """The scripted teacher guides the arm at ``query``; returns the recording."""
        ...


def load_queries_file(path, query_space: QuerySpace, check=None) -> np.ndarray:
    """Read queries from a JSON file holding a list of ``[q_1, ..., q_m]`` lists (task units).

    Every query is validated by ``check`` (a task's own check, e.g. one that
    also knows the bottle's capacity) or, when None, by ``query_space.validate``.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        It is not JSON, not a non-empty list of m-number lists, or a query is
        outside the task's query space (the message names the first bad one).
    """
    from kinpractice.userjson import read_json_file

    p = Path(path)
    data = read_json_file(p, "queries file")
    m = query_space.dim
    names = ", ".join(query_space.names)
    if not isinstance(data, list) or not data:
        raise ValueError(f"queries file {p} must hold a non-empty JSON list of [{names}] lists, "
                         f"got {_json_kind(data)}")
    out = []
    for i, row in enumerate(data):
        if (not isinstance(row, list) or len(row) != m
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row)):
            raise ValueError(f"queries file {p}: entry {i} is {_json_kind(row)}; expected a list of {m} numbers "
                             f"[{names}]")
        try:
            values = [float(v) for v in row]
        except OverflowError:
            raise ValueError(f"queries file {p}: entry {i} holds an integer too large for a float; expected "
                             f"{m} numbers [{names}] in the task's units") from None
        try:
            out.append((check or query_space.validate)(values))
        except ValueError as exc:
            raise ValueError(f"queries file {p}: entry {i}: {exc}") from None
    return np.array(out)


def _json_kind(value) -> str:
    """A short description of a JSON value for messages: the value itself when short, else its type and size."""
    text = json.dumps(value)
    if len(text) <= 80:
        return text
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    if isinstance(value, dict):
        return f"an object with {len(value)} keys"
    return f"a {type(value).__name__} ({text[:60]}...)"
