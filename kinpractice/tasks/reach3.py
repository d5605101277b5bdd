"""``reach3``: a cheap synthetic task with a 3-D query, for trying the pipelines in seconds (one module).

``reach3``: a planar 3-link arm (link lengths 0.45, 0.35 and 0.15 m, joints
about the y axis, the arm moving in the x-z plane) runs a 3-DoF joint DMP.
The query ``(x, z, phi)`` is the target of the hand (metres) and its final
pitch (radians). Like pouring it has two error measures, here the hand's
distance ``d`` from the target point and its pitch error ``e``; the terminal
reward falls linearly with both, as the structured-exploration paper's eq. 7 does with the filling
error and the spill::

    R = clip(1 - d / 0.1 m - |e| / 0.3 rad, 0, 1)

computed from "sensor" readings with 1 mm and 0.005 rad Gaussian noise drawn
from the rollout seed; the noise-free values are reported beside them
(``*_true``). The teacher moves from a fixed start posture to the inverse
kinematics solution along a minimum-jerk path with a query-dependent bow and
a small tremor, in a query-dependent time, so generalizing from the 8 corner
demonstrations leaves centimetre errors that practice can remove. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from kinpractice.tasks.base import Outcome, QuerySpace
from kinpractice.tasks.spec import TaskSpec

__all__ = ["Reach3Task", "Reach3Spec", "Reach3Experiment", "planar_fk", "planar_ik"]

LINKS_M = np.array([0.45, 0.35, 0.15])
Y_START = np.array([-0.4, 1.6, 0.6])


def planar_fk(y) -> np.ndarray:
    """Hand position (..., 3) in metres (x, 0, z) and pitch for joint angles y (..., 3), radians.

    Returns an array (..., 4): x, y (always 0), z (metres) and pitch (radians).
    """
    y = np.asarray(y, dtype=float)
    a = np.cumsum(y, axis=-1)
    x = np.sum(LINKS_M * np.cos(a), axis=-1)
    z = np.sum(LINKS_M * np.sin(a), axis=-1)
    return np.stack([x, np.zeros_like(x), z, a[..., 2]], axis=-1)


def planar_ik(x: float, z: float, phi: float) -> np.ndarray:
    """Joint angles (radians, elbow down) that put the hand at (x, z) metres with pitch phi radians."""
    l1, l2, l3 = LINKS_M
    wx, wz = x - l3 * np.cos(phi), z - l3 * np.sin(phi)
    c2 = (wx * wx + wz * wz - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if abs(c2) > 1.0:
        raise ValueError(f"target ({x:g}, {z:g}) m with pitch {phi:g} rad is out of reach of the planar arm")
    q2 = np.arccos(c2)
    q1 = np.arctan2(wz, wx) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.array([q1, q2, phi - q1 - q2])


class Reach3Task:
    """The synthetic ``reach3`` task (see the module docstring). Picklable, stateless."""

    name = "reach3"
    query_space = QuerySpace(("x", "z", "phi"), ("m", "m", "rad"), (0.35, 0.1, -0.5), (0.65, 0.4, 0.5))
    distance_scale_m = 0.1
    angle_scale_rad = 0.3
    distance_noise_m = 0.001
    angle_noise_rad = 0.005

    def demonstrate(self, query, seed: int = 0) -> dict:
        """The teacher's recording at ``query``: ``{"t": (T,) s, "q": (T, 3) rad}`` at 100 Hz."""
        q = self.query_space.validate(query)
        rng = np.random.default_rng(seed)
        duration = 0.8 + 0.6 * (q[0] - 0.35) + 0.3 * q[2] ** 2
        t = np.linspace(0.0, duration, int(round(duration * 100)) + 1)
        s = t / duration
        mj = 10 * s**3 - 15 * s**4 + 6 * s**5
        bow = np.sin(np.pi * s)[:, None] * np.array([0.4 * q[1], -0.3 + 0.2 * q[2], 0.25 * q[0]])
        goal = planar_ik(*q)
        tremor = 0.002 * np.sin(2 * np.pi * 8.0 * t + rng.uniform(0, 2 * np.pi, 3)[:, None]).T
        y = Y_START + (goal - Y_START) * mj[:, None] + bow + tremor * np.sin(np.pi * s)[:, None]
        return {"t": t, "q": y}

    def execute(self, movement, query, seed: int = 0) -> Outcome:
        """Roll ``movement`` out at 100 Hz and rate the final hand pose against ``query``."""
        q = self.query_space.validate(query)
        tr = movement.rollout(0.01, movement.tau)
        hand = planar_fk(tr.y[-1])
        d_true = float(np.hypot(hand[0] - q[0], hand[2] - q[1]))
        e_true = float(hand[3] - q[2])
        rng = np.random.default_rng(seed)
        d = abs(d_true + rng.normal(0.0, self.distance_noise_m))
        e = e_true + rng.normal(0.0, self.angle_noise_rad)
        reward = float(np.clip(1.0 - d / self.distance_scale_m - abs(e) / self.angle_scale_rad, 0.0, 1.0))
        return Outcome(
            reward=reward,
            measurements={"distance_m": d, "pitch_error_rad": e, "distance_m_true": d_true,
                          "pitch_error_rad_true": e_true},
            trajectory={"t": tr.t, "q": tr.y},
        )


class Reach3Spec(TaskSpec):
    """The experiment facts of :class:`Reach3Task`: 8 corner demonstrations, 10 basis functions."""

    name = "reach3"
    description = "synthetic planar 3-link reaching (numpy only; seconds per run)"
    metric_units = {"distance_m": "m", "pitch_error_rad": "rad"}
    n_basis = 10

    def make_task(self) -> Reach3Task:
        return Reach3Task()

    def demonstration_queries(self, task) -> np.ndarray:
        s = task.query_space
        return np.array([[x, z, p] for x in (s.low[0], s.high[0]) for z in (s.low[1], s.high[1])
                         for p in (s.low[2], s.high[2])])

    def demonstrate(self, task, query, seed: int):
        from kinpractice.knowledge import Movement
        from kinpractice.learn import dmp_layout
        from kinpractice.primitives import DMP

        rec = task.demonstrate(query, seed=seed)
        dmp = DMP.fit(rec["t"], rec["q"], n_basis=self.n_basis)
        return Movement(task.name, query, dmp.to_vector(), layout=dmp_layout(dmp), trajectory=rec,
                        source="demonstration", seed=int(seed))

    def metrics(self, outcome) -> dict[str, float]:
        m = outcome.measurements
        return {"distance_m": float(m["distance_m"]), "pitch_error_rad": abs(float(m["pitch_error_rad"]))}

    def cartesian_path(self, q):
        return planar_fk(q)[..., :3]

    def search_config(self, **overrides):
        from kinpractice.learn import StructuredSearchConfig

        return StructuredSearchConfig(**{"threshold": 0.85, **overrides})

    def latent_setup(self, task):
        """The autoencoder paper's pipeline on ``reach3`` (:func:`reach3_latent_setup`)."""
        return reach3_latent_setup(task)


def reach3_latent_setup(task=None):
    """``reach3`` through the generic joint-DMP setup (:func:`kinpractice.latent.joint_dmp.joint_dmp_latent_setup`):
    GPR start movements, the task's reward, success at its practice threshold (R >= 0.85), the
    hand's path and pitch for the study, the hand's distance from the target (metres) on the
    learning curves."""
    from kinpractice.latent.joint_dmp import joint_dmp_latent_setup

    spec = Reach3Spec()
    task = spec.make_task() if task is None else task

    def hand_path(q):
        hand = planar_fk(q)
        half = 0.5 * hand[:, 3]
        # The hand pitches about the y axis: q = (cos(p/2), 0, sin(p/2), 0).
        zero = np.zeros_like(half)
        return hand[:, :3], np.stack([np.cos(half), zero, np.sin(half), zero], axis=1)

    return joint_dmp_latent_setup(task, demonstrate=spec.demonstrate,
                                  demonstration_queries=spec.demonstration_queries(task),
                                  success_reward=spec.search_config().threshold, tool_path=hand_path,
                                  error=lambda meas: meas.get("distance_m"), error_name="hand distance",
                                  error_unit="m")


#: The name the experiments knew this class by.
Reach3Experiment = Reach3Spec
