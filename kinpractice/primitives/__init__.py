"""Movement primitives: joint-space DMP, Cartesian DMP (position + unit quaternion), quaternion helpers.

Pure numpy/scipy; never imports ``sim``, ``tasks`` or pybullet. Quaternions are (w, x, y, z).

- :class:`DMP` -- joint-space DMP of the structured-exploration paper eqs. 2-5 (basis layout of the autoencoder paper);
  ``fit`` / ``rollout`` / ``step`` / ``to_vector`` / ``from_vector``; :func:`rollout_batch`
  rolls out a batch of flat vectors ``[w (DoF-major), tau, g]`` at once.
- :class:`CartesianDMP` -- the autoencoder paper eqs. 1-8 (Ude et al. 2014); ``to_vector`` is the
  164-long throw vector of the autoencoder paper eq. 11 for 25 basis functions;
  :func:`cartesian_rollout_batch` for batches.
- :mod:`kinpractice.primitives.quaternion` -- qmul, qconj, qlog, qexp, ... and the
  pybullet-order converters ``xyzw_from_wxyz`` / ``wxyz_from_xyzw``.
"""

from kinpractice.primitives._basis import basis_centers, basis_widths, forcing_features, phase
from kinpractice.primitives._cartesian_dmp import (
    CartesianDMP,
    CartesianDMPState,
    cartesian_rollout_batch,
    cartesian_vector_layout,
)
from kinpractice.primitives._dmp import DMP, DMPState, dmp_vector_layout, rollout_batch
from kinpractice.primitives._trajectory import (
    BatchTrajectory,
    CartesianBatchTrajectory,
    CartesianTrajectory,
    Trajectory,
)
from kinpractice.primitives.quaternion import (
    angular_velocities,
    check_unit_quaternions,
    matrix_from_quaternion,
    qangle,
    qconj,
    qexp,
    qinv,
    qlog,
    qmul,
    qnormalize,
    qrotate,
    qslerp,
    quaternion_continuous,
    quaternion_from_matrix,
    quaternion_from_rotvec,
    rotvec_from_quaternion,
    wxyz_from_xyzw,
    xyzw_from_wxyz,
)

__all__ = [
    "DMP",
    "DMPState",
    "rollout_batch",
    "dmp_vector_layout",
    "CartesianDMP",
    "CartesianDMPState",
    "cartesian_rollout_batch",
    "cartesian_vector_layout",
    "Trajectory",
    "BatchTrajectory",
    "CartesianTrajectory",
    "CartesianBatchTrajectory",
    "basis_centers",
    "basis_widths",
    "forcing_features",
    "phase",
    "angular_velocities",
    "check_unit_quaternions",
    "matrix_from_quaternion",
    "qangle",
    "qconj",
    "qexp",
    "qinv",
    "qlog",
    "qmul",
    "qnormalize",
    "qrotate",
    "qslerp",
    "quaternion_continuous",
    "quaternion_from_matrix",
    "quaternion_from_rotvec",
    "rotvec_from_quaternion",
    "wxyz_from_xyzw",
    "xyzw_from_wxyz",
]
