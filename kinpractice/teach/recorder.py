"""Recording of a guided demonstration: joint states at a fixed rate, smoothed derivatives, tool pose.

The recorder stores the simulator's joint angles after every physics step and
resamples them to ``rate_hz``. If the physics step divides the sampling
period (e.g. dt = 1/240 s and 120 Hz) the samples are the joint states
themselves; otherwise (1/240 s and 100 Hz) they are a cubic spline
through the per-step states (scipy ``CubicSpline``), which differs from the
states by far less than the controller noise.

Velocities and accelerations are Savitzky-Golay derivatives of the resampled
angles (Savitzky & Golay, Anal. Chem. 36, 1964; ``scipy.signal.savgol_filter``
with ``deriv=1, 2``), the smoothing a demonstration needs before a DMP is fit
to it (structured-exploration paper section II: M_i = {y_ij, yd_ij, ydd_ij, t_ij}).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Recording:
    """One demonstration, sampled at ``rate_hz``.

    Attributes
    ----------
    t : ndarray (n,)
        Sample times, seconds, t[0] = 0.
    y, yd, ydd : ndarray (n, 7)
        Joint angles (rad), velocities (rad/s), accelerations (rad/s^2).
    tool_pos : ndarray (n, 3)
        Tool-frame position, metres, world frame (forward kinematics of ``y``).
    tool_quat : ndarray (n, 4)
        Tool-frame orientation, (w, x, y, z), sign-continuous.
    joint_names : tuple of str
    rate_hz : float
    info : dict
        Free-form scalars from the guiding (e.g. seed, stop reason).
    """

    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray
    tool_pos: np.ndarray
    tool_quat: np.ndarray
    joint_names: tuple[str, ...]
    rate_hz: float
    info: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def save_npz(self, path) -> Path:
        """Write to ``.npz`` (no pickled objects; loads with ``allow_pickle=False``)."""
        path = Path(path)
        info_keys = np.array(list(self.info.keys()), dtype=str)
        info_vals = np.array([str(v) for v in self.info.values()], dtype=str)
        np.savez(
            path,
            t=self.t, y=self.y, yd=self.yd, ydd=self.ydd, tool_pos=self.tool_pos, tool_quat=self.tool_quat,
            joint_names=np.array(self.joint_names, dtype=str), rate_hz=np.array(self.rate_hz),
            info_keys=info_keys, info_vals=info_vals,
        )
        return path

    @classmethod
    def load_npz(cls, path) -> Recording:
        """Read a file written by :meth:`save_npz` (info values come back as strings)."""
        with np.load(path, allow_pickle=False) as d:
            return cls(
                t=d["t"], y=d["y"], yd=d["yd"], ydd=d["ydd"], tool_pos=d["tool_pos"], tool_quat=d["tool_quat"],
                joint_names=tuple(str(s) for s in d["joint_names"]), rate_hz=float(d["rate_hz"]),
                info=dict(zip((str(k) for k in d["info_keys"]), (str(v) for v in d["info_vals"]))),
            )


class Recorder:
    """Collects joint states during guiding and turns them into a :class:`Recording`.

    Parameters
    ----------
    rate_hz : float
        Output sampling rate, Hz (100 by default, as common for kinesthetic teaching).
    smoothing_window_s : float
        Savitzky-Golay window length, seconds (rounded to an odd sample count).
    polyorder : int
        Savitzky-Golay polynomial order (>= 2, so that accelerations exist).
    """

    def __init__(self, rate_hz: float = 100.0, smoothing_window_s: float = 0.11, polyorder: int = 3):
        if not (0 < rate_hz <= 10000):
            raise ValueError(f"rate_hz must be in (0, 10000] Hz, got {rate_hz}")
        if polyorder < 2:
            raise ValueError(f"polyorder must be >= 2 to estimate accelerations, got {polyorder}")
        window = int(round(smoothing_window_s * rate_hz))
        window += 1 - window % 2
        if window <= polyorder:
            raise ValueError(
                f"smoothing window of {smoothing_window_s} s at {rate_hz} Hz gives {window} samples; "
                f"need more than polyorder={polyorder}"
            )
        self.rate_hz = float(rate_hz)
        self.window = window
        self.polyorder = int(polyorder)
        self.clear()

    def clear(self) -> None:
        """Forget everything recorded."""
        self._t: list[float] = []
        self._q: list[np.ndarray] = []

    def add(self, t_s: float, q_rad) -> None:
        """Store the joint angles after one physics step at time ``t_s`` (seconds since start)."""
        if self._t and t_s <= self._t[-1]:
            raise ValueError(f"recorder times must increase, got {t_s} after {self._t[-1]}")
        self._t.append(float(t_s))
        self._q.append(np.array(q_rad, dtype=float))

    @property
    def n_raw(self) -> int:
        return len(self._t)

    def raw(self) -> tuple[np.ndarray, np.ndarray]:
        """The per-step (t, q) as stored."""
        return np.array(self._t), np.array(self._q)

    def finish(self, chain, joint_names, info: dict | None = None) -> Recording:
        """Resample, differentiate and compute the tool pose with ``chain`` (a KinematicChain)."""
        from scipy.interpolate import CubicSpline
        from scipy.signal import savgol_filter

        from kinpractice.primitives.quaternion import quaternion_continuous

        t_raw, q_raw = self.raw()
        if len(t_raw) < 2:
            raise ValueError("a recording needs at least two joint-state samples")
        period = 1.0 / self.rate_hz
        n = int(np.floor((t_raw[-1] - t_raw[0]) / period + 1e-9)) + 1
        t = np.arange(n) * period
        if n <= self.window:
            raise ValueError(
                f"recording of {t_raw[-1] - t_raw[0]:.3f} s gives {n} samples at {self.rate_hz} Hz; "
                f"need more than the smoothing window ({self.window})"
            )
        steps = np.diff(t_raw)
        ratio = period / steps[0]
        if np.allclose(steps, steps[0], rtol=1e-9, atol=1e-12) and abs(ratio - round(ratio)) < 1e-6:
            idx = np.round(t / steps[0]).astype(int)
            y = q_raw[idx]
        else:
            y = CubicSpline(t_raw - t_raw[0], q_raw, axis=0)(t)
        yd = savgol_filter(y, self.window, self.polyorder, deriv=1, delta=period, axis=0, mode="interp")
        ydd = savgol_filter(y, self.window, self.polyorder, deriv=2, delta=period, axis=0, mode="interp")
        pos = np.empty((n, 3))
        quat = np.empty((n, 4))
        for k in range(n):
            pos[k], quat[k] = chain.fk(y[k])
        quat = quaternion_continuous(quat)
        return Recording(t, y, yd, ydd, pos, quat, tuple(joint_names), self.rate_hz, dict(info or {}))


__all__ = ["Recorder", "Recording"]
