"""What a real set-up adds to the simulated pouring: sensor noise, resolution, settling, drift, trial variation.

The simulator gives the scale's constraint force and the wrist joint's
reaction force to the bit; a robot's kitchen scale and wrist F/T sensor do
not, and no glass is ever put down twice in the same spot. A
:class:`SensorModel` says how far they are from ideal; every number is
drawn from the rollout seed, so a rollout is still reproducible bit for bit.

Kitchen scale (the reading m_g of eq. 7)
    Resolution 1 g (the display of a common kitchen scale), quantizing the
    tared net reading; white noise of std 0.5 g on the internal value before
    quantization (half a digit: a scale whose last digit flickers by one);
    a first-order display with time constant 0.4 s, read 2.5 s after the
    liquid and the arm are at rest (a kitchen scale shows a stable reading
    about 2-3 s after a load is put on it; 2.5 s is 6.25 time constants, so a
    200 g step is followed to 0.4 g, under half a digit, and a reading
    still lags by ``exp(-6.25)`` = 0.2 % of any change the display had not
    followed yet). Liquid that lands on
    the pan outside the glass is weighed with the glass, as the scale
    cannot tell them apart (the simulator freezes spilled particles with no
    mass, so the model adds their mass to the load it reads).

Wrist F/T (m_p of eq. 7, from the static force before and after the pour)
    Resolution 1/16 N per force axis: ATI Mini45 (SI-145-5 calibration),
    the class of 6-axis sensor in a humanoid's wrist (ATI's datasheet: Fx,
    Fy, Fz resolution 1/16 N with its standard data acquisition). White
    noise of std 0.06 N per axis and sample (about one count, as ATI quotes
    its resolution as the noise-limited one) at the 240 Hz the simulator
    steps; each static reading averages 60 samples (0.25 s), which dithers
    the quantization. Bias: a constant offset of std 0.5 N per axis (an
    un-zeroed sensor; it cancels in the before/after difference) plus a
    random walk of 0.005 N per sqrt(s) per axis (thermal drift of
    strain gauges between two readings about 10 s apart: std ~0.016 N =
    1.6 g; an assumption of the order ATI advises re-biasing against, not a
    datasheet number).

Trial-to-trial variation (the world, not the sensors)
    The glass is put down within a few millimetres of the query position
    (std 3 mm per horizontal axis); the bottle holds the query's volume
    within a few millilitres (std 3 ml, then whole 2 ml units); the
    gripper holds the bottle with a small offset (std 2 mm per axis) and
    rotation (std 1 degree about each horizontal axis of the hand).

``SensorModel.ideal()`` switches all of it off; a scene built with it
reads the simulator exactly as before the model existed (same bits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from kinpractice.tasks.pouring.liquid import GRAVITY_M_S2

__all__ = ["SensorModel", "TrialVariation", "ScaleDisplay", "WristForceReader", "resolve_sensor_model",
           "SENSOR_MODELS"]

#: Names a task accepts for its sensor model.
SENSOR_MODELS = ("noisy", "ideal")

# Salts of the seed streams, so the sensor noise and the trial variation never share
# draws with the physics' own generator (which seeds the liquid's release spots).
_VARIATION_STREAM = 0x5E7A
_SCALE_STREAM = 0x5CA1
_FT_STREAM = 0xF7F7


@dataclass(frozen=True)
class SensorModel:
    """Noise, resolution, settling and drift of the sensors, and the world's trial-to-trial variation.

    Units: kilograms, newtons, seconds, metres, litres, radians. The defaults
    and where they come from are in the module docstring.
    """

    name: str = "noisy"
    scale_resolution_kg: float = 0.001
    scale_noise_kg: float = 0.0005
    scale_time_constant_s: float = 0.4
    scale_read_after_s: float = 2.5
    scale_weighs_pan_spill: bool = True
    ft_resolution_n: float = 1.0 / 16.0
    ft_noise_n: float = 0.06
    ft_bias_n: float = 0.5
    ft_drift_n_per_sqrt_s: float = 0.005
    glass_position_std_m: float = 0.003
    volume_std_l: float = 0.003
    grasp_offset_std_m: float = 0.002
    grasp_rotation_std_rad: float = math.radians(1.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("name", "scale_weighs_pan_spill"):
                continue
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"SensorModel.{f.name} must be a finite number >= 0, got {v!r}")
        if not self.name:
            raise ValueError("SensorModel.name must be a non-empty string")

    @classmethod
    def ideal(cls) -> "SensorModel":
        """Perfect sensors and identical trials: the simulator's readings as they are."""
        zero = {f.name: 0.0 for f in fields(cls) if f.name not in ("name", "scale_weighs_pan_spill")}
        return cls(name="ideal", scale_weighs_pan_spill=False, **zero)

    @property
    def is_ideal(self) -> bool:
        """True when every noise, resolution, lag and variation is zero."""
        return self == SensorModel.ideal()

    def describe(self) -> dict:
        """The model as plain JSON values (for a summary)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def resolve_sensor_model(sensors) -> SensorModel:
    """``"noisy"`` (the default model), ``"ideal"``, or a :class:`SensorModel` as it is."""
    if isinstance(sensors, SensorModel):
        return sensors
    if sensors == "noisy":
        return SensorModel()
    if sensors == "ideal":
        return SensorModel.ideal()
    raise ValueError(f"sensors must be one of {SENSOR_MODELS} or a SensorModel, got {sensors!r}")


def _rotation_xy(rx: float, ry: float) -> np.ndarray:
    cx, sx, cy, sy = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry)
    rot_x = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    rot_y = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    return rot_x @ rot_y


@dataclass(frozen=True)
class TrialVariation:
    """How one trial's world differs from the nominal one.

    Attributes
    ----------
    glass_offset_m : (float, float)
        Where the glass stands relative to the query position, metres.
    volume_offset_l : float
        Liquid in the bottle minus the query's volume, litres.
    grasp_offset_m : (float, float, float)
        Offset of the bottle in the flange frame, metres.
    grasp_rotation : ndarray (3, 3)
        Extra rotation of the bottle in the flange frame (about the flange's x and y axes).
    """

    glass_offset_m: tuple = (0.0, 0.0)
    volume_offset_l: float = 0.0
    grasp_offset_m: tuple = (0.0, 0.0, 0.0)
    grasp_rotation: np.ndarray | None = None

    @classmethod
    def draw(cls, model: SensorModel, seed: int) -> "TrialVariation":
        """The variation of the trial with rollout seed ``seed`` (none for an ideal model)."""
        if (model.glass_position_std_m == 0 and model.volume_std_l == 0 and model.grasp_offset_std_m == 0
                and model.grasp_rotation_std_rad == 0):
            return cls()
        rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, _VARIATION_STREAM]))
        glass = rng.normal(0.0, model.glass_position_std_m, 2)
        volume = rng.normal(0.0, model.volume_std_l)
        grasp = rng.normal(0.0, model.grasp_offset_std_m, 3)
        rx, ry = rng.normal(0.0, model.grasp_rotation_std_rad, 2)
        return cls(tuple(float(v) for v in glass), float(volume), tuple(float(v) for v in grasp),
                   _rotation_xy(float(rx), float(ry)))

    @property
    def is_none(self) -> bool:
        return (self.glass_offset_m == (0.0, 0.0) and self.volume_offset_l == 0.0
                and self.grasp_offset_m == (0.0, 0.0, 0.0) and self.grasp_rotation is None)


class ScaleDisplay:
    """The kitchen scale's display over a simulated :class:`~kinpractice.tasks.pouring.glass.Scale`.

    Call :meth:`sample` after every physics step (after ``Scale.sample``):
    it advances the first-order display ``y += (1 - exp(-dt/T)) (x - y)``
    with ``x`` the pan load of that step. :meth:`tare` and :meth:`read_kg`
    are read "after settling": the load is at rest then, so the display is
    advanced by ``read_after_s`` in closed form towards the mean load of the
    last samples (the simulated scale's 60-step filter), noise is added, and
    the net reading is quantized.

    Parameters
    ----------
    model : SensorModel
    scale : Scale
    time_step_s : float
    seed : int
        Rollout seed (the noise stream is derived from it).
    extra_load_kg : callable, optional
        Mass on the pan the simulation does not weigh (spilled liquid lying
        on the pan, frozen with no mass), kilograms.
    """

    def __init__(self, model: SensorModel, scale, time_step_s: float, seed: int, extra_load_kg=None):
        self.model, self.scale = model, scale
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, _SCALE_STREAM]))
        tc = model.scale_time_constant_s
        self._alpha = 1.0 if tc == 0 else 1.0 - math.exp(-time_step_s / tc)
        self._y: float | None = None
        self._extra = extra_load_kg if (extra_load_kg is not None and model.scale_weighs_pan_spill) else None
        self._pan_mass_kg = scale.shape.pan_mass_kg
        self.tare_kg = 0.0

    def _load_kg(self, gross_kg: float) -> float:
        return gross_kg + (float(self._extra()) if self._extra is not None else 0.0)

    def sample(self) -> None:
        """Advance the display by one physics step."""
        x = self._load_kg(self.scale._samples[-1] / GRAVITY_M_S2 - self._pan_mass_kg)
        self._y = x if self._y is None else self._y + self._alpha * (x - self._y)

    def _settled_kg(self) -> float:
        """The display ``read_after_s`` after now, with the load held at its present mean, plus noise."""
        x = self._load_kg(self.scale.gross_kg())
        y = x if self._y is None else self._y
        tc = self.model.scale_time_constant_s
        lag = 0.0 if tc == 0 else math.exp(-self.model.scale_read_after_s / tc)
        # The reader waited for the display: it goes on from the settled value.
        self._y = x + (y - x) * lag
        return self._y + float(self.rng.normal(0.0, self.model.scale_noise_kg))

    def tare(self) -> None:
        """Zero the display with what is on the pan now (the empty glass)."""
        self.tare_kg = self._settled_kg()

    def read_kg(self) -> float:
        """Tared, settled, quantized reading, kilograms."""
        net = self._settled_kg() - self.tare_kg
        res = self.model.scale_resolution_kg
        return float(np.round(net / res) * res) if res > 0 else net


class WristForceReader:
    """Static wrist-force readings of a real 6-axis sensor over the simulated :class:`WristFTSensor`.

    Each reading steps the world ``n_steps`` times; every sample, in the
    sensor's own axes, gets the bias (constant offset plus a random walk in
    the simulated time since the first reading), white noise and the
    sensor's quantization; the samples are turned into world axes and
    averaged.

    Parameters
    ----------
    model : SensorModel
    ft : WristFTSensor
    clock_s : callable
        Simulated time now, seconds.
    seed : int
        Rollout seed (the noise stream is derived from it).
    """

    def __init__(self, model: SensorModel, ft, clock_s, seed: int):
        self.model, self.ft, self.clock_s = model, ft, clock_s
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, _FT_STREAM]))
        self.bias_n = self.rng.normal(0.0, model.ft_bias_n, 3)
        self._bias_time_s: float | None = None

    def _bias_now(self) -> np.ndarray:
        t = float(self.clock_s())
        if self._bias_time_s is not None and t > self._bias_time_s:
            step = self.model.ft_drift_n_per_sqrt_s * math.sqrt(t - self._bias_time_s)
            self.bias_n = self.bias_n + self.rng.normal(0.0, step, 3)
        self._bias_time_s = t
        return self.bias_n

    def measure_force_n(self, n_steps: int) -> np.ndarray:
        """Mean world-frame force over ``n_steps`` steps as the sensor reports it, newtons."""
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        bias = self._bias_now()
        forces = np.empty((n_steps, 3))
        rotations = np.empty((n_steps, 3, 3))
        for k in range(n_steps):
            self.ft.arm.world.step()
            forces[k] = self.ft.read_sensor().force_n
            rotations[k] = self.ft.sensor_rotation()
        forces = forces + bias + self.rng.normal(0.0, self.model.ft_noise_n, forces.shape)
        res = self.model.ft_resolution_n
        if res > 0:
            forces = np.round(forces / res) * res
        return np.einsum("kij,kj->i", rotations, forces) / n_steps
