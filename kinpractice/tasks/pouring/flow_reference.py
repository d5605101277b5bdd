"""The bottle's flow law against an all-particle bottle, under the teacher's own pours.

Three pieces, used by ``scenarios/flow_law_reference.py`` and the flow-law tests:

- :func:`record_teacher_path`: the teacher demonstrates a pour in the task's own scene (arm,
  compliant hand, closed-loop stop); the bottle's pose after every physics step is kept, with
  the tilt the reduced liquid saw and the liquid it released (:class:`BottlePath`).
- :func:`particle_bottle_pour`: the task's bottle as a hollow compound body (bottom, body
  wall, shoulder annulus, neck wall: :func:`~kinpractice.tasks.pouring.bottle.create_bottle`
  with ``hollow=True``), filled with particles and driven kinematically along such a path;
  what leaves it is counted by the simulator's bookkeeping (a particle whose centre is out
  of the bottle's inside has left).
- :func:`model_pour`: the reduced model (:class:`~kinpractice.tasks.pouring.liquid.ReducedLiquid`)
  along a tilt sequence; :func:`compare_pours` puts numbers on the difference (RMS of the
  poured volume over the pour, onset, time to 0.2 l); :func:`fit_discharge_coefficient`
  finds the constant C_d that fits best and :func:`fit_discharge_law` the law C_d(V) = C_1 (V / 1 l)^k.

Poured volume is "left the bottle" in both, litres, against the path's time in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinpractice.tasks.pouring.liquid import (
    DISCHARGE_COEFFICIENT,
    DISCHARGE_VOLUME_EXPONENT,
    BottleShape,
    ReducedLiquid,
)

#: Poured volume that marks the onset of a pour, litres (5 ml: a few particles of the reference).
ONSET_L = 0.005
#: The task's target volume, litres (time to reach it is one of the compared numbers).
TARGET_L = 0.2


@dataclass
class BottlePath:
    """The bottle's pose at every physics step of one demonstrated pour.

    Attributes
    ----------
    time_s : (n,) seconds after the start of the movement, after each step.
    origin_m : (n, 3) bottle frame origin (inside-bottom centre) in the world, metres.
    rotation : (n, 3, 3) bottle frame rotation in the world.
    tilt_rad : (n,) the tilt the reduced liquid saw at each step (read before it), radians.
    model_poured_l : (n,) what the task's reduced liquid had released after each step, litres.
    volume_l, glass_xy_m, table_top_z_m, time_step_s, discharge_coefficient, unit_volume_l, query, seed:
        the scene it was recorded in.
    """

    time_s: np.ndarray
    origin_m: np.ndarray
    rotation: np.ndarray
    tilt_rad: np.ndarray
    model_poured_l: np.ndarray
    volume_l: float
    glass_xy_m: tuple[float, float]
    table_top_z_m: float
    time_step_s: float
    discharge_coefficient: float
    unit_volume_l: float
    query: tuple[float, float, float]
    seed: int

    def to_dict(self, every: int = 1) -> dict:
        """Plain lists (JSON), every ``every``-th step."""
        sl = slice(None, None, every)
        return {
            "time_s": self.time_s[sl].tolist(), "origin_m": self.origin_m[sl].tolist(),
            "rotation": self.rotation[sl].tolist(), "tilt_rad": self.tilt_rad[sl].tolist(),
            "model_poured_l": self.model_poured_l[sl].tolist(), "volume_l": self.volume_l,
            "glass_xy_m": list(self.glass_xy_m), "table_top_z_m": self.table_top_z_m,
            "time_step_s": self.time_step_s * every, "discharge_coefficient": self.discharge_coefficient,
            "unit_volume_l": self.unit_volume_l, "query": list(self.query), "seed": self.seed,
        }

    @classmethod
    def from_dict(cls, d: dict) -> BottlePath:
        return cls(
            np.asarray(d["time_s"], dtype=float), np.asarray(d["origin_m"], dtype=float),
            np.asarray(d["rotation"], dtype=float), np.asarray(d["tilt_rad"], dtype=float),
            np.asarray(d["model_poured_l"], dtype=float), float(d["volume_l"]), tuple(d["glass_xy_m"]),
            float(d["table_top_z_m"]), float(d["time_step_s"]), float(d["discharge_coefficient"]),
            float(d["unit_volume_l"]), tuple(d["query"]), int(d["seed"]),
        )


def record_teacher_path(task, query, seed: int = 0) -> BottlePath:
    """The teacher's demonstration at ``query`` in the task's scene, as :meth:`PouringTask.demonstrate` runs it.

    Returns the bottle's path; the demonstration itself (its recording) is not kept.
    """
    from kinpractice.tasks.pouring.rig import PouringScene
    from kinpractice.tasks.pouring.teacher import guide_pour

    q = task.check_query(query)
    times, origins, rotations, tilts, released = [], [], [], [], []
    with PouringScene(task.config, q[:2], q[2], seed, sensors=task.sensor_model, renderable=False) as scene:
        scene.settle_and_tare()
        physics = scene.physics
        t0 = physics.time_s
        liquid = physics.liquid
        units0 = liquid.units
        pending = {"tilt": physics.tilt_rad()}

        def before() -> None:
            pending["tilt"] = physics.tilt_rad()

        def after() -> None:
            origin, rot = physics.bottle_frame()
            times.append(physics.time_s - t0)
            origins.append(origin)
            rotations.append(rot)
            tilts.append(pending["tilt"])
            released.append((units0 - liquid.units) * liquid.unit_volume_l)

        # Before the liquid's own pre-step reads the tilt, after its post-step advanced the clock.
        scene.world._pre_step.insert(0, before)
        scene.world.add_post_step(after)
        try:
            guide_pour(scene, q[2], scene.glass_xy_m, task.config.script, seed)
        finally:
            scene.world._pre_step.remove(before)
            scene.world.remove_post_step(after)
        return BottlePath(
            np.asarray(times), np.asarray(origins), np.asarray(rotations), np.asarray(tilts), np.asarray(released),
            float(scene.volume_l), tuple(float(v) for v in scene.glass_xy_m), float(task.config.table_top_z_m),
            float(task.config.timestep_s), float(liquid.discharge_coefficient), float(liquid.unit_volume_l),
            tuple(float(v) for v in q), int(seed),
        )


def particle_bottle_pour(path: BottlePath, unit_volume_l: float = 0.001, seed: int = 0, *,
                         shape: BottleShape = BottleShape(), settle_s: float = 1.0, sample_every: int = 4,
                         fill_jitter_m: float = 5e-5, solver_iterations: int = 10, end_s: float | None = None) -> dict:
    """The all-particle bottle driven along ``path``; poured volume against time.

    A fresh DIRECT client: floor, table, scale and glass as in the task (the glass where the
    path pours), the hollow bottle held by a :class:`~kinpractice.tasks.pouring.scene.KinematicHolder`
    at the path's first pose, filled with ``round(volume / unit)`` frictionless spheres
    (:meth:`PouringPhysics._fill_bottle`, the grid jittered by ``seed``), settled for
    ``settle_s``, then moved to the path's pose at every step (``end_s``: stop early).

    Returns
    -------
    dict
        ``time_s``, ``poured_l`` and ``tilt_rad`` every ``sample_every`` steps (after step ``sample_step``); ``tilt_every_step_rad``
        (the tilt after every step, for :func:`model_pour`); ``particles``, ``unit_volume_l``,
        ``cpu_s``.
    """
    import time

    from kinpractice.sim._silence import import_pybullet
    from kinpractice.tasks.pouring.scene import build_stand_scene

    p = import_pybullet()
    client = p.connect(p.DIRECT)
    c0 = time.process_time()
    try:
        scene = build_stand_scene(
            client, path.volume_l, path.glass_xy_m, mode="particles", bottle_shape=shape,
            unit_volume_l=unit_volume_l, seed=seed, time_step_s=path.time_step_s,
            solver_iterations=solver_iterations, table_top_z_m=path.table_top_z_m,
            bottle_origin_m=path.origin_m[0], bottle_rotation=path.rotation[0], settle_s=settle_s,
            fill_jitter_m=fill_jitter_m, particle_visuals=False,
        )
        ph = scene.physics
        lost_while_settling = ph.ground_truth().left_bottle
        initial_tilt = ph.tilt_rad()
        n = len(path.time_s) if end_s is None else int(np.searchsorted(path.time_s, end_s)) + 1
        times, poured, tilts, every_tilt, sample_step = [], [], [], [], []
        for k in range(n):
            scene.set_bottle_pose(path.origin_m[k], path.rotation[k])
            scene.step()
            every_tilt.append(ph.tilt_rad())
            if (k + 1) % sample_every == 0 or k == n - 1:
                times.append(float(path.time_s[k]))
                sample_step.append(k)
                poured.append(ph.ground_truth().left_bottle * unit_volume_l)
                tilts.append(every_tilt[-1])
        return {
            "time_s": times, "sample_step": sample_step, "poured_l": poured, "tilt_rad": tilts, "tilt_every_step_rad": every_tilt,
            "time_step_s": path.time_step_s, "particles": ph.initial_units, "unit_volume_l": unit_volume_l,
            "seed": seed, "initial_tilt_rad": initial_tilt, "lost_while_settling_l": lost_while_settling * unit_volume_l,
            "cpu_s": time.process_time() - c0,
        }
    finally:
        p.disconnect(client)


def model_pour(tilt_rad, volume_l: float, time_step_s: float, discharge_coefficient: float = DISCHARGE_COEFFICIENT,
               *, volume_exponent: float = DISCHARGE_VOLUME_EXPONENT, shape: BottleShape = BottleShape(),
               unit_volume_l: float = 1e-4, initial_tilt_rad: float | None = None):
    """Poured litres after each step of the reduced model fed the tilt sequence (the tilt read before each step).

    The flow law is C_d(V) = ``discharge_coefficient`` (V / 1 l)^``volume_exponent``; exponent 0 is a constant C_d.

    ``tilt_rad[k]`` is the tilt after step k; the model's step k sees the tilt after step k - 1
    (``initial_tilt_rad`` for the first, default ``tilt_rad[0]``), as the scene's pre-step does.
    A fine unit (0.1 ml) keeps the curve free of the task's 2 ml steps.
    """
    liquid = ReducedLiquid(shape, volume_l, unit_volume_l, discharge_coefficient, volume_exponent)
    tilts = np.asarray(tilt_rad, dtype=float)
    seen = np.concatenate([[tilts[0] if initial_tilt_rad is None else initial_tilt_rad], tilts[:-1]])
    out = np.empty(len(tilts))
    u0 = liquid.units
    for k, th in enumerate(seen.tolist()):
        liquid.step(th, time_step_s)
        out[k] = (u0 - liquid.units) * unit_volume_l
    return out


def _first_time(t: np.ndarray, v: np.ndarray, level: float):
    idx = np.flatnonzero(v >= level)
    return float(t[idx[0]]) if len(idx) else None


def compare_pours(time_s, reference_l, model_l, target_l: float = TARGET_L) -> dict:
    """Numbers on two poured-volume curves sampled at the same times (litres, seconds).

    ``rms_l``: RMS of model minus reference over the pour, from the earlier onset (``ONSET_L``
    poured) to the last time either curve still rose (plus nothing after: the flat tail
    would dilute it). ``onset_s`` / ``t_target_s``: when each reaches ``ONSET_L`` / ``target_l``
    (None if never) and the model-minus-reference differences.
    """
    t = np.asarray(time_s, dtype=float)
    ref, mod = np.asarray(reference_l, dtype=float), np.asarray(model_l, dtype=float)
    onsets = [_first_time(t, c, ONSET_L) for c in (ref, mod)]
    targets = [_first_time(t, c, target_l) for c in (ref, mod)]
    started = [o for o in onsets if o is not None]
    out = {
        "reference_onset_s": onsets[0], "model_onset_s": onsets[1],
        "onset_difference_s": None if None in onsets else onsets[1] - onsets[0],
        "reference_t_target_s": targets[0], "model_t_target_s": targets[1],
        "t_target_difference_s": None if None in targets else targets[1] - targets[0],
        "target_l": target_l, "reference_final_l": float(ref[-1]), "model_final_l": float(mod[-1]),
        "final_difference_l": float(mod[-1] - ref[-1]),
    }
    if not started:
        out.update({"rms_l": 0.0, "max_abs_l": 0.0, "window_s": None})
        return out
    rising = np.flatnonzero((np.diff(ref, prepend=ref[0]) > 0) | (np.diff(mod, prepend=mod[0]) > 0))
    t_end = float(t[rising[-1]]) if len(rising) else float(t[-1])
    window = (t >= min(started)) & (t <= t_end)
    diff = (mod - ref)[window]
    out.update({"rms_l": float(np.sqrt(np.mean(diff**2))), "max_abs_l": float(np.max(np.abs(diff))),
                "window_s": [float(min(started)), t_end]})
    return out


def _case_rms(case, discharge_coefficient: float, volume_exponent: float) -> float:
    mod = model_pour(case["tilt_every_step_rad"], case["volume_l"], case["time_step_s"], float(discharge_coefficient),
                     volume_exponent=float(volume_exponent), initial_tilt_rad=case.get("initial_tilt_rad"))
    idx = np.asarray(case["sample_step"], dtype=int)
    return compare_pours(np.asarray(case["time_s"], dtype=float), case["poured_l"], mod[idx])["rms_l"]


def fit_discharge_law(cases, coefficients=None, exponents=None) -> dict:
    """C_1 and k of C_d(V) = C_1 (V / 1 l)^k minimizing the mean RMS over ``cases`` (as for
    :func:`fit_discharge_coefficient`); grid search, 0.01 in C_1 and 0.05 in k by default, then
    0.01 in k around the best.

    Returns ``{"best": (C_1, k), "mean_rms_l": float, "per_case_rms_l": [...]}``.
    """
    coefficients = np.round(np.arange(0.15, 1.0001, 0.01), 4) if coefficients is None else np.asarray(coefficients)
    exponents = np.round(np.arange(0.0, 1.5001, 0.05), 4) if exponents is None else np.asarray(exponents)

    def mean_rms(c1, k):
        return float(np.mean([_case_rms(case, c1, k) for case in cases]))

    scores = {(float(c1), float(k)): mean_rms(c1, k) for k in exponents for c1 in coefficients}
    c1, k = min(scores, key=scores.get)
    for k_fine in np.round(np.arange(k - 0.04, k + 0.04001, 0.01), 4):
        for c_fine in np.round(np.arange(c1 - 0.02, c1 + 0.02001, 0.01), 4):
            if k_fine >= 0 and 0 < c_fine <= 1 and (float(c_fine), float(k_fine)) not in scores:
                scores[(float(c_fine), float(k_fine))] = mean_rms(c_fine, k_fine)
    c1, k = min(scores, key=scores.get)
    return {"best": (c1, k), "mean_rms_l": scores[(c1, k)],
            "per_case_rms_l": [_case_rms(case, c1, k) for case in cases]}


def fit_discharge_coefficient(cases, grid=None) -> dict:
    """Constant C_d minimizing the mean RMS over ``cases`` (each: dict with ``tilt_every_step_rad``, ``volume_l``,
    ``time_step_s``, ``time_s`` and ``poured_l`` of a reference run); grid search, 0.01 steps by default.

    Returns ``{"best": C_d, "grid": [...], "mean_rms_l": [...], "per_case_best": [...]}``.
    """
    grid = np.round(np.arange(0.15, 1.0001, 0.01), 4) if grid is None else np.asarray(grid, dtype=float)
    rms = np.array([[_case_rms(case, cd, 0.0) for cd in grid] for case in cases])
    mean = rms.mean(axis=0)
    return {"best": float(grid[int(np.argmin(mean))]), "grid": grid.tolist(), "mean_rms_l": mean.tolist(),
            "per_case_best": [float(grid[int(np.argmin(r))]) for r in rms], "per_case_rms_l": rms.tolist()}
