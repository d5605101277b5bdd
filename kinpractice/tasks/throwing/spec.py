"""The throwing task's experiment facts: both papers' pipelines on the elastic-spoon throw.

The autoencoder paper's pipeline (``kinpractice throw``, ``reproduce
throwing``) learns the throw as a Cartesian DMP of the spoon (164
parameters). The structured-exploration paper's pipeline (``record``,
``evaluate``, ``practice throwing``) generalizes joint-space DMPs over a
query, as that paper does for pouring and says applies to throwing; here the
query is the basket position (distance metres, angle radians):

- demonstrations: at the 4 corners of a box of basket positions around where
  the teacher's flick lands (:data:`DEMONSTRATION_BOX`). The teacher flicks as scripted
  (:mod:`kinpractice.tasks.throwing.teacher`), and aims: the recorded joint
  path is turned about the shoulder's vertical axis (``arm_left_1_joint``,
  ``delta`` radians added to joint 1) and the elbow's swing is scaled
  (``q_4(t) = q_4(0) + (1 + a)(q_4(t) - q_4(0))``), each adapted path fitted
  as a 7-DoF joint DMP (25 basis functions, as the autoencoder paper uses for
  the throw) and thrown, until the ball lands within :data:`AIM_TOLERANCE_M`
  of the basket (Nelder-Mead on ``(delta, a)``). The last DMP is the demonstration, stored with its throw's
  reward;
- the task the structured search executes is :class:`JointSpaceThrowing`:
  the joint DMP's rollout is the joint path the arm follows
  (:meth:`ThrowingTask.execute_joints`);
- test queries: a 3 x 3 grid strictly inside the demonstrated box;
- metrics: the landing error (metres, from the ball's landing point) and
  whether the ball ended in the basket;
- the renderer: the teacher's Cartesian-DMP throw as a GIF.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kinpractice.tasks.spec import TaskSpec

__all__ = ["ThrowingSpec", "JointSpaceThrowing", "AIM_TOLERANCE_M", "DEMONSTRATION_BOX"]

#: The teacher aims until the ball lands this close to the basket centre, metres (a third of the
#: basket's inner radius; throws 0.01 rad apart scatter by about 1 cm).
AIM_TOLERANCE_M = 0.05
#: Basket positions of the demonstrations: corners of this box, (distance m, angle rad) low and high.
#: Around where the unaimed flick lands (about 1.12 m, 0.25 rad, seed 0), where turning the shoulder
#: turns the landing by about half its angle (the torso leans forward, so the turn also shortens the
#: throw a little) and more elbow swing throws farther (0.04 more: 1.25 m).
DEMONSTRATION_BOX = ((1.0, 0.15), (1.25, 0.5))
#: The teacher's first guess: landing angle per radian of shoulder turn, landing distance (metres) per
#: unit of added elbow swing, both measured on the unaimed flick (seed 0).
AIM_GAIN = (0.5, 3.4)
#: Offsets of the aiming's coarse grid from its first guess: shoulder turns (rad) and added elbow swings.
AIM_GRID = (np.array([0.0, -0.08, 0.08, -0.16, 0.16]), np.array([0.0, -0.02, 0.02, 0.04, -0.04]))
#: Still hold appended to the recorded joint path before the DMP fit, seconds (see ``demonstrate``).
FIT_HOLD_S = 0.1
#: Basis functions per joint of the demonstrations' DMPs.
N_BASIS = 25
#: A joint DMP is rolled out for this many tau: until its phase has decayed to exp(-3) and the arm
#: has come to rest at the goal. Cut at tau (x = exp(-2)), a practised throw may still move, and the
#: arm's stop then exceeds a joint's velocity limit.
ROLLOUT_TAUS = 1.5


@dataclass
class JointSpaceThrowing:
    """The throwing task executing joint-space DMPs (Task protocol; plain config, picklable).

    Parameters
    ----------
    throwing : ThrowingTask
        The throw's physics; its name is this task's name.
    box : ((float, float), (float, float))
        The query space: low and high (distance m, angle rad) of the basket
        positions, inside the throwing task's. As for pouring, it is the box
        whose corners the teacher demonstrates at, so that practice spreads
        its new queries where generalization interpolates.
    """

    throwing: object = field(default=None)
    box: tuple = DEMONSTRATION_BOX

    def __post_init__(self) -> None:
        from kinpractice.tasks.base import QuerySpace

        if self.throwing is None:
            from kinpractice.tasks.throwing.task import ThrowingTask

            self.throwing = ThrowingTask()
        self.name = self.throwing.name
        inner = self.throwing.query_space
        for corner in self.box:
            inner.validate(corner)
        self.query_space = QuerySpace(inner.names, inner.units, tuple(map(float, self.box[0])),
                                      tuple(map(float, self.box[1])))

    def spoon_path(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Spoon-frame positions (T, 3) metres and quaternions (T, 4) w-x-y-z of joint angles q (T, 7) radians."""
        from kinpractice.primitives.quaternion import quaternion_continuous
        from kinpractice.tasks.throwing.arm_path import default_spoon_chain, fk_batch

        pos, quat = fk_batch(default_spoon_chain(), np.asarray(q, dtype=float))
        return np.asarray(pos), quaternion_continuous(np.asarray(quat))

    def execute(self, movement, query, seed: int = 0, reward: str = "exact"):
        """Throw the joint DMP ``movement`` at ``query``: rollout at the simulation step, FK, the spoon path.

        A rollout that is not finite is an Outcome with reward 0 and ``failure``
        (as the throwing task's own failures are); a bad query raises ValueError.
        """
        from kinpractice.tasks.base import Outcome

        target = self.throwing.target_xy(self.query_space.validate(query))
        try:
            tr = movement.rollout(self.throwing.scene.timestep_s, ROLLOUT_TAUS * movement.tau)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            return Outcome(0.0, {"target_x": float(target[0]), "target_y": float(target[1])}, {},
                           f"DMP rollout failed: {exc}")
        if not np.all(np.isfinite(tr.y)):
            return Outcome(0.0, {"target_x": float(target[0]), "target_y": float(target[1])}, {},
                           "DMP rollout produced NaN or inf")
        # A joint DMP's rollout is the joint path itself: the arm follows it (no IK round trip,
        # which near the joint limits can pick other joint angles than the DMP's).
        return self.throwing.execute_joints(np.asarray(tr.t), np.asarray(tr.y), np.asarray(tr.yd), target,
                                            seed=seed, reward=reward)


def _aimed_path(q: np.ndarray, delta_rad: float, amplitude: float) -> np.ndarray:
    """The joint path q (T, 7) turned by ``delta_rad`` about joint 1 and with the elbow's swing scaled by 1 + a."""
    out = np.array(q, dtype=float)
    out[:, 0] += delta_rad
    out[:, 3] = q[0, 3] + (1.0 + amplitude) * (q[:, 3] - q[0, 3])
    return out


class ThrowingSpec(TaskSpec):
    """The experiment facts of the throwing task (see the module docstring)."""

    name = "throwing"
    description = "throw a ball with an elastic spoon into a basket at (distance, angle) (both papers)"
    metric_units = {"landing_error_m": "m", "hit": "1"}
    n_basis = N_BASIS
    test_levels = ((0.25, 0.5, 0.75), (0.25, 0.5, 0.75))
    quick_test_levels = ((0.3, 0.7), (0.3, 0.7))
    reproduces = "autoencoder"
    reproduce_new = 16
    reproduce_new_quick = 4
    render_fps = 20.0
    paper = {"source": "the autoencoder paper (throwing), which the structured-exploration paper's approach "
                       "is applied to here"}
    #: Throws of the teacher's aiming at most.
    aim_throws = 80

    def make_task(self) -> JointSpaceThrowing:
        return JointSpaceThrowing()

    def demonstration_queries(self, task) -> np.ndarray:
        (d0, a0), (d1, a1) = task.query_space.low, task.query_space.high
        return np.array([[d, a] for d in (d0, d1) for a in (a0, a1)])

    def _throw(self, task, t, q, x, query, seed):
        """The joint DMP of the path q aimed by ``x = (delta, a)``, and its throw's Outcome at ``query``."""
        from kinpractice.primitives import DMP

        dmp = DMP.fit(t, _aimed_path(q, *x), n_basis=self.n_basis)
        return dmp, task.execute(dmp, query, seed=seed)

    @staticmethod
    def _landing(outcome):
        if outcome.failed or "landing_x" not in outcome.measurements:
            return None
        return np.array([outcome.measurements["landing_x"], outcome.measurements["landing_y"]])

    def aim(self, task, t: np.ndarray, q: np.ndarray, query, seed: int = 0):
        """The teacher's aiming: the joint DMP of the path q turned and scaled so that its ball lands at ``query``.

        Nelder-Mead (scipy) on ``(delta, a)`` (see the module docstring)
        minimizing the distance from the landing point to the basket centre,
        metres; a failed throw counts as 10 m. Derivative-free, because the
        landing scatters by about 1 cm between throws 0.01 rad apart and turns
        flat in places, which misleads finite differences. Every throw is the
        fitted DMP's (the movement that is stored), with the rollout seed
        ``seed``; the search is deterministic.

        Returns
        -------
        (DMP, Outcome, dict)
            The aimed DMP, its throw, and ``shoulder_turn_rad``,
            ``elbow_swing_scale``, ``aim_throws``, ``aim_miss_m``.

        Raises
        ------
        ValueError
            When the best throw of :attr:`aim_throws` lands farther than
            :data:`AIM_TOLERANCE_M` from the basket.
        """
        from scipy.optimize import minimize

        target = task.throwing.target_xy(query)
        best = {"miss": np.inf}
        count = {"n": 0}

        def miss(x):
            count["n"] += 1
            dmp, out = self._throw(task, t, q, x, query, seed)
            land = self._landing(out)
            m = 10.0 if land is None else float(np.hypot(*(land - target)))
            if m < best["miss"]:
                best.update(miss=m, x=np.array(x, dtype=float), dmp=dmp, out=out)
            return m

        miss(np.zeros(2))
        land = self._landing(best["out"])
        if land is None:
            raise ValueError(f"the teacher's flick fails on replay ({best['out'].failure}); nothing to aim")
        # First guess from the flick's landing and the gains of AIM_GAIN.
        x0 = np.array([(float(query[1]) - float(np.arctan2(land[1], land[0]))) / AIM_GAIN[0],
                       (float(query[0]) - float(np.hypot(*land))) / AIM_GAIN[1]])
        if best["miss"] > AIM_TOLERANCE_M / 2:
            # A coarse grid around the first guess first: the landing map has cliffs (a flick
            # with too little swing drops the ball on the shoulder, one with too much cannot be
            # tracked), on which a simplex started at the guess alone gets stuck.
            for a in x0[1] + AIM_GRID[1]:
                for d in x0[0] + AIM_GRID[0]:
                    if best["miss"] > AIM_TOLERANCE_M / 2:
                        miss(np.array([d, a]))
        if best["miss"] > AIM_TOLERANCE_M / 2:
            start = best["x"]
            simplex = np.array([start, start + [0.03, 0.0], start + [0.0, 0.015]])
            minimize(miss, start, method="Nelder-Mead",
                     options={"initial_simplex": simplex, "maxfev": self.aim_throws - count["n"], "xatol": 0.002,
                              "fatol": AIM_TOLERANCE_M / 10})
        if best["miss"] > AIM_TOLERANCE_M:
            raise ValueError(f"the teacher cannot aim at {np.round(query, 3).tolist()} (distance m, angle rad): "
                             f"the best of {count['n']} throws lands {best['miss']:.3f} m from the basket")
        x = best["x"]
        return best["dmp"], best["out"], {"shoulder_turn_rad": float(x[0]), "elbow_swing_scale": float(1 + x[1]),
                                          "aim_throws": count["n"], "aim_miss_m": best["miss"]}

    def demonstrate(self, task, query, seed: int):
        from kinpractice.knowledge import Movement, dmp_layout
        from kinpractice.tasks.throwing.teacher import LEAD_IN_S

        query = task.query_space.validate(query)
        demo = task.throwing.demonstrate(seed=seed)
        rec = demo.recording
        keep = np.asarray(rec.t) >= LEAD_IN_S - 1e-9
        t = np.asarray(rec.t)[keep] - LEAD_IN_S
        q = np.asarray(rec.y)[keep]
        # The guided arm still creeps at the end of the recording (the wrist by ~0.01 rad per
        # 0.1 s); a DMP fitted to that keeps pushing after tau, where its last basis function
        # acts alone (the wrist's motion is small, so its weights are large): rolled out to
        # ROLLOUT_TAUS it swung joint 5 at 2.8 rad/s. A still hold appended to the recording
        # makes its DMP end at rest (0.24 rad/s at most).
        n_hold = int(round(FIT_HOLD_S / task.throwing.scene.timestep_s))
        t = np.concatenate([t, t[-1] + task.throwing.scene.timestep_s * np.arange(1, n_hold + 1)])
        q = np.vstack([q, np.repeat(q[-1:], n_hold, axis=0)])
        dmp, outcome, info = self.aim(task, t, q, query, seed=seed)
        extra = {"teacher": info}
        if outcome.failure:
            extra["failure"] = outcome.failure
        mv = Movement.from_outcome(task.name, query, dmp.to_vector(), dmp_layout(dmp), outcome,
                                   source="demonstration", seed=int(seed), extra=extra)
        tr = dmp.rollout(task.throwing.scene.timestep_s, ROLLOUT_TAUS * dmp.tau)
        mv.trajectory = {"t": np.asarray(tr.t), "q": np.asarray(tr.y)}
        return mv

    def metrics(self, outcome) -> dict[str, float]:
        m = outcome.measurements
        if "error_m" not in m:
            return {}
        return {"landing_error_m": float(m["error_m"]), "hit": float(m["hit"])}

    def cartesian_path(self, q):
        from kinpractice.tasks.throwing.arm_path import default_spoon_chain, fk_batch

        return np.asarray(fk_batch(default_spoon_chain(), np.asarray(q, dtype=float))[0])

    def latent_setup(self, task):
        """The autoencoder paper's pipeline runs on the pybullet throw of Cartesian DMPs
        (:func:`kinpractice.tasks.throwing.latent.throwing_latent_setup`), not on the joint-space
        task the structured-exploration practice uses, so ``task`` is not used."""
        from kinpractice.tasks.throwing.latent import throwing_latent_setup

        return throwing_latent_setup()

    def search_config(self, **overrides):
        """Threshold: the exact reward ``exp(-e / 0.5 m)`` of a landing the teacher's :data:`AIM_TOLERANCE_M` away.

        A practised throw is accepted when it lands as close to the basket
        centre as the teacher's demonstrations must (R >= 0.905, 5 cm).

        Query exploration 0.1 of the box (2 cm of distance, 0.02 rad of angle:
        a throw that lands short is corrected mostly by asking the generalizer
        for a farther basket), goal exploration 0.02 rad per joint, duration
        exploration 0.01 s.
        """
        from kinpractice.learn import StructuredSearchConfig

        from kinpractice.tasks.throwing.rewards import EXACT_SCALE_M

        threshold = float(np.exp(-AIM_TOLERANCE_M / EXACT_SCALE_M))
        return StructuredSearchConfig(**{"threshold": threshold, "max_executions": 40, "query_noise": 0.1,
                                         "goal_noise": 0.02, "duration_noise": 0.01, **overrides})

    def render(self, task, query, out, seed: int = 0, fps: float = 20.0, width: int = 640, height: int = 480):
        """The teacher's unaimed Cartesian-DMP flick thrown at ``query``, as a GIF; summary: frames, landing."""
        from kinpractice.tasks.throwing.render import render_throw

        throwing = getattr(task, "throwing", task)
        demo = throwing.demonstrate(seed=seed)
        info = render_throw(throwing, demo.dmp, query, out, seed=seed, fps=fps, width=width, height=height)
        summary = {"frames": int(info["frames"])}
        if info.get("landed"):
            summary.update(landing_x_m=float(info["landing_x"]), landing_y_m=float(info["landing_y"]))
        else:
            summary["failure"] = str(info.get("failure"))
        return summary
