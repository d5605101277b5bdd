"""Pictures of a throw: the arm with its spoon (in the physics, as every throw), ball, basket -> GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class _ClientWorld:
    """What :class:`kinpractice.sim.camera.Camera` needs of a world: a ``client`` attribute."""

    def __init__(self, client):
        self.client = client


def render_throw(task, movement, query, out_path, seed: int = 0, fps: float = 20.0, width: int = 320,
                 height: int = 240) -> dict:
    """Execute one throw and write a GIF of it; returns the throw's measurements (plus ``frames``).

    The arm and its spoon are loaded with their visual shapes (a picture throw
    builds a world of its own, see :func:`~kinpractice.tasks.throwing.scene.simulate_throw`).
    """
    from kinpractice.sim.camera import Camera
    from kinpractice.tasks.throwing.arm_path import ARM_BASE_POSITION_M, plan_joint_path, spoon_chain
    from kinpractice.tasks.throwing.scene import simulate_throw
    from kinpractice.tasks.throwing.task import DEMO_Q_START

    target = task.target_xy(query)
    dt = task.scene.timestep_s
    traj = movement.rollout(dt=dt)
    path = plan_joint_path(spoon_chain(), np.asarray(traj.t), np.asarray(traj.positions),
                           np.asarray(traj.quaternions), DEMO_Q_START, ik_rate_hz=task.ik_rate_hz,
                           velocity_margin=task.velocity_margin)
    if path.failure is not None:
        raise ValueError(f"this throw cannot be executed, nothing to render: {path.failure}")
    state = {}
    frames = []
    every = max(1, int(round(1.0 / (fps * dt))))

    def setup(c):
        state["camera"] = Camera(_ClientWorld(c), eye_m=(0.6, 2.4, 1.4), target_m=(0.0, 0.2, 0.7),
                                 width=width, height=height)
        frames.append(state["camera"].frame())

    def on_step(c, i, t):
        if i % every == 0:
            frames.append(state["camera"].frame())

    rec = simulate_throw(task.scene, path.positions_m, path.quats_wxyz, target, seed=seed, setup=setup,
                         on_step=on_step, with_surface_bodies=True, joint_path=(path.q, path.qd),
                         arm_base_position_m=ARM_BASE_POSITION_M)
    Camera.save_gif(frames, Path(out_path), fps=fps)
    out = {"frames": len(frames), "landed": bool(rec.landed), "failure": rec.failure}
    if rec.landed:
        out.update(landing_x=float(rec.landing_centre_m[0]), landing_y=float(rec.landing_centre_m[1]))
    return out
