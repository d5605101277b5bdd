"""Shared fit/predict machinery of the generalizers (structured-exploration paper eq. 1).

A generalizer learns the map ``G: q -> [w, tau, g]`` from example pairs
``(M_i, q_i)``. It regresses the flat DMP parameter vector
(``DMP.to_vector()``, layout ``[w (DoF-major, N*dof), tau, g (dof)]``) and, beside
it, the start position ``y0``: eq. 1 leaves ``y0`` out because in the structured-exploration paper every
demonstration starts from the same posture; when the examples start from
different postures, the start is generalized like the other parameters (and is
reproduced unchanged when all examples share it).

Subclasses implement ``_fit_rows(X, Y)`` and ``_predict_rows(X) -> Y`` on
validated arrays; the scikit-learn conventions hold: hyperparameters in the
constructor, learned state in attributes ending in ``_``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Sequence

import numpy as np

from kinpractice.primitives import DMP

__all__ = ["Generalizer"]


class Generalizer(ABC):
    """Base class: validation, duplicate handling and DMP assembly.

    Attributes (after ``fit``)
    --------------------------
    queries_ : ndarray (S, m)
        The distinct training queries.
    parameters_ : ndarray (S, P)
        Their DMP parameter vectors ``[w, tau, g]``.
    starts_ : ndarray (S, dof)
        Their start positions ``y0`` (radians for joint DMPs).
    n_basis_, dof_ : int
        Shape of the DMPs (all examples must agree).
    template_ : DMP
        The first example, whose constants (alpha_z, beta_z, alpha_x) the
        predicted DMPs share.
    """

    def _min_examples(self, m: int) -> int:
        """Fewest distinct examples the method can fit with a query of dimension m."""
        return 2

    #: Relative tolerance under which two queries count as the same point.
    duplicate_tolerance: float = 1e-9

    def fit(self, queries, movements: Sequence[DMP]) -> "Generalizer":
        """Learn ``G`` from example movements (DMPs) and their queries.

        Parameters
        ----------
        queries : array_like, shape (S, m)
            Query points ``q_i`` (task units, e.g. metres and litres).
        movements : sequence of DMP, length S
            The example movements ``M_i``, all with the same number of basis
            functions and DoFs.

        Raises
        ------
        ValueError
            Mismatched lengths, non-finite values, DMPs of different shapes,
            fewer distinct examples than the method needs, or one query with
            two different movements.
        """
        movements = list(movements)
        if not movements:
            raise ValueError("fit needs at least one example movement, got none")
        first = movements[0]
        for i, mv in enumerate(movements):
            if not isinstance(mv, DMP):
                raise ValueError(f"movement {i} is a {type(mv).__name__}; expected a kinpractice.primitives.DMP")
            if (mv.n_basis, mv.dof) != (first.n_basis, first.dof):
                raise ValueError(
                    f"movement {i} has {mv.n_basis} basis functions x {mv.dof} DoF, but movement 0 has "
                    f"{first.n_basis} x {first.dof}; all examples must have the same shape"
                )
        params = np.array([mv.to_vector() for mv in movements], dtype=float)
        starts = np.array([np.atleast_1d(mv.y0) for mv in movements], dtype=float)
        return self.fit_parameters(queries, params, starts, template=first)

    def fit_parameters(self, queries, parameters, starts, template: DMP) -> "Generalizer":
        """Learn ``G`` from parameter vectors ``[w, tau, g]`` (S, P) and starts ``y0`` (S, dof).

        ``template`` gives the DMP shape and constants the vectors are read with.
        """
        if not isinstance(template, DMP):
            raise ValueError(f"template must be a kinpractice.primitives.DMP, got {type(template).__name__}")
        q = np.array(queries, dtype=float)
        if q.ndim == 1:
            q = q[:, None]
        p = np.array(parameters, dtype=float)
        y0 = np.array(starts, dtype=float)
        if q.ndim != 2 or q.shape[1] == 0:
            raise ValueError(f"queries must have shape (S, m), got {np.shape(queries)}")
        n_params = DMP.vector_layout(template.n_basis, template.dof)["goal"].stop
        if p.ndim != 2 or p.shape != (q.shape[0], n_params):
            raise ValueError(
                f"parameters must have shape (S={q.shape[0]}, {n_params}) for {template.n_basis} basis "
                f"functions x {template.dof} DoF, got {p.shape}"
            )
        if y0.shape != (q.shape[0], template.dof):
            raise ValueError(f"starts must have shape ({q.shape[0]}, {template.dof}), got {y0.shape}")
        for name, arr in (("queries", q), ("parameters", p), ("starts", y0)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite")
        rows = np.hstack([p, y0])
        q, rows = self._merge_duplicates(q, rows)
        need = self._min_examples(q.shape[1])
        if q.shape[0] < need:
            raise ValueError(
                f"{type(self).__name__} needs at least {need} examples at distinct queries for a "
                f"{q.shape[1]}-D query space, got {q.shape[0]}"
            )
        self.queries_ = q
        self.parameters_ = rows[:, :n_params]
        self.starts_ = rows[:, n_params:]
        self.n_basis_ = int(template.n_basis)
        self.dof_ = int(template.dof)
        self.template_ = template
        self.n_features_in_ = q.shape[1]
        self._fit_rows(q, rows)
        return self

    def _merge_duplicates(self, q: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        span = np.ptp(q, axis=0)
        scale = np.where(span > 0, span, 1.0)
        keep: list[int] = []
        for i in range(q.shape[0]):
            same = [j for j in keep if np.all(np.abs(q[i] - q[j]) <= self.duplicate_tolerance * scale)]
            if not same:
                keep.append(i)
                continue
            j = same[0]
            tol = 1e-9 * (1.0 + np.abs(rows[j]))
            if np.any(np.abs(rows[i] - rows[j]) > tol):
                raise ValueError(
                    f"examples {j} and {i} have the same query {q[i].tolist()} but different movements; "
                    "a generalizer needs one movement per query (remove or merge one of them)"
                )
        return q[keep], rows[keep]

    def _check_fitted(self) -> None:
        if not hasattr(self, "queries_"):
            raise ValueError(f"this {type(self).__name__} is not fitted yet; call fit(queries, movements) first")

    def _validate_queries(self, queries) -> tuple[np.ndarray, bool]:
        self._check_fitted()
        q = np.array(queries, dtype=float)
        single = q.ndim <= 1
        q = np.atleast_2d(q) if q.ndim == 1 else (q.reshape(1, 1) if q.ndim == 0 else q)
        if q.ndim != 2 or q.shape[1] != self.n_features_in_:
            raise ValueError(
                f"query must have {self.n_features_in_} values (the dimension of the training queries), "
                f"got shape {np.shape(queries)}"
            )
        if not np.all(np.isfinite(q)):
            raise ValueError(f"query must be finite, got {q.tolist()}")
        return q, single

    def predict_parameters(self, queries) -> tuple[np.ndarray, np.ndarray]:
        """Predicted ``[w, tau, g]`` vectors and starts ``y0`` for one query (m,) or many (n, m).

        Returns arrays of shape (P,) and (dof,) for one query, (n, P) and (n, dof) for many.
        """
        q, single = self._validate_queries(queries)
        rows = np.asarray(self._predict_rows(q), dtype=float).reshape(q.shape[0], -1)
        n_params = self.parameters_.shape[1]
        params, starts = rows[:, :n_params], rows[:, n_params:]
        return (params[0], starts[0]) if single else (params, starts)

    def relative_std(self, queries) -> np.ndarray | None:
        """Predictive standard deviation of ``G`` at the queries over its prior one, in [0, 1]; None if the method has none.

        Near 0 at a training query, 1 far from every one. A method without a
        predictive distribution (LWR) returns None.
        """
        self._check_fitted()
        return None

    def predict(self, query) -> DMP:
        """The DMP ``G(q)`` (structured-exploration paper eq. 1) for one query of shape (m,).

        Raises
        ------
        ValueError
            If the query has the wrong dimension, or the predicted duration is
            not positive (a query far outside the examples).
        """
        q = np.asarray(query, dtype=float)
        if q.ndim > 1:
            raise ValueError(f"predict takes one query of shape ({self.n_features_in_},), got shape {q.shape}")
        params, start = self.predict_parameters(q)
        return self.to_dmp(params, start)

    def to_dmp(self, parameters, start) -> DMP:
        """A DMP from a ``[w, tau, g]`` vector and start, with the template's constants."""
        self._check_fitted()
        tau = float(np.asarray(parameters, dtype=float)[self.n_basis_ * self.dof_])
        if not tau > 0:
            raise ValueError(
                f"the predicted duration tau = {tau:g} s is not positive; the query is too far outside "
                f"the training queries (range {self.queries_.min(axis=0).tolist()} to {self.queries_.max(axis=0).tolist()})"
            )
        return DMP.from_vector(np.asarray(parameters, dtype=float), np.asarray(start, dtype=float), self.n_basis_,
                               **self._constants())

    def _constants(self) -> dict:
        t = self.template_
        return {"alpha_z": t.alpha_z, "beta_z": t.beta_z, "alpha_x": t.alpha_x}

    def predict_reference(self, query, dt: float):
        """``G(q)`` and its rollout ``y~`` over ``[0, tau]`` with step ``dt`` seconds (the reference of the structured-exploration paper eq. 6).

        Returns
        -------
        (DMP, Trajectory)
        """
        dmp = self.predict(query)
        return dmp, dmp.rollout(dt, dmp.tau)

    @abstractmethod
    def _fit_rows(self, X: np.ndarray, Y: np.ndarray) -> None:
        """Learn from validated training rows: queries X (S, m) in task units, outputs Y (S, P + dof)."""

    @abstractmethod
    def _predict_rows(self, X: np.ndarray) -> np.ndarray:
        """Outputs (n, P + dof) for queries X (n, m)."""
