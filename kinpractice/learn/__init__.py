"""Learning: PoWER, PI^2, the structured search of the structured-exploration paper and database expansion.

Task-agnostic: everything here talks to a Task (``kinpractice.tasks.base``)
through ``query_space`` and ``execute(movement, query, seed) -> Outcome``
and never imports ``sim``, ``tasks`` implementations or pybullet.

The names below are imported on first use (PEP 562), so that
``from kinpractice.learn.power import PoWER`` stays light: it does not pull in
scikit-learn, SQLite or the primitives.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "BACKENDS": "backends",
    "ProcessPoolBackend": "backends",
    "RayBackend": "backends",
    "SerialBackend": "backends",
    "make_backend": "backends",
    "rollout_seed": "backends",
    "ExpansionProgress": "expansion",
    "ExpansionResult": "expansion",
    "design_queries": "expansion",
    "dmp_from_movement": "expansion",
    "dmp_layout": "expansion",
    "expand_database": "expansion",
    "fit_generalizer": "expansion",
    "PI2": "pi2",
    "phase_basis": "pi2",
    "PoWER": "power",
    "SearchResult": "structured",
    "StructuredSearchConfig": "structured",
    "structured_search": "structured",
    "trajectory_costs": "structured",
    "mean_squared_jerk": "structured",
    "ACCEPTANCE_MODES": "structured",
    "planned_design": "expansion",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'kinpractice.learn' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"kinpractice.learn.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
