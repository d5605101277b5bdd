"""Speed of the pouring physics: simulated seconds per wall second for whole rollouts, one core.

Prints JSON. Each rollout builds a fresh world (bottle held by the kinematic
stand-in, glass on the scale on the table), tilts the bottle about its mouth
from 45 deg to the pour angle, holds, tilts back and lets everything settle
(the same profile as the physics tests), then reads the sensors.

Rows:
- ``baseline_empty``: the same scene and profile with an empty bottle (no
  particles at all): the floor this machine gives any pouring rollout.
- ``reduced_pour_0.2l``: the default model (reduced in-bottle liquid, particles
  outside), pour angle chosen so that about 0.2 l leaves (the task's pour).
- ``reduced_overpour_110deg``: the same, tilted to 110 deg (pours far more).
- ``all_particle``: the reference (hollow open-top jar filled with particles).
- ``arm_baseline_empty`` / ``arm_reduced``: the default model on the Talos arm
  (bottle welded to the flange, IK path tilting it about its mouth to 100 deg),
  with an empty and a half-full bottle.
- ``task_execute``: one whole :meth:`PouringTask.execute` (fresh world,
  settle and tare, F/T before, the DMP tracked, liquid settled, F/T after) of
  the DMP fitted to the teacher's demonstration at a corner query, what every
  learner's rollout costs. ``cpu_s_min`` is the best of ``--execute-repeats``
  identical rollouts (deterministic), the least disturbed by other processes;
  ``sim_s`` counts the physics steps of one more, untimed, execution. Its
  ``bare_scene`` is the baseline measured in the same run: the same scene
  built and stepped as many times with the arm holding still
  (``cpu_ratio_to_bare_stepping``). The task runs with its default (noisy)
  sensor models.

``sim_s_per_cpu_s`` divides by this process's CPU time: on a shared machine it
is the rate one free core would give; ``sim_s_per_wall_s`` is what this run saw.

Usage: python benchmarks/bench_pouring.py [--volumes 0.3 1.0] [--repeats 1] [--execute-repeats 3]
       [--rows stand arm task]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import pybullet as p

from kinpractice.tasks.pouring.glass import GlassShape, ScaleShape
from kinpractice.tasks.pouring.liquid import BottleShape, ReducedLiquid
from kinpractice.tasks.pouring.scene import build_stand_scene, liquid_left_from_forces_l, mouth_pivot_pose

REFERENCE_JAR = BottleShape(sections=((0.0, 0.10, 0.03),), empty_mass_kg=0.15)


def _profile(pour_deg: float):
    return [(45.0, pour_deg, 5.0), (pour_deg, pour_deg, 1.5), (pour_deg, 45.0, 1.0), (45.0, 45.0, 2.0)]


def angle_pouring(volume_l: float, target_l: float = 0.2, dt: float = 1.0 / 240.0) -> float:
    """Pour angle (deg) at which the reduced model alone pours ``target_l`` with the profile (bisection)."""

    def poured(deg):
        liquid = ReducedLiquid(BottleShape(), volume_l)
        for a, b, seconds in _profile(deg):
            n = int(round(seconds / dt))
            for k in range(n):
                liquid.step(np.radians(a + (b - a) * (k + 1) / n), dt)
        return (liquid.initial_units - liquid.units) * liquid.unit_volume_l

    lo, hi = 45.0, 150.0
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if poured(mid) < target_l else (lo, mid)
    return 0.5 * (lo + hi)


def rollout(client: int, volume_l: float, mode: str, shape: BottleShape, unit_l: float, pour_deg: float, seed: int = 0):
    glass_xy = (0.6, 0.0)
    rim = 0.75 + ScaleShape().base_height_m + 0.002 + ScaleShape().pan_height_m + GlassShape().bottom_m + GlassShape().height_m
    mouth = np.array([glass_xy[0] - 0.03, glass_xy[1], rim + 0.10])
    t_build = time.perf_counter()
    o, rot = mouth_pivot_pose(mouth, np.radians(45.0), shape)
    scene = build_stand_scene(
        client, volume_l, glass_xy, mode=mode, bottle_shape=shape, unit_volume_l=unit_l, seed=seed,
        bottle_origin_m=o, bottle_rotation=rot, settle_s=1.0,
    )
    build_s = time.perf_counter() - t_build
    ph = scene.physics
    f_before = scene.holder.load_force_N()
    profile = _profile(pour_deg)
    steps = 0
    max_live = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for a, b, seconds in profile:
        n = int(round(seconds / ph.time_step_s))
        for k in range(n):
            scene.set_bottle_pose(*mouth_pivot_pose(mouth, np.radians(a + (b - a) * (k + 1) / n), shape))
            scene.step()
            steps += 1
            if k % 24 == 0:
                max_live = max(max_live, int(np.count_nonzero((ph.pool.state > 0) & ~ph.pool.static)))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    truth = ph.ground_truth()
    sim_s = steps * ph.time_step_s
    return {
        "mode": mode,
        "pour_deg": round(pour_deg, 2),
        "volume_l": volume_l,
        "unit_volume_ml": unit_l * 1e3,
        "particles_created": len(ph.pool.ids),
        "particles_released": ph.pool.n_released,
        "max_dynamic_particles": max_live,
        "sim_s": round(sim_s, 3),
        "wall_s": round(wall, 3),
        "build_wall_s": round(build_s, 3),
        "cpu_s": round(cpu, 3),
        "sim_s_per_wall_s": round(sim_s / wall, 2),
        "sim_s_per_cpu_s": round(sim_s / cpu, 2),
        "glass_true_l": truth.litres()["glass_l"],
        "scale_l": round(ph.scale.read_kg(), 5),
        "left_true_l": truth.left_bottle * truth.unit_volume_l,
        "ft_left_l": round(liquid_left_from_forces_l(f_before, scene.holder.load_force_N()), 5),
    }


def arm_rollout(volume_l: float, pour_deg: float, seed: int = 0):
    """The same liquid on the Talos arm: bottle welded to the flange, tilted about its mouth by an IK path."""
    from kinpractice.primitives.quaternion import quaternion_from_matrix
    from kinpractice.sim import Arm, PhysicsSettings, World, WristFTSensor
    from kinpractice.tasks.pouring.bottle import bottle_com_in_bottle_frame_m, create_bottle
    from kinpractice.tasks.pouring.glass import Scale, create_glass
    from kinpractice.tasks.pouring.scene import PouringPhysics, add_floor_and_table

    shape, glass_shape = BottleShape(), GlassShape()
    t_build = time.perf_counter()
    with World(settings=PhysicsSettings(timestep_s=1 / 240, solver_iterations=10), ground=False) as world:
        cid = world.client_id
        arm = Arm(world, base_position_m=(0.0, 0.0, 1.0))
        flange = arm.flange_matrix()
        tool_rot = flange[:3, :3].T
        com_to_mouth = np.array([0.0, 0.0, shape.mouth_z_m - bottle_com_in_bottle_frame_m(shape)[2]])
        mouth = flange[:3, 3] + com_to_mouth
        floor, table = add_floor_and_table(cid, (0.6, 0.2), (0.35, 0.5), 0.70)
        scale = Scale(cid, (mouth[0], mouth[1] - 0.06, 0.70))
        glass = create_glass(cid, glass_shape, scale.pan_top_xyz_m)
        bottle = create_bottle(cid, shape, round(volume_l / 0.002) * 0.002)
        arm.attach_tool(bottle, (0.0, 0.0, 0.0), quaternion_from_matrix(tool_rot))
        ph = PouringPhysics(cid, bottle, shape, volume_l, glass, glass_shape, scale,
                            (floor, table, scale.base, scale.pan), seed=seed)
        world.add_pre_step(ph.pre_step)
        world.add_post_step(ph.post_step)
        ft = WristFTSensor(arm)
        arm.hold()
        world.step(240)
        scale.tare()
        f_before = ft.measure(60).force_n
        degs = np.concatenate([np.linspace(0, pour_deg, 200), np.full(60, pour_deg), np.linspace(pour_deg, 0, 80)])
        c, s_ = np.cos(np.radians(degs)), np.sin(np.radians(degs))
        rots = [np.array([[1, 0, 0], [0, ci, -si], [0, si, ci]]) for ci, si in zip(c, s_)]
        q, ok, _, _ = arm.ik_path(np.array([mouth - r @ com_to_mouth for r in rots]),
                                  quaternion_from_matrix(np.array([r @ tool_rot.T for r in rots])),
                                  q_init=arm.joint_positions())
        build_s = time.perf_counter() - t_build
        t0, c0, s0 = time.perf_counter(), time.process_time(), world.time_s
        arm.track(np.linspace(0.0, 8.0, len(degs)), q, settle_s=1.5)
        f_after = ft.measure(60).force_n
        wall, cpu, sim_s = time.perf_counter() - t0, time.process_time() - c0, world.time_s - s0
        truth = ph.ground_truth()
        return {
            "mode": "reduced", "pour_deg": pour_deg, "volume_l": volume_l, "ik_ok": bool(ok.all()),
            "particles_created": len(ph.pool.ids), "particles_released": ph.pool.n_released,
            "sim_s": round(sim_s, 3), "wall_s": round(wall, 3), "cpu_s": round(cpu, 3), "build_wall_s": round(build_s, 3),
            "sim_s_per_wall_s": round(sim_s / wall, 2), "sim_s_per_cpu_s": round(sim_s / cpu, 2),
            "glass_true_l": truth.litres()["glass_l"], "scale_l": round(scale.read_kg(), 5),
            "left_true_l": truth.left_bottle * truth.unit_volume_l,
            "ft_left_l": round(liquid_left_from_forces_l(f_before, f_after), 5),
        }


def task_execute_rollout(volume_l: float, repeats: int, seed: int = 0):
    """CPU time of PouringTask.execute for the DMP of the teacher's demonstration at the (x_min, y_min, v) corner."""
    from kinpractice.sim.world import World
    from kinpractice.tasks.pouring.records import fit_demonstration
    from kinpractice.tasks.pouring.task import PouringTask

    task = PouringTask()
    query = np.array([task.config.x_range_m[0], task.config.y_range_m[0], volume_l])
    t0 = time.process_time()
    dmp = fit_demonstration(task.demonstrate(query, seed=seed))
    demo_cpu = time.process_time() - t0
    cpu, wall, outcomes = [], [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        outcomes.append(task.execute(dmp, query, seed=seed))
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - t0)
    # The rollout is deterministic: count its physics steps once more, outside the timed runs.
    steps = {"n": 0}
    original = World.step

    def counting_step(self, n: int = 1) -> None:
        steps["n"] += int(n)
        original(self, n)

    World.step = counting_step
    try:
        counted = task.execute(dmp, query, seed=seed)
    finally:
        World.step = original
    out = outcomes[0]
    if any(o.reward != out.reward or o.measurements != out.measurements for o in outcomes[1:] + [counted]):
        raise RuntimeError("PouringTask.execute is not deterministic for one seed: the timing rows are not comparable")
    sim_s = steps["n"] * task.config.timestep_s
    cpu_min, wall_min = min(cpu), min(wall)
    bare = bare_scene_stepping(task, query, steps["n"], repeats, seed)
    return {
        "query": query.tolist(), "seed": seed, "demonstration_cpu_s": round(demo_cpu, 3),
        "reward": out.reward, "failure": out.failure,
        "glass_l": out.measurements.get("glass_l"), "spill_l": out.measurements.get("spill_l"),
        "tracked_steps": int(len(out.trajectory["t"])), "physics_steps": steps["n"], "sim_s": round(sim_s, 3),
        "repeats": repeats, "cpu_s": [round(c, 3) for c in cpu], "cpu_s_min": round(cpu_min, 3),
        "cpu_s_median": round(float(np.median(cpu)), 3), "wall_s_min": round(wall_min, 3),
        "sim_s_per_cpu_s": round(sim_s / cpu_min, 2), "sim_s_per_wall_s": round(sim_s / wall_min, 2),
        "sensors": task.sensor_model.name, "bare_scene": bare,
        "cpu_ratio_to_bare_stepping": round(cpu_min / bare["cpu_s_min"], 3),
    }


def bare_scene_stepping(task, query, n_steps: int, repeats: int, seed: int = 0) -> dict:
    """The baseline of ``task_execute``: build the same scene and step it ``n_steps`` times, the arm holding.

    Same world, arm, bottle, glass and scale, the same physics callbacks (the liquid stays in the
    upright bottle, so nothing is released): what any rollout of this scene costs before the
    movement, the liquid and the sensors' reading add theirs.
    """
    from kinpractice.tasks.pouring.rig import PouringScene

    cpu = []
    for _ in range(repeats):
        c0 = time.process_time()
        with PouringScene(task.config, query[:2], query[2], seed, renderable=False, sensors=task.sensor_model) as sc:
            sc.arm.hold()
            sc.world.step(int(n_steps))
        cpu.append(time.process_time() - c0)
    sim_s = n_steps * task.config.timestep_s
    return {"physics_steps": int(n_steps), "sim_s": round(sim_s, 3), "cpu_s": [round(c, 3) for c in cpu],
            "cpu_s_min": round(min(cpu), 3), "sim_s_per_cpu_s": round(sim_s / min(cpu), 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--volumes", type=float, nargs="+", default=[0.3, 1.0], help="bottle fills, litres")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--execute-repeats", type=int, default=3, help="timed PouringTask.execute runs per volume")
    ap.add_argument("--rows", nargs="+", choices=("stand", "arm", "task"), default=["stand", "arm", "task"],
                    help="row groups: stand (kinematic holder), arm (IK path on the arm), task (PouringTask.execute)")
    args = ap.parse_args()
    if args.repeats < 1 or args.execute_repeats < 1:
        raise SystemExit("--repeats and --execute-repeats must be >= 1")
    # pybullet's C code prints to file descriptor 1 ("argv[0]=" per BulletClient): keep stdout for the JSON only.
    json_out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    client = p.connect(p.DIRECT)
    rows = []
    for _ in range(args.repeats):
        if "stand" in args.rows:
            rows.append({"name": "baseline_empty", **rollout(client, 0.0, "reduced", BottleShape(), 0.002, 110.0)})
            for v in args.volumes:
                rows.append({"name": "reduced_pour_0.2l",
                             **rollout(client, v, "reduced", BottleShape(), 0.002, angle_pouring(v))})
                rows.append({"name": "reduced_overpour_110deg",
                             **rollout(client, v, "reduced", BottleShape(), 0.002, 110.0)})
            rows.append({"name": "all_particle", **rollout(client, 0.12, "particles", REFERENCE_JAR, 0.001, 110.0)})
        if "arm" in args.rows:
            rows.append({"name": "arm_baseline_empty", **arm_rollout(0.0, 100.0)})
            rows.append({"name": "arm_reduced", **arm_rollout(0.5, 100.0)})
    p.disconnect(client)
    if "task" in args.rows:
        for v in args.volumes:
            rows.append({"name": "task_execute", **task_execute_rollout(v, args.execute_repeats)})
    print(json.dumps({"cpu_count": os.cpu_count(), "load_avg_1min": os.getloadavg()[0], "rollouts": rows}, indent=1),
          file=json_out, flush=True)


if __name__ == "__main__":
    main()
