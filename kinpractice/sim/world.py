"""A pybullet world with explicitly set engine parameters.

Every :class:`World` owns its own physics client
(``pybullet_utils.bullet_client.BulletClient``), so several worlds can coexist
in one process. pybullet keeps some engine parameters across connections in
one process, so every parameter that matters is set explicitly in every new
client. Episodes are reset by building a new world (``restoreState`` is not
deterministic with many bodies); building the arm costs about 50 ms
(``benchmarks/bench_sim.py``).

The GUI: pybullet allows one GUI client per process, and a GUI connection that
is closed cannot be reopened reliably, so every ``World(gui=True)`` of a process
shares one GUI connection (:func:`gui_client`), opened at the first and kept
until :func:`close_gui` (or the process ends): closing a GUI world empties the
simulation and leaves the window open for the next one. One GUI world is open at
a time. ``World(gui=None)`` follows the process default set by
:func:`set_default_gui` (the command line's ``--gui``), so code that builds its
worlds without a ``gui`` argument can be watched without changing it. Without a
display (``DISPLAY`` unset or the X server unreachable) the GUI raises
:class:`GuiUnavailableError` instead of letting pybullet end the process.
"""

from __future__ import annotations

import atexit
import ctypes
import ctypes.util
import logging
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kinpractice.primitives.quaternion import xyzw_from_wxyz
from kinpractice.sim._silence import c_stdout_silenced, import_pybullet

logger = logging.getLogger(__name__)


class GuiUnavailableError(RuntimeError):
    """The pybullet GUI cannot open here (no display); the message says why."""


def display_problem() -> str | None:
    """Why the pybullet GUI cannot open on this machine, or None if it can.

    pybullet's GUI exits the whole process when it cannot reach an X server,
    so on Linux the display is opened (and closed) with Xlib first.
    """
    if not sys.platform.startswith("linux"):
        return None
    display = os.environ.get("DISPLAY", "")
    if not display:
        return "no display: DISPLAY is not set (the pybullet GUI needs an X display; try xvfb-run)"
    name = ctypes.util.find_library("X11")
    if name is None:
        return "no display: libX11 is not installed (the pybullet GUI needs it)"
    try:
        xlib = ctypes.CDLL(name)
    except OSError as exc:
        return f"no display: cannot load libX11 ({exc})"
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = xlib.XOpenDisplay(display.encode())
    if not handle:
        return f"no display: cannot open the X display DISPLAY={display!r}"
    xlib.XCloseDisplay(handle)
    return None


@dataclass
class _GuiState:
    client: object = None
    in_use: bool = False
    default: bool = False
    realtime: bool = False
    width_px: int = 1024
    height_px: int = 768


_GUI = _GuiState()

#: Emptied DIRECT clients of closed recycling worlds, per process id (a forked child connects its own).
_RECYCLED: dict[int, list] = {}
_MAX_RECYCLED = 2


def _disconnect_recycled() -> None:
    """Disconnect this process's recycled clients before the interpreter tears pybullet down.

    Left to ``BulletClient.__del__`` at exit they would fail noisily (pybullet's
    exception class is gone by then).
    """
    for client in _RECYCLED.pop(os.getpid(), []):
        try:
            client.disconnect()
        except Exception:  # already gone
            pass
        client._client = -1


def set_default_gui(gui: bool, realtime: bool = False, width_px: int | None = None,
                    height_px: int | None = None) -> None:
    """Make ``World(gui=None)`` open in the GUI (or DIRECT) from now on, in this process.

    Parameters
    ----------
    gui : bool
    realtime : bool
        GUI worlds sleep in :meth:`World.step` so that simulated time does not run
        ahead of the wall clock (watching a run at its real speed).
    width_px, height_px : int, optional
        Window size of the GUI when it is first opened, pixels.
    """
    if gui:
        problem = display_problem()
        if problem is not None:
            raise GuiUnavailableError(problem)
    _GUI.default = bool(gui)
    _GUI.realtime = bool(realtime)
    if width_px is not None:
        _GUI.width_px = int(width_px)
    if height_px is not None:
        _GUI.height_px = int(height_px)


def default_gui() -> bool:
    """Whether ``World(gui=None)`` opens in the GUI (:func:`set_default_gui`)."""
    return _GUI.default


def default_realtime() -> bool:
    """Whether GUI runs are paced to the wall clock (:func:`set_default_gui`)."""
    return _GUI.default and _GUI.realtime


class WallClockPacer:
    """Sleeps so that simulated time does not run ahead of the wall clock (watching a run at its real speed)."""

    def __init__(self):
        self._wall_start: float | None = None

    def __call__(self, sim_time_s: float) -> None:
        now = time.perf_counter()
        if self._wall_start is None:
            self._wall_start = now - sim_time_s
        ahead = self._wall_start + sim_time_s - now
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -0.25:
            # Slower than real time: do not try to catch up later in a burst.
            self._wall_start = now - sim_time_s


def gui_client(width_px: int | None = None, height_px: int | None = None):
    """The process's one GUI client (a ``BulletClient``), connected at the first call.

    Raises
    ------
    GuiUnavailableError
        No display, or pybullet could not connect.
    """
    if _GUI.client is not None:
        return _GUI.client
    problem = display_problem()
    if problem is not None:
        raise GuiUnavailableError(problem)
    pybullet = import_pybullet()
    from pybullet_utils import bullet_client

    w = int(width_px or _GUI.width_px)
    h = int(height_px or _GUI.height_px)
    if not (64 <= w <= 8192 and 64 <= h <= 8192):
        raise ValueError(f"GUI window size must be 64..8192 pixels a side, got {w}x{h}")
    with c_stdout_silenced():
        try:
            client = bullet_client.BulletClient(connection_mode=pybullet.GUI, options=f"--width={w} --height={h}")
        except pybullet.error as exc:
            raise GuiUnavailableError(f"the pybullet GUI did not open: {exc}") from None
    if client._client < 0:
        raise GuiUnavailableError("the pybullet GUI did not open (pybullet.connect returned -1)")
    # The window's own panels and key bindings would cover the scene and take the
    # keys a session reads (w, s, g... toggle wireframe, shadows, the grid).
    client.configureDebugVisualizer(client.COV_ENABLE_GUI, 0)
    client.configureDebugVisualizer(client.COV_ENABLE_KEYBOARD_SHORTCUTS, 0)
    _GUI.client = client
    _GUI.width_px, _GUI.height_px = w, h
    logger.info("opened the pybullet GUI (%dx%d)", w, h)
    return client


def gui_open() -> bool:
    """Whether this process holds a GUI connection."""
    return _GUI.client is not None


def close_gui() -> None:
    """Disconnect the process's GUI client (idempotent); the next GUI world opens a new window."""
    client, _GUI.client, _GUI.in_use = _GUI.client, None, False
    if client is not None:
        # The GUI's threads report their shutdown on the C stdout.
        with c_stdout_silenced():
            try:
                client.disconnect()
            except Exception:  # the window was closed by the user
                pass
        client._client = -1


@dataclass(frozen=True)
class PhysicsSettings:
    """Engine parameters set in every client.

    Attributes
    ----------
    timestep_s : float
        Fixed simulation step in seconds (pybullet default 1/240).
    solver_iterations : int
        Constraint solver iterations per step (``numSolverIterations``).
    substeps : int
        ``numSubSteps`` (0: one internal step per ``stepSimulation``).
    gravity_m_s2 : tuple
        Gravity vector in m/s^2, world frame.
    contact_breaking_threshold_m : float
        Contact breaking threshold in metres (0.002 keeps particle scenes tight).
    """

    timestep_s: float = 1.0 / 240.0
    solver_iterations: int = 50
    substeps: int = 0
    gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81)
    contact_breaking_threshold_m: float = 0.002

    def __post_init__(self) -> None:
        if not (0 < self.timestep_s <= 0.05):
            raise ValueError(f"timestep_s must be in (0, 0.05] seconds, got {self.timestep_s}")
        if self.solver_iterations < 1:
            raise ValueError(f"solver_iterations must be >= 1, got {self.solver_iterations}")
        if self.substeps < 0:
            raise ValueError(f"substeps must be >= 0, got {self.substeps}")
        if len(self.gravity_m_s2) != 3:
            raise ValueError(f"gravity_m_s2 must have 3 components, got {self.gravity_m_s2}")


def apply_settings(client_id: int, settings: PhysicsSettings) -> None:
    """Set every engine parameter of ``settings`` in the pybullet client ``client_id``.

    pybullet keeps some of them (e.g. the contact breaking threshold) across
    connections in one process, so every client must set all of them.
    """
    pybullet = import_pybullet()

    pybullet.setPhysicsEngineParameter(
        fixedTimeStep=settings.timestep_s,
        numSolverIterations=settings.solver_iterations,
        numSubSteps=settings.substeps,
        contactBreakingThreshold=settings.contact_breaking_threshold_m,
        deterministicOverlappingPairs=1,
        physicsClientId=client_id,
    )
    pybullet.setTimeStep(settings.timestep_s, physicsClientId=client_id)
    pybullet.setGravity(*settings.gravity_m_s2, physicsClientId=client_id)
    pybullet.setRealTimeSimulation(0, physicsClientId=client_id)


class World:
    """One pybullet physics client with a ground plane; a context manager that disconnects.

    Parameters
    ----------
    gui : bool or None
        Build the world in the process's GUI connection (:func:`gui_client`)
        instead of a DIRECT (headless) client; None: the process default
        (:func:`set_default_gui`, DIRECT unless set).
    settings : PhysicsSettings, optional
        Engine parameters; defaults as in :class:`PhysicsSettings`.
    ground : bool
        Add a static ground plane at z = 0.
    recycle : bool
        A DIRECT world that nobody will draw: take the client of a closed
        recycling world of this process, emptied, instead of connecting a new
        one (connecting costs 14 ms, emptying 4 ms; a rollout on it gives the
        same bits, tested), and leave this client, emptied, for the next one
        when closed. Such a client may have had its renderer unloaded, so a
        world that renders must not recycle. Ignored for a GUI world.

    Attributes
    ----------
    client : pybullet_utils.bullet_client.BulletClient
        The client; call pybullet functions on it (``world.client.loadURDF(...)``)
        so that they go to this world.
    client_id : int
        The raw physicsClientId, for code that calls ``pybullet.*`` directly.
    ground_id : int or None
        Body id of the ground plane.
    gui : bool
        Whether this world is shown in the GUI.
    recycled : bool
        Whether the client came from a closed recycling world.
    """

    def __init__(self, gui: bool | None = None, settings: PhysicsSettings | None = None, ground: bool = True,
                 recycle: bool = False):
        pybullet = import_pybullet()
        self.gui = _GUI.default if gui is None else bool(gui)
        self.recycle = bool(recycle) and not self.gui
        self.recycled = False
        if self.gui:
            if _GUI.in_use:
                raise ValueError("another World holds the GUI; close it first (pybullet has one GUI per process)")
            self.client = gui_client()
            _GUI.in_use = True
            # Drawing every body as it is created makes building a scene in the GUI
            # several times slower; rendering resumes at the first step.
            self.client.configureDebugVisualizer(self.client.COV_ENABLE_RENDERING, 0)
        elif self.recycle and _RECYCLED.get(os.getpid()):
            # Emptied when its world closed (resetSimulation): as good as a new connection.
            self.client = _RECYCLED[os.getpid()].pop()
            self.recycled = True
        else:
            with c_stdout_silenced():
                from pybullet_utils import bullet_client

                self.client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.realtime = self.gui and _GUI.realtime
        self._rendering = not self.gui
        self._pacer = WallClockPacer()
        self.settings = settings or PhysicsSettings()
        self.client_id: int = self.client._client
        self._pre_step: list[Callable[[], None]] = []
        self._post_step: list[Callable[[], None]] = []
        self.step_count = 0
        self._closed = False
        self._step_simulation = None
        self._apply_settings()
        self.ground_id = self._add_ground() if ground else None

    def _apply_settings(self) -> None:
        # The GUI connection is shared and may hold a closed world's bodies; a fresh DIRECT
        # client is empty already (its reset cost 4 ms of the 15 ms a world takes to open).
        if self.gui:
            self.client.resetSimulation()
        apply_settings(self.client_id, self.settings)

    def _add_ground(self) -> int:
        c = self.client
        shape = c.createCollisionShape(c.GEOM_PLANE)
        # The renderers draw no GEOM_PLANE visual, so the floor is seen as a thin large box.
        visual = c.createVisualShape(
            c.GEOM_BOX, halfExtents=[5.0, 5.0, 0.0005], visualFramePosition=[0, 0, -0.0005], rgbaColor=[0.85, 0.85, 0.8, 1.0]
        )
        return c.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=shape, baseVisualShapeIndex=visual)

    @property
    def timestep_s(self) -> float:
        """Fixed step in seconds."""
        return self.settings.timestep_s

    @property
    def time_s(self) -> float:
        """Simulated time since the world was built, seconds (step count x timestep)."""
        return self.step_count * self.settings.timestep_s

    @property
    def gravity(self) -> np.ndarray:
        """Gravity vector in m/s^2, world frame."""
        return np.asarray(self.settings.gravity_m_s2, dtype=float)

    def add_pre_step(self, fn: Callable[[], None]) -> None:
        """Call ``fn()`` before every physics step (controllers apply their torques here)."""
        self._pre_step.append(fn)

    def remove_pre_step(self, fn: Callable[[], None]) -> None:
        self._pre_step.remove(fn)

    def add_post_step(self, fn: Callable[[], None]) -> None:
        """Call ``fn()`` after every physics step (sensors, loggers)."""
        self._post_step.append(fn)

    def remove_post_step(self, fn: Callable[[], None]) -> None:
        self._post_step.remove(fn)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` fixed steps, running the pre/post-step hooks around each."""
        if self._closed:
            raise ValueError("this World is closed; build a new World for a new episode")
        if not self._rendering:
            self.client.configureDebugVisualizer(self.client.COV_ENABLE_RENDERING, 1)
            self._rendering = True
        # pybullet_utils' client builds a new partial on every attribute access (~2 us): bind once.
        step_simulation = self._step_simulation
        if step_simulation is None:
            step_simulation = self._step_simulation = self.client.stepSimulation
        for _ in range(int(n)):
            for fn in tuple(self._pre_step):
                fn()
            step_simulation()
            self.step_count += 1
            for fn in tuple(self._post_step):
                fn()
            if self.realtime:
                self._pace()

    def _pace(self) -> None:
        """Sleep until the wall clock has caught up with simulated time (real-time watching)."""
        self._pacer(self.time_s)

    def add_box(
        self,
        half_extents_m,
        position_m,
        quat_wxyz=(1.0, 0.0, 0.0, 0.0),
        mass_kg: float = 0.0,
        rgba=(0.6, 0.5, 0.4, 1.0),
    ) -> int:
        """A box body (static if ``mass_kg == 0``); returns its body id."""
        c = self.client
        he = [float(v) for v in half_extents_m]
        shape = c.createCollisionShape(c.GEOM_BOX, halfExtents=he)
        visual = c.createVisualShape(c.GEOM_BOX, halfExtents=he, rgbaColor=list(rgba))
        return c.createMultiBody(
            baseMass=float(mass_kg),
            baseCollisionShapeIndex=shape,
            baseVisualShapeIndex=visual,
            basePosition=[float(v) for v in position_m],
            baseOrientation=list(xyzw_from_wxyz(quat_wxyz)),
        )

    def close(self) -> None:
        """Disconnect the client (idempotent); a GUI world empties the shared GUI client instead."""
        if not self._closed and self.gui:
            self._closed = True
            # The GUI connection stays open for the next GUI world (module docstring).
            try:
                self.client.removeAllUserDebugItems()
                self.client.resetSimulation()
            except Exception:  # the window was closed by the user
                close_gui()
            _GUI.in_use = False
        elif not self._closed and self.recycle:
            self._closed = True
            try:
                self.client.resetSimulation()
            except Exception:  # the client is gone: nothing to keep
                return
            self._step_simulation = None
            if not _RECYCLED:
                atexit.register(_disconnect_recycled)
            spare = _RECYCLED.setdefault(os.getpid(), [])
            if len(spare) < _MAX_RECYCLED:
                spare.append(self.client)
            else:
                self.client.disconnect()
                self.client._client = -1
        elif not self._closed:
            self._closed = True
            try:
                self.client.disconnect()
            except Exception:  # already disconnected (e.g. the GUI window was closed)
                pass
            # The id may be reused by a later connection; make sure the
            # BulletClient's __del__ cannot disconnect that one.
            self.client._client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
