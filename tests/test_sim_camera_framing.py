"""Camera framing (every point in view, tightly) and the side-by-side picture."""

from __future__ import annotations

import numpy as np
import pytest

from kinpractice.sim import World
from kinpractice.sim.camera import DEFAULT_HEIGHT, DEFAULT_WIDTH, Camera, framing, side_by_side


def _ndc(camera: Camera, points: np.ndarray) -> np.ndarray:
    """Normalised device coordinates (x, y) of world points through the camera's pybullet matrices."""
    view = np.asarray(camera._view).reshape(4, 4).T  # pybullet gives column-major 4x4 matrices
    proj = np.asarray(camera._proj).reshape(4, 4).T
    h = np.c_[points, np.ones(len(points))] @ (proj @ view).T
    return h[:, :2] / h[:, 3:4]


@pytest.mark.parametrize("view_from", [(1.0, -0.35, 0.45), (0.0, 1.0, 0.2), (-1.0, 0.2, 1.5)])
def test_framed_camera_sees_every_point_and_wastes_little(view_from):
    rng = np.random.default_rng(4)
    points = rng.uniform([-0.7, 0.0, 0.0], [0.6, 0.5, 1.6], size=(60, 3))
    margin = 1.1
    with World() as world:
        cam = Camera.framed(world, points, view_from, margin=margin)
        assert (cam.width, cam.height) == (DEFAULT_WIDTH, DEFAULT_HEIGHT)
        ndc = np.abs(_ndc(cam, points))
    # Inside the image shrunk by the margin (bisection tolerance: 1e-9 of the distance)...
    assert ndc.max() <= 1.0 / margin + 1e-6
    # ...and tight: some point touches that border (else the camera is farther than it needs to be).
    assert ndc.max() >= 1.0 / margin - 1e-3


def test_framing_rejects_bad_input():
    with pytest.raises(ValueError, match="at least one finite"):
        framing(np.zeros((0, 3)), (1, 0, 0))
    with pytest.raises(ValueError, match="non-zero 3-D direction"):
        framing(np.zeros((2, 3)), (0, 0, 0))


def test_side_by_side_keeps_both_frames_and_draws_labels():
    a = np.full((40, 60, 3), 200, dtype=np.uint8)
    b = np.full((30, 50, 3), 50, dtype=np.uint8)
    out = side_by_side(a, b, ("before", "after"), gap_px=8)
    band = 28
    assert out.shape == (band + 40, 60 + 8 + 50, 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(out[band:band + 40, :60], a)
    np.testing.assert_array_equal(out[band:band + 30, 68:118], b)
    # The labels are dark text on the white band above each frame.
    assert (out[:band, :60] < 100).any() and (out[:band, 68:] < 100).any()
    assert (side_by_side(a, b)[:band] == 255).all()  # no label, no ink


@pytest.mark.parametrize("args, message", [
    (["--compare", "a.db", "b.db", "c.db"], "one or two databases"),
    (["--compare", "missing.db"], "does not exist"),
    (["--width", "8"], "--width and --height"),
])
def test_render_pouring_bad_options_exit_2(tmp_path, capsys, monkeypatch, args, message):
    from kinpractice.cli import main

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "pair.gif"
    assert main(["render", "pouring", "--query", "0.5,0.15,0.3", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()
