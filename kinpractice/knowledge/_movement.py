"""One example movement (M_i, q_i) of the knowledge database.

The structured-exploration paper (section II) generalizes from a database of pairs: a query point q_i
that describes the situation (glass position, bottle volume, throw target)
and the movement M_i (DMP weights, duration, goal) that solved the task
there. :class:`Movement` is that pair plus what is needed to trust and reuse
it later: the raw recording it was fitted to, how it was obtained, the
terminal reward R and the sensor readings R was computed from, and the seed
of the rollout.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: How a movement entered the database: taught by the (scripted) teacher,
#: found by practice (structured-exploration paper database expansion), or one roll-out kept for
#: studies such as the autoencoder of the autoencoder paper.
SOURCES = ("demonstration", "practice", "rollout")


def to_json_value(value: Any, what: str) -> Any:
    """Return ``value`` as plain JSON data (dict/list/str/float/int/bool/None).

    Numpy arrays become (nested) lists and numpy scalars Python numbers, so
    a DMP layout holding ``y0`` as an array can be stored as it is; reading it
    back gives lists. Anything JSON cannot hold exactly is refused with the
    path of the offending entry: non-string dict keys (JSON would silently
    turn ``1`` into ``"1"``), NaN/inf (not JSON), and arbitrary objects.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{what} is {v}; JSON holds only finite numbers (use None for a missing value)")
        return v
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise ValueError(f"{what} is an object array; only numeric arrays can be stored as JSON")
        return to_json_value(value.tolist(), what)
    if isinstance(value, dict):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise ValueError(f"{what} has the key {key!r} of type {type(key).__name__}; JSON keys must be str")
            out[key] = to_json_value(item, f"{what}[{key!r}]")
        return out
    if isinstance(value, (list, tuple)):
        return [to_json_value(item, f"{what}[{i}]") for i, item in enumerate(value)]
    raise ValueError(
        f"{what} holds a {type(value).__name__} ({value!r:.60}); expected JSON data "
        "(dict with str keys, list, str, number, bool, None or a numeric numpy array)"
    )


def dumps_json(value: Any, what: str) -> str:
    """``to_json_value`` then strict ``json.dumps`` (no NaN, keys as given)."""
    return json.dumps(to_json_value(value, what), allow_nan=False, ensure_ascii=False)


def _finite_vector(value: Any, what: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a 1-D array of real numbers: {exc}") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{what} must be a non-empty 1-D array, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.flatnonzero(bad)
        raise ValueError(
            f"{what} must be finite, but entries {idx[:10].tolist()} are {arr[idx[:10]].tolist()}"
        )
    return arr


@dataclass(eq=False)
class Movement:
    """An example movement M_i at query point q_i, as stored in the knowledge database.

    Parameters
    ----------
    task : str
        Name of the task the movement solves (``Task.name``), e.g. ``"pouring"``.
    query : array (m,)
        The query point q_i in the task's query space units (metres, litres...).
    parameters : array (P,)
        The flat parameter vector of the fitted movement primitive (weights,
        goal, duration...), what the generalizers regress on.
    layout : dict
        JSON data saying how to read ``parameters`` back into a primitive,
        e.g. ``{"kind": "dmp", "n_basis": 20, "dof": 7, "alpha_z": 48}``.
    trajectory : dict of str -> array
        The raw recording the primitive was fitted to or that the rollout
        executed (``t`` in seconds, ``q`` in radians, tool poses...). Arrays of
        any shape with a numeric or bool dtype; their dtype is kept.
    source : str
        One of :data:`SOURCES`.
    reward : float or None
        Terminal reward R in [0, 1] of the movement, if it was executed.
    measurements : dict of str -> float or None
        Readings R was computed from (litres, kilograms...), stored as float.
    seed : int or None
        Seed of the rollout or demonstration that produced the movement.
    extra : dict
        Free JSON data: throw target, experiment name, failure reason...
    created : float or None
        Unix time in seconds; set by ``KnowledgeBase.add`` when ``None``.
    id : int or None
        Assigned by the database; ignored by ``add``.

    Notes
    -----
    Arrays are copied and checked on construction: ``query`` and
    ``parameters`` become float64 and must be finite; trajectory arrays must
    not hold Python objects (they are stored with ``np.save`` and read with
    ``allow_pickle=False``).
    """

    task: str
    query: np.ndarray
    parameters: np.ndarray
    layout: dict = field(default_factory=dict)
    trajectory: dict = field(default_factory=dict)
    source: str = "demonstration"
    reward: float | None = None
    measurements: dict = field(default_factory=dict)
    seed: int | None = None
    extra: dict = field(default_factory=dict)
    created: float | None = None
    id: int | None = None

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Normalize the fields in place, or raise ValueError saying which field is wrong and why."""
        if not isinstance(self.task, str) or not self.task.strip():
            raise ValueError(f"Movement.task must be a non-empty str, got {self.task!r}")
        self.query = _finite_vector(self.query, f"query of a {self.task!r} movement")
        self.parameters = _finite_vector(self.parameters, f"parameters of a {self.task!r} movement")
        if not isinstance(self.layout, dict):
            raise ValueError(f"Movement.layout must be a dict of JSON data, got {type(self.layout).__name__}")
        self.layout = to_json_value(self.layout, "Movement.layout")
        if not isinstance(self.extra, dict):
            raise ValueError(f"Movement.extra must be a dict of JSON data, got {type(self.extra).__name__}")
        self.extra = to_json_value(self.extra, "Movement.extra")
        if self.source not in SOURCES:
            raise ValueError(f"Movement.source must be one of {', '.join(SOURCES)}; got {self.source!r}")
        if self.reward is not None:
            if isinstance(self.reward, (bool, np.bool_)) or not isinstance(self.reward, numbers.Real):
                raise ValueError(f"Movement.reward must be a real number or None, got {self.reward!r}")
            self.reward = float(self.reward)
            if not math.isfinite(self.reward):
                raise ValueError(f"Movement.reward must be finite, got {self.reward}")
        self.measurements = self._checked_measurements(self.measurements)
        self.trajectory = self._checked_trajectory(self.trajectory)
        if self.seed is not None:
            if isinstance(self.seed, (bool, np.bool_)) or not isinstance(self.seed, numbers.Integral):
                raise ValueError(f"Movement.seed must be an int or None, got {self.seed!r}")
            self.seed = int(self.seed)
        if self.created is not None:
            created = float(self.created)
            if not math.isfinite(created):
                raise ValueError(f"Movement.created must be a finite unix time in seconds, got {self.created!r}")
            self.created = created
        if self.id is not None:
            self.id = int(self.id)

    @staticmethod
    def _checked_measurements(measurements: Any) -> dict:
        if not isinstance(measurements, dict):
            raise ValueError(f"Movement.measurements must be a dict of str -> float, got {type(measurements).__name__}")
        out: dict[str, float | None] = {}
        for key, value in measurements.items():
            if not isinstance(key, str):
                raise ValueError(f"Movement.measurements keys must be str, got {key!r}")
            if value is None:
                out[key] = None
                continue
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise ValueError(f"measurement {key!r} must be a real number or None, got {value!r}")
            v = float(value)
            if not math.isfinite(v):
                raise ValueError(f"measurement {key!r} is {v}; store None for a missing reading")
            out[key] = v
        return out

    @staticmethod
    def _checked_trajectory(trajectory: Any) -> dict:
        if not isinstance(trajectory, dict):
            raise ValueError(f"Movement.trajectory must be a dict of str -> array, got {type(trajectory).__name__}")
        out: dict[str, np.ndarray] = {}
        for name, value in trajectory.items():
            if not isinstance(name, str) or not name:
                raise ValueError(f"Movement.trajectory names must be non-empty str, got {name!r}")
            arr = np.array(value)
            if arr.dtype.kind not in "biufc":
                raise ValueError(
                    f"trajectory array {name!r} has dtype {arr.dtype}; expected a numeric or bool array"
                )
            out[name] = arr
        return out

    @classmethod
    def from_outcome(
        cls,
        task: str,
        query: Any,
        parameters: Any,
        layout: dict,
        outcome: Any,
        *,
        source: str = "rollout",
        seed: int | None = None,
        extra: dict | None = None,
    ) -> "Movement":
        """The movement that produced ``outcome`` (a ``kinpractice.tasks.base.Outcome``).

        Reward, measurements and executed trajectory come from the outcome; its
        failure reason, if any, is kept as ``extra["failure"]``.
        """
        extra = dict(extra or {})
        if getattr(outcome, "failure", None) is not None:
            extra["failure"] = str(outcome.failure)
        return cls(
            task=task,
            query=query,
            parameters=parameters,
            layout=layout,
            trajectory=dict(outcome.trajectory),
            source=source,
            reward=outcome.reward,
            measurements=dict(outcome.measurements),
            seed=seed,
            extra=extra,
        )

    @property
    def query_dim(self) -> int:
        return int(self.query.shape[0])

    def same_as(self, other: "Movement", *, compare_id: bool = True) -> bool:
        """True when every field of ``other`` is identical (arrays bit for bit, dtypes and shapes too).

        Bitwise, not ``==``: -0.0 differs from 0.0 and a NaN equals the same NaN,
        which is what "stored exactly" means.
        """

        def same_array(a: np.ndarray, b: np.ndarray) -> bool:
            return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()

        return (
            self.task == other.task
            and same_array(self.query, other.query)
            and same_array(self.parameters, other.parameters)
            and self.layout == other.layout
            and list(self.trajectory) == list(other.trajectory)
            and all(same_array(self.trajectory[k], other.trajectory[k]) for k in self.trajectory)
            and self.source == other.source
            and self.reward == other.reward
            and self.measurements == other.measurements
            and self.seed == other.seed
            and self.extra == other.extra
            and self.created == other.created
            and (not compare_id or self.id == other.id)
        )
