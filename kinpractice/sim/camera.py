"""A look-at camera: RGB frames from pybullet's TinyRenderer, PNG and animated GIF output.

``ER_TINY_RENDERER`` is the CPU renderer, so frames work in DIRECT mode
without a display. Images are written with Pillow.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Default image size, pixels.
DEFAULT_WIDTH, DEFAULT_HEIGHT = 640, 480


def framing(points_m, view_from, fov_deg: float = 50.0, aspect: float = DEFAULT_WIDTH / DEFAULT_HEIGHT,
            margin: float = 1.15, min_distance_m: float = 0.3):
    """Eye and target (metres) of a camera looking along ``-view_from`` that sees all ``points_m``.

    The target is the centre of the points' bounding box; the eye sits on
    the ray from it towards ``view_from`` (a direction, normalised here), at
    the smallest distance (at least ``min_distance_m``) from which every
    point projects inside the image shrunk by ``margin`` (vertical field of
    view ``fov_deg``, horizontal from ``aspect`` = width / height), found by
    bisection between that and the distance at which the bounding sphere fits.
    """
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    if len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise ValueError("framing needs at least one finite 3-D point (metres)")
    d = np.asarray(view_from, dtype=float)
    if d.shape != (3,) or np.linalg.norm(d) < 1e-12:
        raise ValueError(f"view_from must be a non-zero 3-D direction, got {view_from}")
    d = d / np.linalg.norm(d)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    half_v = np.radians(fov_deg) / 2.0
    half_h = np.arctan(np.tan(half_v) * aspect)
    far = max(margin * radius / np.sin(min(half_v, half_h)), min_distance_m)
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    right = np.cross(-d, up)
    right /= np.linalg.norm(right)
    cam_up = np.cross(right, -d)
    rel = pts - target
    x, y, z = rel @ right, rel @ cam_up, rel @ -d  # z: along the viewing direction

    def fits(distance: float) -> bool:
        depth = distance + z
        return bool(np.all(depth > 0) and np.all(margin * np.abs(x) <= np.tan(half_h) * depth)
                    and np.all(margin * np.abs(y) <= np.tan(half_v) * depth))

    lo_d, hi_d = min_distance_m, far
    if fits(lo_d):
        hi_d = lo_d
    for _ in range(40):
        mid = 0.5 * (lo_d + hi_d)
        lo_d, hi_d = (lo_d, mid) if fits(mid) else (mid, hi_d)
    return target + hi_d * d, target


def side_by_side(left: np.ndarray, right: np.ndarray, labels=("", ""), gap_px: int = 8) -> np.ndarray:
    """Two (H, W, 3) uint8 frames next to each other on white, each with a label above it.

    The frames may differ in size (each keeps its own); the label band is
    28 pixels high, drawn with Pillow's default font.
    """
    from PIL import Image, ImageDraw

    a, b = _check_frame(left), _check_frame(right)
    band = 28
    h = max(a.shape[0], b.shape[0]) + band
    w = a.shape[1] + gap_px + b.shape[1]
    canvas = Image.new("RGB", (w, h), (255, 255, 255))
    canvas.paste(Image.fromarray(a), (0, band))
    canvas.paste(Image.fromarray(b), (a.shape[1] + gap_px, band))
    draw = ImageDraw.Draw(canvas)
    font = _label_font()
    for x0, label in ((0, labels[0]), (a.shape[1] + gap_px, labels[1])):
        draw.text((x0 + 6, 5), str(label), fill=(20, 20, 20), font=font)
    return np.asarray(canvas, dtype=np.uint8).copy()


def _label_font():
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=18)
    except TypeError:  # Pillow < 10.1 has one bitmap size only
        return ImageFont.load_default()


class Camera:
    """Pinhole camera looking from ``eye_m`` at ``target_m``.

    Parameters
    ----------
    world : World
    eye_m, target_m : array (3,)
        Camera position and look-at point, metres, world frame.
    up : array (3,)
        Up direction in the world.
    width, height : int
        Image size in pixels.
    fov_deg : float
        Vertical field of view, degrees.
    near_m, far_m : float
        Clipping distances, metres.
    """

    def __init__(
        self,
        world,
        eye_m=(1.6, -0.9, 1.6),
        target_m=(0.4, 0.2, 0.9),
        up=(0.0, 0.0, 1.0),
        width: int = DEFAULT_WIDTH,
        height: int = DEFAULT_HEIGHT,
        fov_deg: float = 50.0,
        near_m: float = 0.05,
        far_m: float = 10.0,
    ):
        if width < 1 or height < 1:
            raise ValueError(f"image size must be positive pixels, got {width}x{height}")
        if not (0 < fov_deg < 180):
            raise ValueError(f"fov_deg must be in (0, 180) degrees, got {fov_deg}")
        if not (0 < near_m < far_m):
            raise ValueError(f"need 0 < near_m < far_m, got {near_m}, {far_m}")
        eye = np.asarray(eye_m, dtype=float)
        target = np.asarray(target_m, dtype=float)
        if eye.shape != (3,) or target.shape != (3,) or np.allclose(eye, target):
            raise ValueError(f"eye_m and target_m must be two different 3-D points, got {eye_m}, {target_m}")
        self.world = world
        self.width = int(width)
        self.height = int(height)
        c = world.client
        self._view = c.computeViewMatrix(eye.tolist(), target.tolist(), [float(v) for v in up])
        self._proj = c.computeProjectionMatrixFOV(fov_deg, self.width / self.height, near_m, far_m)

    def frame(self) -> np.ndarray:
        """Render the current scene: RGB image (height, width, 3) uint8."""
        c = self.world.client
        _, _, rgba, _, _ = c.getCameraImage(
            self.width, self.height, self._view, self._proj, renderer=c.ER_TINY_RENDERER
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)
        return img[:, :, :3].copy()

    @classmethod
    def framed(cls, world, points_m, view_from, up=(0.0, 0.0, 1.0), width: int = DEFAULT_WIDTH,
               height: int = DEFAULT_HEIGHT, fov_deg: float = 50.0, margin: float = 1.15) -> "Camera":
        """A camera looking along ``-view_from`` that keeps all ``points_m`` (metres) in view (:func:`framing`)."""
        eye, target = framing(points_m, view_from, fov_deg, width / height, margin)
        return cls(world, eye_m=eye, target_m=target, up=up, width=width, height=height, fov_deg=fov_deg,
                   near_m=0.02)

    @staticmethod
    def save_png(frame: np.ndarray, path) -> Path:
        """Write one (H, W, 3) uint8 frame as PNG; returns the path."""
        from PIL import Image

        path = Path(path)
        Image.fromarray(_check_frame(frame)).save(path, format="PNG")
        return path

    @staticmethod
    def save_gif(frames, path, fps: float = 20.0) -> Path:
        """Write frames (each (H, W, 3) uint8, same size) as a looping animated GIF at ``fps``."""
        from PIL import Image

        frames = [_check_frame(f) for f in frames]
        if not frames:
            raise ValueError("save_gif needs at least one frame")
        if fps <= 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        if any(f.shape != frames[0].shape for f in frames):
            raise ValueError("all GIF frames must have the same size")
        path = Path(path)
        images = [Image.fromarray(f) for f in frames]
        images[0].save(
            path, format="GIF", save_all=True, append_images=images[1:], duration=int(round(1000.0 / fps)), loop=0
        )
        return path


def _check_frame(frame) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
        raise ValueError(f"a frame must be an (H, W, 3) uint8 array, got {f.shape} {f.dtype}")
    return f


__all__ = ["Camera", "DEFAULT_HEIGHT", "DEFAULT_WIDTH", "framing", "side_by_side"]
