"""The pouring task of the structured-exploration paper (section IV): pour 0.2 l into a glass on a scale.

Scene (world frame, metres; the arm's torso_2_link at ``base_position_m``):
a table, a kitchen scale at the query position (x, y) with a glass on it, and
the Talos left arm holding a bottle with v litres upright at a fixed home
pose. Query ``q = [x, y, v]``: the glass position over the rectangle whose
corners are the demonstrated positions (as in seed A, Fig. 2) and the volume
in the bottle, 0.3 to 1.0 l.

Reward (seed A, eq. 7), from the sensors only::

    m_g = scale reading after the pour (litres, water 1 kg/l)
    m_p = (F_before - F_after) . (-g_hat) / g   (static wrist F/T, world frame, at home, at rest)
    m_s = max(0, m_p - m_g)
    R   = 5 (0.2 - |0.2 - m_g| - m_s)  clipped to [0, 1]

The simulator's bookkeeping of every liquid unit is reported beside the
readings (keys ending in ``_true``) and never enters R.

By default the readings come through a noisy
:class:`~kinpractice.tasks.pouring.sensors.SensorModel` (a kitchen scale
with 1 g resolution that settles, a wrist F/T with noise, resolution and a
drifting bias) and every trial's world varies a little (glass position,
liquid, grasp), all drawn from the rollout seed; ``sensors="ideal"`` reads
the simulator as it is, with identical trials.

A :class:`PouringTask` holds plain configuration (picklable); every
:meth:`PouringTask.execute` and :meth:`PouringTask.demonstrate` builds a
fresh :class:`~kinpractice.tasks.pouring.rig.PouringScene` (its own pybullet
client) in the calling process. The pieces live in their own modules
(``config``, ``rig``, ``monitor``, ``reward``, ``sensors``); this module
re-exports them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kinpractice.tasks.base import Outcome, QuerySpace
from kinpractice.tasks.base import load_queries_file as _load_queries
from kinpractice.tasks.pouring.config import N_BASIS, TARGET_L, PouringConfig
from kinpractice.tasks.pouring.monitor import GRASP_CHECK_S, RolloutMonitor
from kinpractice.tasks.pouring.reward import reward_eq7
from kinpractice.tasks.pouring.rig import PouringScene, _home_joint_angles
from kinpractice.tasks.pouring.sensors import SensorModel, resolve_sensor_model

#: The monitor's former private name (kept for callers that import it from here).
_RolloutMonitor = RolloutMonitor


@dataclass
class PouringTask:
    """Pour 0.2 l into the glass at (x, y) from a bottle holding v litres (Task protocol; picklable).

    Parameters
    ----------
    config : PouringConfig
    sensors : {"noisy", "ideal"} or SensorModel, default "noisy"
        How the scale and the wrist F/T read, and how much each trial's
        world varies (:mod:`~kinpractice.tasks.pouring.sensors`).
    """

    config: PouringConfig = field(default_factory=PouringConfig)
    name: str = "pouring"
    sensors: Any = "noisy"

    def __post_init__(self) -> None:
        self.sensor_model: SensorModel = resolve_sensor_model(self.sensors)
        c = self.config
        self.query_space = QuerySpace(
            names=("x", "y", "v"),
            units=("m", "m", "l"),
            low=(c.x_range_m[0], c.y_range_m[0], c.volume_range_l[0]),
            high=(c.x_range_m[1], c.y_range_m[1], c.volume_range_l[1]),
        )

    # ------------------------------------------------------------------ queries
    @property
    def bottle_capacity_l(self) -> float:
        from kinpractice.tasks.pouring.liquid import BottleShape

        return BottleShape().capacity_l

    def corner_queries(self) -> np.ndarray:
        """Seed A's eight demonstrations: the four corners of the rectangle x {0.3, 1.0} l, shape (8, 3)."""
        c = self.config
        return np.array([[x, y, v] for v in c.volume_range_l for x in c.x_range_m for y in c.y_range_m])

    def check_query(self, query) -> np.ndarray:
        """The query as a (3,) array, or ValueError (volume above the bottle's capacity, outside the bounds)."""
        q = np.asarray(query, dtype=float)
        if q.shape == (3,) and np.isfinite(q[2]) and q[2] > self.bottle_capacity_l:
            raise ValueError(
                f"volume v={q[2]:g} l is above the bottle's capacity of {self.bottle_capacity_l:.3f} l"
            )
        return self.query_space.validate(q)

    def home_joint_angles(self) -> np.ndarray:
        """The fixed start and end pose (radians): bottle upright at ``home_flange_m``."""
        return np.array(_home_joint_angles(self.config))

    # ------------------------------------------------------------------ teacher
    def demonstrate(self, query, seed: int = 0):
        """The scripted teacher pours at ``query`` by kinesthetic guiding; returns B's Recording."""
        from kinpractice.tasks.pouring.teacher import guide_pour

        q = self.check_query(query)
        with PouringScene(self.config, q[:2], q[2], seed, sensors=self.sensor_model) as scene:
            scene.settle_and_tare()
            # The teacher sees where the glass really stands (trial variation), not the query.
            recording = guide_pour(scene, q[2], scene.glass_xy_m, self.config.script, seed)
            scene.settle_liquid()
            recording.info.update({f"{k}_after_demo": v for k, v in scene.truth_l().items()})
            recording.info["scale_l_after_demo"] = scene.scale_l()
        if recording.info.get("broken"):
            raise ValueError(f"the teacher's demonstration at {q.tolist()} broke: {recording.info['broken']}")
        return recording

    # ------------------------------------------------------------------ rollout
    def execute(self, movement, query, seed: int = 0) -> Outcome:
        """Execute a joint-space DMP at ``query`` in a fresh world; never raises for a broken rollout.

        The DMP is rolled out from the home pose (its own ``y0`` is replaced by
        the task's start pose), checked against the joint position and velocity
        limits (a violation is reported as a failure, nothing is executed),
        tracked with the arm's position controller, then the arm holds until
        the liquid is at rest. R uses the scale and the static wrist force
        before and after, both at rest (module docstring).

        A rollout that breaks ends with R = 0 and a reason: a non-finite or
        exploding joint state stops it at the step it appears; a bottle
        slipping out of the grasp is checked every ``GRASP_CHECK_S`` = 50 ms
        and at the end of the movement, so it is detected at most 50 ms
        after it happens (see :class:`_RolloutMonitor`).
        """
        import pybullet

        q = self.check_query(query)
        try:
            return self._execute(movement, q, seed)
        # What a wild movement can make the simulation or the numerics raise is a failed rollout;
        # anything else (TypeError, AttributeError...) is a bug and propagates.
        except (pybullet.error, ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            return Outcome(0.0, {}, {}, f"rollout broke: {type(exc).__name__}: {exc}")

    def _execute(self, movement, q: np.ndarray, seed: int) -> Outcome:
        from kinpractice.sim import KinematicChain, urdf
        from kinpractice.sim.arm import joint_limit_violation

        cfg = self.config
        home = self.home_joint_angles()
        if getattr(movement, "dof", 7) != 7:
            return Outcome(0.0, {}, {}, f"the movement has {movement.dof} DoFs; the arm has 7")
        traj = movement.rollout(dt=cfg.dmp_dt_s, duration=movement.tau, y0=home)
        chain = KinematicChain()
        # Tolerance 0: a command at the very limit is accepted, one beyond it is refused.
        reason = joint_limit_violation(
            traj.y, traj.yd, chain.lower, chain.upper, chain.velocity_limits, urdf.ARM_JOINTS, tolerance_rad=0.0
        )
        if reason is not None:
            return Outcome(0.0, {}, {"t": traj.t, "q_des": traj.y}, "joint limits: " + reason)
        # No camera looks at a rollout: build it without the renderer (faster, same physics).
        with PouringScene(cfg, q[:2], q[2], seed, renderable=False, sensors=self.sensor_model) as scene:
            scene.settle_and_tare()
            force_before = scene.static_force_n()
            monitor = RolloutMonitor(scene)
            result = scene.arm.track(traj.t, traj.y, traj.yd, on_step_state=monitor)
            if monitor.reason is None and not result.stopped_early:
                # The last grasp check may be up to GRASP_CHECK_S old.
                monitor.reason = scene.grasp_broken_reason()
            trajectory = {"t": result.t, "q": result.q, "q_des": result.q_des, "tilt_rad": np.asarray(monitor.tilt)}
            if monitor.reason is not None:
                return Outcome(0.0, {}, trajectory, monitor.reason)
            scene.settle_liquid()
            reason = scene.broken_reason()
            if reason is not None:
                return Outcome(0.0, {}, trajectory, reason)
            force_after = scene.static_force_n()
            glass_l = scene.scale_l()
            truth = scene.truth_l()
        from kinpractice.tasks.pouring.scene import liquid_left_from_forces_l

        poured_l = liquid_left_from_forces_l(force_before, force_after)
        spill_l = poured_l - glass_l
        measurements = {
            "glass_l": glass_l,
            "spill_l": spill_l,
            "poured_l": poured_l,
            "glass_l_true": truth["glass_l"],
            "spill_l_true": truth["spilled_l"],
            "poured_l_true": truth["initial_l"] - truth["bottle_l"],
            "in_flight_l_true": truth["flight_l"],
            "spill_on_pan_l_true": truth["spilled_on_pan_l"],
            "glass_error_l": glass_l - truth["glass_l"],
            "poured_error_l": poured_l - (truth["initial_l"] - truth["bottle_l"]),
            "max_tracking_error_rad": result.max_error_rad,
        }
        for k, v in measurements.items():
            if not math.isfinite(v):
                return Outcome(0.0, measurements, trajectory, f"non-finite reading {k}")
        return Outcome(reward_eq7(glass_l, spill_l), measurements, trajectory, None)


# ---------------------------------------------------------------------- knowledge
def fit_demonstration(recording, n_basis: int = N_BASIS):
    """Joint-space DMP (seed A eqs. 2-5, N = 20 basis functions) fitted to a recording's y, yd, ydd."""
    from kinpractice.primitives import DMP

    return DMP.fit(recording.t, recording.y, n_basis=n_basis, yd=recording.yd, ydd=recording.ydd)


def movement_record(task: PouringTask, query, dmp, recording=None, outcome: Outcome | None = None,
                    seed: int | None = None, source: str = "demonstration"):
    """A knowledge-database :class:`~kinpractice.knowledge.Movement` for a pouring DMP.

    ``parameters`` = ``dmp.to_vector()``; ``layout`` says how to read it back
    (``DMP.from_vector(parameters, y0, n_basis)``); ``trajectory`` is the
    recording (t, y, yd, ydd, tool pose) when given, else the executed one;
    ``reward`` and ``measurements`` come from the replay ``outcome``.
    """
    from kinpractice.knowledge import Movement, dmp_layout

    layout = {**dmp_layout(dmp), "joint_names": list(recording.joint_names) if recording is not None else []}
    if recording is not None:
        trajectory = {"t": recording.t, "y": recording.y, "yd": recording.yd, "ydd": recording.ydd,
                      "tool_pos": recording.tool_pos, "tool_quat": recording.tool_quat}
    elif outcome is not None:
        trajectory = {k: np.asarray(v) for k, v in outcome.trajectory.items()}
    else:
        trajectory = {}
    extra = {}
    if recording is not None:
        extra["teacher"] = {k: (v if isinstance(v, (str, int)) else float(v)) for k, v in recording.info.items()}
    if outcome is not None and outcome.failure:
        extra["failure"] = outcome.failure
    return Movement(
        task=task.name,
        query=np.asarray(query, dtype=float),
        parameters=dmp.to_vector(),
        layout=layout,
        trajectory=trajectory,
        source=source,
        reward=None if outcome is None else float(outcome.reward),
        measurements={} if outcome is None else dict(outcome.measurements),
        seed=seed,
        extra=extra,
    )


# ---------------------------------------------------------------------- command line
def load_queries_file(path, task: PouringTask) -> np.ndarray:
    """Queries from a JSON file holding a list of [x, y, v] (metres, metres, litres); every one validated."""
    return _load_queries(path, task.query_space, check=task.check_query)


def parse_query(text: str, task: PouringTask) -> np.ndarray:
    """``"X,Y,V"`` (metres, metres, litres) -> validated query."""
    parts = str(text).split(",")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ValueError(f"--query must be X,Y,V (three numbers: metres, metres, litres), got {text!r}")
    return task.check_query(values)


def _check_output_path(path, suffix: str | None = None):
    from pathlib import Path

    path = Path(path)
    if suffix is not None and path.suffix.lower() != suffix:
        raise ValueError(f"--out must name a {suffix} file, got {str(path)!r}")
    if path.is_dir():
        raise IsADirectoryError(f"--out {path} is a directory")
    if not path.parent.exists():
        raise FileNotFoundError(f"the directory of --out {path} does not exist")
    return path


def record_demonstrations(task: PouringTask, queries, kb, seed: int = 0, progress: bool = True, log=print):
    """Demonstrate at every query, fit the DMP (N = 20), replay it open loop, add the Movement to ``kb``.

    Returns a list of (movement id, query, Outcome of the replay).
    """
    from kinpractice.progress import Progress

    results = []
    queries = list(queries)
    bar = Progress(len(queries), desc="pouring demonstrations", unit="demo", enabled=progress)
    for k, q in enumerate(queries):
        recording = task.demonstrate(q, seed=seed + k)
        dmp = fit_demonstration(recording)
        outcome = task.execute(dmp, q, seed=seed + k)
        movement_id = kb.add(movement_record(task, q, dmp, recording, outcome, seed=seed + k))
        m = outcome.measurements
        line = (f"demo {movement_id}: q=[{q[0]:.3f}, {q[1]:.3f}, {q[2]:.2f}] R={outcome.reward:.3f}"
                + (f" glass={m['glass_l']:.3f} l (true {m['glass_l_true']:.3f}) poured={m['poured_l']:.3f} l "
                   f"(true {m['poured_l_true']:.3f}) spill={m['spill_l']:.3f} l (true {m['spill_l_true']:.3f})"
                   if m else "") + (f" FAILED: {outcome.failure}" if outcome.failed else ""))
        if log is not None:
            (bar.write if progress else log)(line)
        results.append((movement_id, q, outcome))
        bar.update(1)
    bar.close()
    return results


def _run_record(args) -> int:
    from kinpractice.knowledge import KnowledgeBase

    task = PouringTask(sensors="ideal" if args.ideal else "noisy")
    queries = task.corner_queries() if args.queries is None else load_queries_file(args.queries, task)
    out = _check_output_path(args.out)
    with KnowledgeBase(out, create=True) as kb:
        results = record_demonstrations(task, queries, kb, seed=args.seed, progress=not args.no_progress)
    rewards = [o.reward for _, _, o in results]
    print(f"recorded {len(results)} pouring demonstrations in {out}; replay R min {min(rewards):.3f}, "
          f"mean {np.mean(rewards):.3f}")
    return 0


def register_record(subparsers) -> str:
    """Add ``record pouring`` (the extension point of :mod:`kinpractice.commands.record`); returns the task name."""
    p = subparsers.add_parser(
        "pouring", help="record pouring demonstrations (default: seed A's eight) into a knowledge database",
        description="The scripted teacher pours 0.2 l at every query by kinesthetic guiding; each demonstration "
                    "is fitted as a DMP (20 basis functions), replayed open loop and stored with its reward.",
    )
    p.add_argument("--out", required=True, help="knowledge database file (SQLite), created if missing")
    p.add_argument("--queries", default=None,
                   help="JSON file with a list of [x, y, v] (m, m, l); default: the four corners x {0.3, 1.0} l")
    p.add_argument("--seed", type=int, default=0, help="seed of the first demonstration (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--ideal", action="store_true", help="ideal sensors and identical trials (default: noisy)")
    p.set_defaults(func=_run_record)
    return "pouring"


def render_pour(task: PouringTask, query, out, seed: int = 0, fps: float = 10.0, width: int = 640,
                height: int = 480) -> dict:
    """Animated GIF of the teacher's pour at ``query`` (TinyRenderer, camera on the lip and the glass)."""
    from kinpractice.sim.camera import Camera
    from kinpractice.tasks.pouring.render import pour_camera
    from kinpractice.tasks.pouring.teacher import guide_pour

    q = task.check_query(query)
    frames = []
    with PouringScene(task.config, q[:2], q[2], seed, sensors=task.sensor_model) as scene:
        scene.settle_and_tare()
        camera = pour_camera(scene, scene.glass_xy_m, width, height)
        every = max(1, int(round(1.0 / (fps * scene.world.timestep_s))))
        count = {"n": 0}

        def grab() -> None:
            count["n"] += 1
            if count["n"] % every == 0:
                frames.append(camera.frame())

        frames.append(camera.frame())
        scene.world.add_post_step(grab)
        recording = guide_pour(scene, q[2], scene.glass_xy_m, task.config.script, seed)
        scene.settle_liquid()
        scene.world.remove_post_step(grab)
        frames.append(camera.frame())
        glass_l = scene.scale_l()
    Camera.save_gif(frames, out, fps=fps)
    return {"frames": len(frames), "glass_l": glass_l, "duration_s": recording.duration_s}


def _run_render(args) -> int:
    task = PouringTask(sensors="ideal" if args.ideal else "noisy")
    query = parse_query(args.query, task)
    if not (0 < args.fps <= 50):
        raise ValueError(f"--fps must be in (0, 50], got {args.fps}")
    if not (16 <= args.width <= 4096 and 16 <= args.height <= 4096):
        raise ValueError(f"--width and --height must be 16..4096 pixels, got {args.width}x{args.height}")
    if args.compare:
        from kinpractice.experiments.before_after import render_before_after

        if len(args.compare) > 2:
            raise ValueError(f"--compare takes one or two databases, got {len(args.compare)}")
        out = _check_output_path(args.out)
        dbs = list(args.compare) + [None] * (2 - len(args.compare))
        info = render_before_after(task, dbs[0], dbs[1], query, out, seed=args.seed, fps=args.fps,
                                   width=2 * args.width, height=args.height)
        print(f"wrote {out}: before practice {info['before']['glass_l']:.3f} l, after practice "
              f"{info['after']['glass_l']:.3f} l in the glass (target {TARGET_L} l)")
        return 0
    out = _check_output_path(args.out, ".gif")
    info = render_pour(task, query, out, seed=args.seed, fps=args.fps, width=args.width, height=args.height)
    print(f"wrote {out}: {info['frames']} frames of a {info['duration_s']:.1f} s pour; "
          f"the scale reads {info['glass_l']:.3f} l")
    return 0


def register_render(subparsers) -> str:
    """Add ``render pouring`` (the extension point of :mod:`kinpractice.commands.render`); returns the task name."""
    p = subparsers.add_parser("pouring", help="animated GIF of the teacher's pour at a query point")
    p.add_argument("--query", required=True, help="X,Y,V: glass position (m, m) and litres in the bottle")
    p.add_argument("--out", required=True, help="output .gif file")
    p.add_argument("--seed", type=int, default=0, help="seed of the teacher (default 0)")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second of the GIF (default 10)")
    p.add_argument("--width", type=int, default=640, help="image width in pixels (default 640; per pour with --compare)")
    p.add_argument("--height", type=int, default=480, help="image height in pixels (default 480)")
    p.add_argument("--compare", nargs="+", metavar="DB", default=None,
                   help="render the generalized pour before and after practice side by side (.gif or .png): one "
                        "database grown by practice (before = its demonstrations only), or DB_BEFORE DB_AFTER")
    p.add_argument("--ideal", action="store_true", help="ideal sensors and identical trials (default: noisy)")
    p.set_defaults(func=_run_render)
    return "pouring"


__all__ = [
    "N_BASIS",
    "TARGET_L",
    "PouringConfig",
    "PouringScene",
    "PouringTask",
    "GRASP_CHECK_S",
    "RolloutMonitor",
    "SensorModel",
    "fit_demonstration",
    "load_queries_file",
    "movement_record",
    "parse_query",
    "record_demonstrations",
    "register_record",
    "register_render",
    "render_pour",
    "reward_eq7",
]
