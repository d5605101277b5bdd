"""Speed of one whole throw (DMP rollout, IK path, physics to landing) in simulated seconds per second.

Prints JSON. "Simulated seconds" are the settling period plus the motion and
flight up to landing (``steps`` * time step). Every rate is given in process
CPU time (``time.process_time``: what one core spends; the machine is shared,
so this is the fair "one core" measure) and in wall time.

``throw``: :meth:`ThrowingTask.execute` as a learning run calls it, one throw
after another in one process: the Talos arm holding the elastic spoon and the
ball are bodies of the physics (the arm's position controller at the URDF
efforts); each throw keeps the arm and ball for the next one, reset to rest
(see :func:`~kinpractice.tasks.throwing.scene.simulate_throw`), and the ball's
flight is integrated in numpy once nothing can touch it.
``throw_new_world``: the same throw after the world was emptied (arm and ball
built anew, as for a learning run's first throw); the benchmark checks that
both give the same measurements.

Baseline in the same run (``bare_pybullet_loop``): bare pybullet stepping of
the same scene -- the same arm-with-spoon URDF and ball in a freshly reset
client of its own, every step of the throw (settling, motion, the flight to the
landing) stepped by pybullet, with nothing in the loop but ``stepSimulation``,
the arm's motor commands and the hinge spring (no read-back, no world
building, no IK, no DMP). ``throw_over_bare_cpu`` says how far the whole task is
above that loop (below 1: the numpy flight saves more than the task adds).
``parts_cpu_ms`` splits a throw into DMP rollout, joint path (IK, spline,
limits, forward kinematics) and physics (world reset + stepping + measuring).

Target: at least 50x faster than real time on one core.

Run: ``python benchmarks/bench_throwing.py [--repeats 20]``.
"""

import argparse
import json
import time

import numpy as np
import pybullet

from kinpractice.tasks.throwing import ThrowingTask, simulate_throw
from kinpractice.tasks.throwing._session import fresh_client
from kinpractice.tasks.throwing.arm_path import (ARM_BASE_POSITION_M, ARM_BASE_QUAT_WXYZ, default_spoon_chain,
                                                 plan_joint_path)
from kinpractice.tasks.throwing.task import DEMO_Q_START


def _clock():
    return time.process_time(), time.perf_counter()


def _rates(sim_s, cpus, walls) -> dict:
    """Simulated seconds per CPU / wall second over all throws (``sim_s``: each throw's)."""
    return {
        "cpu_ms_per_throw_median": round(1e3 * float(np.median(cpus)), 3),
        "wall_ms_per_throw_median": round(1e3 * float(np.median(walls)), 3),
        "realtime_factor_cpu": round(float(np.sum(sim_s) / np.sum(cpus)), 1),
        "realtime_factor_wall": round(float(np.sum(sim_s) / np.sum(walls)), 1),
    }


def whole_throws(task, dmp, query, repeats: int, first_seed: int = 0):
    cpus, walls, outs = [], [], []
    for seed in range(first_seed, first_seed + repeats):
        c0, w0 = _clock()
        out = task.execute(dmp, query, seed=seed)
        c1, w1 = _clock()
        cpus.append(c1 - c0)
        walls.append(w1 - w0)
        outs.append(out)
    return cpus, walls, outs


def parts(task, dmp, target_xy, repeats: int, first_seed: int = 0):
    """CPU milliseconds (median) of the three stages of :meth:`ThrowingTask.execute`."""
    dt = task.scene.timestep_s
    t_roll, t_plan, t_sim = [], [], []
    for seed in range(first_seed, first_seed + repeats):
        c0 = time.process_time()
        traj = dmp.rollout(dt=dt)
        c1 = time.process_time()
        path = plan_joint_path(default_spoon_chain(), np.asarray(traj.t), np.asarray(traj.positions),
                               np.asarray(traj.quaternions), DEMO_Q_START, ik_rate_hz=task.ik_rate_hz,
                               velocity_margin=task.velocity_margin)
        c2 = time.process_time()
        rec = simulate_throw(task.scene, path.positions_m, path.quats_wxyz, target_xy, seed=seed,
                             joint_path=(path.q, path.qd), arm_base_position_m=ARM_BASE_POSITION_M)
        c3 = time.process_time()
        t_roll.append(c1 - c0)
        t_plan.append(c2 - c1)
        t_sim.append(c3 - c2)
    ms = lambda v: round(1e3 * float(np.median(v)), 3)  # noqa: E731
    return {"dmp_rollout": ms(t_roll), "joint_path": ms(t_plan), "physics": ms(t_sim)}, path, rec


_BARE: list = []


def _bare_client(dt: float, solver_iterations: int):
    """A second DIRECT connection, fully reset, with the throw's engine parameters.

    Separate from the task's own connection, so the baseline does not empty the
    world the task keeps between throws.
    """
    from kinpractice.sim.world import PhysicsSettings, apply_settings
    from kinpractice.tasks.throwing._session import BoundClient

    if not _BARE:
        _BARE.append(BoundClient(pybullet.connect(pybullet.DIRECT)))
    c = _BARE[0]
    c.empty(full_reset=True)
    apply_settings(c.client_id, PhysicsSettings(timestep_s=dt, solver_iterations=solver_iterations))
    return c


def bare_loop(task, path, rec, seed: int, repeats: int = 1):
    """The same scene stepped in bare pybullet (see module docstring).

    The arm holding the spoon (the throw's own URDF), the ball in the cup, every
    step of the throw (settling, motion, flight to the landing) stepped by pybullet
    with the arm's motor commands and the hinge torque, nothing read back but the
    hinge state the spring needs. Returns CPU and wall seconds of the loop, CPU
    seconds inside ``stepSimulation``, and the ball's position after the last step.
    """
    from kinpractice.sim._silence import c_stdout_silenced
    from kinpractice.sim.arm import POSITION_GAIN, VELOCITY_GAIN
    from kinpractice.tasks.throwing.arm_body import SPOON_FRICTION, arm_with_spoon_urdf_path

    scene = task.scene
    s = scene.spoon
    dt = scene.timestep_s
    n_settle, n_motion = rec.settle_steps, len(path.q)
    n_after = len(rec.t_s) - (n_motion - 1)
    r = scene.ball_radius_m
    offset_s = np.array([s.cup_half_extents_m[0] + s.handle_length_m, 0.0, s.cup_half_extents_m[2] + r + 1e-4])
    offset_s[:2] += np.random.default_rng(seed).normal(0.0, scene.ball_placement_noise_m, size=2)
    from kinpractice.primitives.quaternion import qrotate

    ball_start = (path.positions_m[0] + qrotate(path.quats_wxyz[0], offset_s)).tolist()
    k, c_hinge, phi0 = s.stiffness_nm_per_rad, s.damping_nms_per_rad, s.rest_angle_rad
    c_settle = max(2.0 * np.sqrt(k * s.hinge_inertia_kg_m2), c_hinge)
    targets_q, targets_qd = path.q.tolist(), path.qd.tolist()
    cpus, walls, steps_only = [], [], []
    for _ in range(repeats):
        c = _bare_client(dt, scene.solver_iterations)
        with c_stdout_silenced():
            w, x, y, z = ARM_BASE_QUAT_WXYZ
            arm = c.loadURDF(arm_with_spoon_urdf_path(s), basePosition=list(ARM_BASE_POSITION_M),
                             baseOrientation=[x, y, z, w], useFixedBase=True, flags=c.URDF_USE_INERTIA_FROM_FILE)
        joints = list(range(7))
        hinge = 7
        for j, a in zip(joints, path.q[0]):
            c.resetJointState(arm, j, float(a), 0.0)
        for j in range(-1, c.getNumJoints(arm)):
            c.changeDynamics(arm, j, linearDamping=0.0, angularDamping=0.0)
        for link in (6, hinge):  # the handle is part of the last arm link, the cup hangs on the hinge
            c.changeDynamics(arm, link, lateralFriction=SPOON_FRICTION, restitution=0.0, rollingFriction=0.0,
                             spinningFriction=0.0)
        c.setJointMotorControl2(arm, hinge, c.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)
        efforts = [c.getJointInfo(arm, j)[10] for j in joints]
        ball = c.createMultiBody(scene.ball_mass_kg, c.createCollisionShape(c.GEOM_SPHERE, radius=r), -1,
                                 basePosition=ball_start)
        c.changeDynamics(ball, -1, linearDamping=0.0, angularDamping=0.0, lateralFriction=scene.ball_friction,
                         restitution=0.0, rollingFriction=0.0, spinningFriction=0.0)
        cid = c.client_id
        step, get_joint, set_motor = pybullet.stepSimulation, pybullet.getJointState, pybullet.setJointMotorControl2
        set_motors, pc, torque = pybullet.setJointMotorControlArray, pybullet.POSITION_CONTROL, pybullet.TORQUE_CONTROL
        gains = dict(forces=efforts, positionGains=[POSITION_GAIN] * 7, velocityGains=[VELOCITY_GAIN] * 7,
                     physicsClientId=cid)
        in_step = 0.0
        clock = time.process_time
        c0, w0 = _clock()
        set_motors(arm, joints, pc, targetPositions=targets_q[0], targetVelocities=[0.0] * 7, **gains)
        for _ in range(n_settle):
            phi, dphi = get_joint(arm, hinge, cid)[:2]
            set_motor(arm, hinge, torque, force=-k * (phi - phi0) - c_settle * dphi, physicsClientId=cid)
            s0 = clock()
            step(cid)
            in_step += clock() - s0
        for i in range(n_motion - 1):
            set_motors(arm, joints, pc, targetPositions=targets_q[i + 1], targetVelocities=targets_qd[i + 1], **gains)
            phi, dphi = get_joint(arm, hinge, cid)[:2]
            set_motor(arm, hinge, torque, force=-k * (phi - phi0) - c_hinge * dphi, physicsClientId=cid)
            s0 = clock()
            step(cid)
            in_step += clock() - s0
        set_motors(arm, joints, pc, targetPositions=targets_q[-1], targetVelocities=[0.0] * 7, **gains)
        for _ in range(n_after):
            phi, dphi = get_joint(arm, hinge, cid)[:2]
            set_motor(arm, hinge, torque, force=-k * (phi - phi0) - c_hinge * dphi, physicsClientId=cid)
            s0 = clock()
            step(cid)
            in_step += clock() - s0
        c1, w1 = _clock()
        cpus.append(c1 - c0)
        walls.append(w1 - w0)
        steps_only.append(in_step)
        final = np.array(c.getBasePositionAndOrientation(ball)[0])
    return cpus, walls, steps_only, final


def main(repeats: int = 20) -> dict:
    task = ThrowingTask()
    demo = task.demonstrate(seed=0)
    query = task.query_for_target([0.25, 0.25])
    target = task.target_xy(query)
    task.execute(demo.dmp, query)  # warm-up (URDF chain cache, imports, connection)
    dt = task.scene.timestep_s
    cpus, walls, steps, split = [], [], [], {"dmp_rollout": [], "joint_path": [], "physics": []}
    cold_cpus, cold_walls = [], []
    b_cpus, b_walls, b_steps, b_n = [], [], [], []
    # Interleaved (throw, its parts, its bare loop, the throw in a new world) per seed:
    # the machine's load changes by tens of percent within a minute, so the ratios
    # compare like with like.
    for seed in range(repeats):
        # As in a learning run: the previous throw (same start pose) left its world.
        c, w, outs = whole_throws(task, demo.dmp, query, 1, first_seed=seed)
        if outs[0].failed:
            raise RuntimeError(f"the benchmark throw failed: {outs[0].failure}")
        cpus += c
        walls += w
        steps.append(int(round(task.scene.settle_s / dt)) + outs[0].trajectory["t"].shape[0])
        parts_ms, path, rec = parts(task, demo.dmp, target, 1, first_seed=seed)
        for key, v in parts_ms.items():
            split[key].append(v)
        bc, bw, bs, final = bare_loop(task, path, rec, seed)
        # The bare loop steps the same scene, its ball's flight too, in pybullet; the throw
        # integrates the flight in numpy once nothing can touch the ball: the same ball
        # path to rounding (the tests bound the landing to 1 mm; ~1e-9 m seen), so 1e-6 m here.
        if not np.allclose(final, rec.ball_positions_m[-1], rtol=0.0, atol=1e-6):
            raise RuntimeError(f"the bare loop is not the throw's scene: ball ends at {final}, "
                               f"the throw's at {rec.ball_positions_m[-1]}")
        b_cpus += bc
        b_walls += bw
        b_steps += bs
        b_n.append(rec.settle_steps + len(rec.t_s))
        # The same throw in an emptied world (spoon and ball built anew): a learning run's
        # first throw, or every throw when the start orientation changes from throw to throw.
        fresh_client(dt, task.scene.solver_iterations)
        c, w, cold = whole_throws(task, demo.dmp, query, 1, first_seed=seed)
        if cold[0].measurements != outs[0].measurements:
            raise RuntimeError("the throw in a new world differs from the throw in the kept world")
        cold_cpus += c
        cold_walls += w
    sim = np.array(steps) * dt
    bare_sim = np.array(b_n) * dt
    throw = _rates(sim, cpus, walls)
    throw_new_world = _rates(sim, cold_cpus, cold_walls)
    bare = _rates(bare_sim, b_cpus, b_walls)
    bare["realtime_factor_cpu_inside_stepSimulation"] = round(float(np.sum(bare_sim) / np.sum(b_steps)), 1)
    per_step_throw = float(np.sum(cpus)) / float(np.sum(steps))
    per_step_bare = float(np.sum(b_cpus)) / float(np.sum(b_n))
    per_step_inside = float(np.sum(b_steps)) / float(np.sum(b_n))
    result = {
        "benchmark": "throwing_whole_throw",
        "repeats": repeats,
        "timestep_s": dt,
        "steps_per_throw": sorted(set(steps)),
        "steps_settle": rec.settle_steps,
        "steps_with_arm_after_settle": rec.spoon_steps,
        "steps_ball_alone_integrated_in_numpy": len(rec.t_s) - rec.spoon_steps,
        "tracking_error_rad": round(float(outs[0].measurements["tracking_error_rad"]), 4),
        "peak_torque_fraction": round(float(outs[0].measurements["peak_torque_fraction"]), 3),
        "simulated_s_per_throw_mean": round(float(np.mean(sim)), 4),
        "throw": throw,
        "throw_new_world": throw_new_world,
        "throw_cpu_us_per_step": round(1e6 * per_step_throw, 1),
        "parts_cpu_ms_median": {k: round(float(np.median(v)), 3) for k, v in split.items()},
        "bare_pybullet_loop": bare,
        "bare_cpu_us_per_step": round(1e6 * per_step_bare, 1),
        "stepSimulation_cpu_us_per_step": round(1e6 * per_step_inside, 1),
        "throw_over_bare_cpu": round(per_step_throw / per_step_bare, 2),
        "throw_over_stepSimulation_cpu": round(per_step_throw / per_step_inside, 2),
        "target_realtime_factor": 50,
        "meets_target_cpu": throw["realtime_factor_cpu"] >= 50,
        "meets_target_wall": throw["realtime_factor_wall"] >= 50,
        "meets_target_cpu_new_world": throw_new_world["realtime_factor_cpu"] >= 50,
    }
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20, help="throws per measurement (default 20)")
    main(ap.parse_args().repeats)
