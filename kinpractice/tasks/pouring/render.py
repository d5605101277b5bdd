"""An animated GIF of the teacher's pour (TinyRenderer through :class:`kinpractice.sim.camera.Camera`)."""

from __future__ import annotations

from kinpractice.tasks.pouring.task import PouringScene, PouringTask

__all__ = ["render_pour"]


def render_pour(task: PouringTask, query, out, seed: int = 0, fps: float = 10.0, width: int = 320,
                height: int = 240) -> dict:
    """Animated GIF of the teacher's pour at ``query`` (TinyRenderer); returns a summary."""
    from kinpractice.sim.camera import Camera
    from kinpractice.tasks.pouring.teacher import guide_pour

    q = task.check_query(query)
    frames = []
    with PouringScene(task.config, q[:2], q[2], seed) as scene:
        scene.settle_and_tare()
        camera = Camera(scene.world, eye_m=(q[0] + 0.75, q[1] - 0.45, 1.3), target_m=(q[0], q[1] + 0.1, 0.97),
                        width=width, height=height)
        every = max(1, int(round(1.0 / (fps * scene.world.timestep_s))))
        count = {"n": 0}

        def grab() -> None:
            count["n"] += 1
            if count["n"] % every == 0:
                frames.append(camera.frame())

        frames.append(camera.frame())
        scene.world.add_post_step(grab)
        recording = guide_pour(scene, q[2], q[:2], task.config.script, seed)
        scene.settle_liquid()
        scene.world.remove_post_step(grab)
        frames.append(camera.frame())
        glass_l = scene.scale_l()
    Camera.save_gif(frames, out, fps=fps)
    return {"frames": len(frames), "glass_l": glass_l, "duration_s": recording.duration_s}
