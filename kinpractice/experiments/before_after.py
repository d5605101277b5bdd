"""The pour at one query before and after practice, side by side (a GIF, or a PNG of the last frame).

"Before": the movement the generalizer predicts from the demonstrations
alone; "after": from the demonstrations and the movements practice added,
as the reproduction's evaluation compares them (Fig. 5 of the
structured-exploration paper), here as pictures.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["generalized_dmp", "render_before_after"]


def generalized_dmp(db_path, task, query, sources, method: str = "gpr", options: dict | None = None):
    """The DMP the ``method`` generalizer (constructor arguments ``options``) fitted to ``db_path``'s movements from ``sources`` predicts at ``query``."""
    from kinpractice.experiments.pipeline import fit_on_sources
    from kinpractice.knowledge import KnowledgeBase

    if not Path(db_path).is_file():
        raise FileNotFoundError(f"knowledge database {db_path} does not exist")
    with KnowledgeBase(db_path, readonly=True) as kb:
        gen, ids = fit_on_sources(method, kb, task.name, sources, options)
    return gen.predict(task.check_query(query)), len(ids)


def _pad_to(frames: list, n: int) -> list:
    return frames + [frames[-1]] * (n - len(frames))


def render_before_after(task, db_before, db_after, query, out, seed: int = 0, fps: float = 10.0,
                        width: int = 1280, height: int = 480, method: str = "gpr", options: dict | None = None) -> dict:
    """Write a GIF (or a PNG of the last frame) of the pour at ``query`` before and after practice, side by side.

    With ``db_after`` None, ``db_before`` is a database grown by practice
    (``kinpractice practice`` or ``reproduce``; pixels: ``width`` is the
    whole picture's, each pour gets half): "before" is the generalizer
    fitted to its demonstrations alone, "after" to demonstrations and
    practised movements, as the reproduction's evaluation compares them.
    With two databases, each is fitted to all its movements. ``options``: the
    generalizer's constructor arguments (the task's ``generalizer_options``).
    """
    from kinpractice.sim.camera import Camera, side_by_side
    from kinpractice.tasks.pouring.render import render_execution

    out = Path(out)
    if out.suffix.lower() not in (".gif", ".png"):
        raise ValueError(f"--out must name a .gif or .png file, got {str(out)!r}")
    if db_after is None:
        before, n_b = generalized_dmp(db_before, task, query, ("demonstration",), method, options)
        after, n_a = generalized_dmp(db_before, task, query, ("demonstration", "practice"), method, options)
    else:
        before, n_b = generalized_dmp(db_before, task, query, ("demonstration", "practice"), method, options)
        after, n_a = generalized_dmp(db_after, task, query, ("demonstration", "practice"), method, options)
    half_w = max(64, width // 2)
    fb, ib = render_execution(task, before, query, seed, fps, half_w, height)
    fa, ia = render_execution(task, after, query, seed, fps, half_w, height)
    labels = (f"before practice ({n_b} movements): {ib['glass_l']:.3f} l in the glass",
              f"after practice ({n_a} movements): {ia['glass_l']:.3f} l in the glass")
    n = max(len(fb), len(fa))
    frames = [side_by_side(a, b, labels) for a, b in zip(_pad_to(fb, n), _pad_to(fa, n))]
    if out.suffix.lower() == ".png":
        Camera.save_png(frames[-1], out)
    else:
        Camera.save_gif(frames, out, fps=fps)
    return {"frames": len(frames), "before": {**ib, "movements": n_b}, "after": {**ia, "movements": n_a}}
