"""Pictures of pours: a camera framed on the bottle's lip and the glass, frames of a DMP's execution.

:func:`pour_camera` frames the part of the scene where the pour happens (the
lip at home and above the glass, the glass on its scale) from the side the
liquid flies across. :func:`render_pour` writes a GIF of the teacher's pour;
:func:`render_execution` executes a joint-space DMP in a renderable scene and
keeps its frames (the before/after-practice picture of
:mod:`kinpractice.experiments.before_after` is made of two of them).
"""

from __future__ import annotations

from kinpractice.sim.camera import DEFAULT_HEIGHT, DEFAULT_WIDTH

__all__ = ["pour_camera", "render_pour", "render_execution"]


def pour_camera(scene, glass_xy_m, width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT):
    """A camera that sees the bottle's lip (at home and pouring) and the glass on the scale.

    The bottle pours towards world -y (the teacher's convention), so the
    camera looks from +x, a little in front and above, across the stream.
    """
    from kinpractice.sim.camera import Camera

    gx, gy = (float(v) for v in glass_xy_m)
    top = scene.scale.top_z_m
    rim = top + scene.glass_shape.bottom_m + scene.glass_shape.height_m
    r = scene.glass_shape.outer_radius_m
    points = [scene.home_lip_m(), scene.pour_lip_m((gx, gy)), (gx - r, gy - r, top), (gx + r, gy + r, rim),
              (gx, gy, top - 0.02)]
    return Camera.framed(scene.world, points, view_from=(1.0, -0.35, 0.45), width=width, height=height,
                         margin=1.25)


def _filmed(task, q, seed: int, fps: float, width: int, height: int, move) -> tuple[list, float, object]:
    """Frames of one pour at query ``q``: ``move(scene)`` drives the arm, then the liquid settles.

    Returns ``(frames, scale reading in litres, what move returned)``.
    """
    from kinpractice.tasks.pouring.rig import PouringScene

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
        result = move(scene)
        scene.settle_liquid()
        scene.world.remove_post_step(grab)
        frames.append(camera.frame())
        glass_l = scene.scale_l()
    return frames, float(glass_l), result


def render_execution(task, dmp, query, seed: int = 0, fps: float = 10.0, width: int = DEFAULT_WIDTH,
                     height: int = DEFAULT_HEIGHT) -> tuple[list, dict]:
    """Execute ``dmp`` (joint space, 7 DoF) at ``query`` in a renderable scene; returns (frames, info).

    The same steps as :meth:`PouringTask.execute` (home pose, settle and
    tare, track, let the liquid settle) with a camera; ``info`` has the
    scale reading (litres) and the movement's duration (seconds). This is a
    picture: the reward is :meth:`PouringTask.execute`'s business.
    """
    q = task.check_query(query)
    home = task.home_joint_angles()
    traj = dmp.rollout(dt=task.config.dmp_dt_s, duration=dmp.tau, y0=home)
    frames, glass_l, _ = _filmed(task, q, seed, fps, width, height,
                                 lambda scene: scene.arm.track(traj.t, traj.y, traj.yd))
    return frames, {"glass_l": glass_l, "duration_s": float(traj.t[-1] - traj.t[0])}


def render_pour(task, query, out, seed: int = 0, fps: float = 10.0, width: int = DEFAULT_WIDTH,
                height: int = DEFAULT_HEIGHT) -> dict:
    """Animated GIF of the teacher's pour at ``query`` (TinyRenderer, camera on the lip and the glass).

    Returns ``frames``, ``glass_l`` (the scale's reading, litres) and
    ``duration_s`` (the teacher's pour, seconds).
    """
    from kinpractice.sim.camera import Camera
    from kinpractice.tasks.pouring.teacher import guide_pour

    q = task.check_query(query)
    frames, glass_l, recording = _filmed(
        task, q, seed, fps, width, height,
        lambda scene: guide_pour(scene, q[2], scene.glass_xy_m, task.config.script, seed))
    Camera.save_gif(frames, out, fps=fps)
    return {"frames": len(frames), "glass_l": glass_l, "duration_s": recording.duration_s}
