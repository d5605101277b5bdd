"""Generalization: query point -> DMP parameters (structured-exploration paper eq. 1).

:class:`GPRGeneralizer` (Gaussian process regression, Forte et al. 2012) and
:class:`LWRGeneralizer` (locally weighted regression, Ude et al. 2010) share
one scikit-learn style interface: ``fit(queries, dmps)``, ``predict(q) -> DMP``,
``predict_parameters(q)`` and ``predict_reference(q, dt) -> (DMP, Trajectory)``.
"""

from kinpractice.generalize._base import Generalizer
from kinpractice.generalize.gpr import GPRGeneralizer
from kinpractice.generalize.lwr import LWRGeneralizer

__all__ = ["Generalizer", "GPRGeneralizer", "LWRGeneralizer"]
