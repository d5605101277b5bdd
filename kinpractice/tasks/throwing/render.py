"""Pictures of a throw: the arm with its spoon (in the physics, as every throw), ball, basket -> GIF."""

from __future__ import annotations

from pathlib import Path

import numpy as np


class _ClientWorld:
    """What :class:`kinpractice.sim.camera.Camera` needs of a world: a ``client`` attribute."""

    def __init__(self, client):
        self.client = client


def throw_camera_points(task, rec, target_xy) -> np.ndarray:
    """Points (metres) a throw's picture must show: the spoon's path, the ball's flight, the basket's rim.

    ``rec`` is the :class:`~kinpractice.tasks.throwing.scene.ThrowRecord` of
    the same throw simulated without pictures.
    """
    pts = [np.asarray(rec.tool_positions_m, float).reshape(-1, 3),
           np.asarray(rec.ball_positions_m, float).reshape(-1, 3)]
    if target_xy is not None:
        b = task.scene.basket_at(target_xy)
        a = np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False)
        ring = np.stack([b.centre_xy_m[0] + b.outer_radius_m * np.cos(a),
                         b.centre_xy_m[1] + b.outer_radius_m * np.sin(a), np.full(8, b.height_m)], axis=1)
        pts += [ring, ring * np.array([1.0, 1.0, 0.0])]  # rim and foot
    pts = np.concatenate(pts)
    return pts[np.all(np.isfinite(pts), axis=1)]


def throw_view_direction(points_m: np.ndarray) -> np.ndarray:
    """From where the camera looks: across the throw (perpendicular to its horizontal span), a little above."""
    span = points_m[:, :2].max(axis=0) - points_m[:, :2].min(axis=0)
    along = np.array([1.0, 0.0]) if span[0] >= span[1] else np.array([0.0, 1.0])
    across = np.array([-along[1], along[0]])
    if across.sum() < 0:
        across = -across
    return np.array([across[0], across[1], 0.2])


def render_throw(task, movement, query, out_path, seed: int = 0, fps: float = 20.0, width: int = 640,
                 height: int = 480, frames_out: list | None = None) -> dict:
    """Execute one throw and write a GIF of it; returns the throw's measurements (plus ``frames``).

    The arm and its spoon are loaded with their visual shapes (a picture throw
    builds a world of its own, see :func:`~kinpractice.tasks.throwing.scene.simulate_throw`).
    The camera is framed on the spoon's path and the ball's flight, found by
    simulating the same throw once without pictures first.
    ``frames_out``: a list that receives the frames (for a side-by-side
    picture); ``out_path`` None writes no file.
    """
    from kinpractice.sim.camera import Camera
    from kinpractice.tasks.throwing.arm_path import ARM_BASE_POSITION_M, ARM_BASE_QUAT_WXYZ, plan_joint_path, spoon_chain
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
    preview = simulate_throw(task.scene, path.positions_m, path.quats_wxyz, target, seed=seed,
                             joint_path=(path.q, path.qd), arm_base_position_m=ARM_BASE_POSITION_M,
                             arm_base_quat_wxyz=ARM_BASE_QUAT_WXYZ)
    points = throw_camera_points(task, preview, target)
    state = {}
    frames = [] if frames_out is None else frames_out
    every = max(1, int(round(1.0 / (fps * dt))))

    def setup(c):
        state["camera"] = Camera.framed(_ClientWorld(c), points, throw_view_direction(points), width=width,
                                        height=height, margin=1.05)
        frames.append(state["camera"].frame())

    def on_step(c, i, t):
        if i % every == 0:
            frames.append(state["camera"].frame())

    rec = simulate_throw(task.scene, path.positions_m, path.quats_wxyz, target, seed=seed, setup=setup,
                         on_step=on_step, with_surface_bodies=True, joint_path=(path.q, path.qd),
                         arm_base_position_m=ARM_BASE_POSITION_M,
                             arm_base_quat_wxyz=ARM_BASE_QUAT_WXYZ)
    if out_path is not None:
        Camera.save_gif(frames, Path(out_path), fps=fps)
    out = {"frames": len(frames), "landed": bool(rec.landed), "failure": rec.failure}
    if rec.landed:
        out.update(landing_x=float(rec.landing_centre_m[0]), landing_y=float(rec.landing_centre_m[1]))
    return out
