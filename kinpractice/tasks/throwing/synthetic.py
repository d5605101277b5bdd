"""A pure-numpy stand-in for the throwing task: a rigid spoon flicks a ball, drag-free flight.

For trying the autoencoder paper's pipeline (collection, autoencoder study,
latent learning) in seconds and in tests, without pybullet. It offers the same
interface as :class:`kinpractice.tasks.throwing.ThrowingTask`: query (distance m,
angle rad) of a basket on the floor, ``execute(movement, query, seed, reward)``
with the same measurement names and the same reward systems
(:mod:`kinpractice.tasks.throwing.rewards`), ``execute_vector`` for the
164-parameter throw vector, ``demonstrate`` returning an object with a fitted
``dmp``.

Model of one throw (the spoon is rigid, the ball leaves the cup at a fixed
time of the movement):

1. the Cartesian DMP of the spoon frame is rolled out at ``dt_s``;
2. the cup is the point ``c = p(t) + R(q(t)) r_cup`` with ``r_cup`` the cup
   offset in the spoon frame (metres);
3. the ball is released at ``t_r = release_fraction * tau`` with the cup's
   position and velocity (central difference), plus a placement noise drawn
   from the rollout seed (standard deviation ``release_noise_m_s`` on every
   velocity component, metres per second);
4. it flies without drag, ``z(t) = z_r + vz t - g t^2 / 2``, and lands where
   ``z = 0`` (the positive root); a hit is a landing within
   ``basket_radius_m`` of the basket centre.

The landing spot is a smooth nonlinear function of the position and
orientation forcing weights (through the release velocity), so the
pipeline's learning problem has the structure of the real one: many
parameters, few that matter, a 2-D outcome.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kinpractice.tasks.base import Outcome, QuerySpace

GRAVITY_M_S2 = 9.81
N_BASIS = 25
VECTOR_SIZE = 6 * N_BASIS + 14


@dataclass
class _Scene:
    basket_inner_radius_m: float = 0.15


@dataclass
class SyntheticDemonstration:
    """The demonstrated flick: samples (seconds, metres, w-first quaternions) and its fitted CDMP."""

    t_s: np.ndarray
    positions_m: np.ndarray
    quats_wxyz: np.ndarray
    dmp: object
    seed: int


@dataclass
class SyntheticThrowingTask:
    """Ballistic spoon throw in numpy (Task protocol; picklable plain configuration).

    Parameters
    ----------
    distance_range_m, angle_range_rad : (float, float)
        Query bounds: basket distance from the origin (metres) and direction
        (radians, 0 along +x, positive towards +y).
    cup_offset_m : (float, float, float)
        Cup position in the spoon frame, metres.
    release_fraction : float
        Release time as a fraction of tau.
    release_noise_m_s : float
        Standard deviation of the release-velocity noise per axis, m/s.
    dt_s : float
        Rollout step, seconds.
    demo_tau_s : float
        Duration of the demonstrated flick, seconds.
    """

    distance_range_m: tuple[float, float] = (0.2, 1.6)
    angle_range_rad: tuple[float, float] = (0.2, 1.3)
    cup_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.3)
    release_fraction: float = 0.45
    release_noise_m_s: float = 0.005
    dt_s: float = 0.01
    demo_tau_s: float = 0.7
    name: str = "throwing_synthetic"
    scene: _Scene = field(default_factory=_Scene)

    def __post_init__(self) -> None:
        self.query_space = QuerySpace(
            names=("distance", "angle"), units=("m", "rad"),
            low=(float(self.distance_range_m[0]), float(self.angle_range_rad[0])),
            high=(float(self.distance_range_m[1]), float(self.angle_range_rad[1])),
        )

    def target_xy(self, query) -> np.ndarray:
        """Basket centre (x, y), metres, of a (distance m, angle rad) query; ValueError outside the space."""
        d, a = self.query_space.validate(query)
        return np.array([d * np.cos(a), d * np.sin(a)])

    # ------------------------------------------------------------------ teacher
    def demonstrate(self, query=None, seed: int = 0) -> SyntheticDemonstration:
        """A minimum-jerk flick: the spoon pitches forward by 1.4 rad about the horizontal axis
        perpendicular to the heading 0.8 rad, while its base moves 5 cm forward; fitted as a CDMP."""
        from kinpractice.primitives import CartesianDMP
        from kinpractice.primitives.quaternion import qmul, quaternion_from_rotvec

        if query is not None:
            self.query_space.validate(query)
        t = np.arange(int(round(self.demo_tau_s / self.dt_s)) + 1) * self.dt_s
        flick = 0.65 * self.demo_tau_s
        u = np.clip(t / flick, 0.0, 1.0)
        s = 10 * u**3 - 15 * u**4 + 6 * u**5
        heading = 0.8
        forward = np.array([np.cos(heading), np.sin(heading), 0.0])
        lateral = np.array([-np.sin(heading), np.cos(heading), 0.0])
        positions = np.array([0.0, 0.0, 1.0]) + 0.05 * s[:, None] * forward
        # Spoon starts tilted back by 1.0 rad, ends 0.4 rad forward of vertical.
        pitch = -1.0 + 1.4 * s
        base = quaternion_from_rotvec(np.array([0.0, 0.0, heading]))
        quats = np.array([qmul(quaternion_from_rotvec(lateral * p), base) for p in pitch])
        dmp = CartesianDMP.fit(t, positions, quats, n_basis=N_BASIS)
        return SyntheticDemonstration(t_s=t, positions_m=positions, quats_wxyz=quats, dmp=dmp, seed=int(seed))

    # ------------------------------------------------------------------ rollouts
    def execute(self, movement, query, seed: int = 0, reward: str = "exact") -> Outcome:
        """One throw of ``movement`` (a CartesianDMP of the spoon frame) at ``query`` (see module docstring)."""
        from kinpractice.primitives.quaternion import qrotate
        from kinpractice.tasks.throwing import rewards as R

        target = self.target_xy(query)
        R.check_reward_system(reward)
        meas = {"target_x": float(target[0]), "target_y": float(target[1])}
        try:
            traj = movement.rollout(dt=self.dt_s)
        except (ValueError, FloatingPointError) as exc:
            return Outcome(0.0, meas, {}, failure=f"DMP rollout failed: {exc}")
        p, q, t = np.asarray(traj.positions), np.asarray(traj.quaternions), np.asarray(traj.t)
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            return Outcome(0.0, meas, {}, failure="DMP rollout produced NaN or inf")
        cup = p + qrotate(q, np.broadcast_to(np.asarray(self.cup_offset_m, dtype=float), p.shape))
        k = int(np.clip(round(self.release_fraction * (len(t) - 1)), 1, len(t) - 2))
        velocity = (cup[k + 1] - cup[k - 1]) / (t[k + 1] - t[k - 1])
        velocity = velocity + self.release_noise_m_s * np.random.default_rng(seed).standard_normal(3)
        z0, vz = cup[k, 2], velocity[2]
        trajectory = {"t": t, "tool_pos": p, "tool_quat": q}
        if z0 <= 0:
            return Outcome(0.0, meas, trajectory, failure=f"release point below the floor (z = {z0:.3f} m)")
        flight = (vz + np.sqrt(vz * vz + 2 * GRAVITY_M_S2 * z0)) / GRAVITY_M_S2
        landing = cup[k, :2] + velocity[:2] * flight
        down, lat = R.landing_errors(landing, target)
        error = float(np.hypot(down, lat))
        hit = error < self.scene.basket_inner_radius_m
        sg = R.signed_grade(down, lat, hit, self.scene.basket_inner_radius_m)
        meas.update(landing_x=float(landing[0]), landing_y=float(landing[1]), landing_z=0.0,
                    downrange_error_m=down, lateral_error_m=lat, error_m=error, hit=float(hit),
                    grade=float(sg.grade), downrange_direction=float(sg.downrange_direction),
                    lateral_direction=float(sg.lateral_direction), release_t=float(t[k]),
                    release_speed_m_s=float(np.linalg.norm(velocity)), flight_time_s=float(flight))
        value = R.reward_for(reward, down, lat, hit, self.scene.basket_inner_radius_m)
        return Outcome(float(value), meas, trajectory, failure=None)

    def execute_vector(self, theta, query, seed: int = 0, reward: str = "exact", tau: float | None = None) -> Outcome:
        """:meth:`execute` of ``CartesianDMP.from_vector(theta, tau)`` (tau: the demonstration's by default)."""
        from kinpractice.primitives import CartesianDMP

        theta = np.asarray(theta, dtype=float)
        if theta.shape != (VECTOR_SIZE,):
            raise ValueError(f"theta must be the {VECTOR_SIZE}-parameter throw vector, got shape {theta.shape}")
        if not np.all(np.isfinite(theta)):
            return Outcome(0.0, {}, {}, failure="parameter vector contains NaN or inf")
        dmp = CartesianDMP.from_vector(theta, self.demo_tau_s if tau is None else float(tau))
        return self.execute(dmp, query, seed=seed, reward=reward)
