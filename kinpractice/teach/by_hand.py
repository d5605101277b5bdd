"""Kinesthetic teaching by hand: a person drags the compliant arm in the pybullet GUI and a recorder samples it.

The session (:func:`teach_by_hand`) runs one loop whatever moves the arm:

* an input source (:class:`MouseAndKeys`) that reads the GUI's keyboard;
  the arm is pulled by pybullet's own mouse picking (a point-to-point
  constraint between the clicked point of a link and the mouse ray), so the
  session does nothing for the mouse;
* or a scripted hand (:class:`ScriptedHand`) for headless runs: a
  spring-damper force on the link the mouse would pull, applied with
  ``applyExternalForce`` before every step, and key presses at given times.

The arm stays in compliant mode (gravity compensation with the held tool's
payload model, :meth:`kinpractice.sim.arm.Arm.set_compliant`) while it is
taught, so it moves only where it is pulled. Keys (``KEYS``; shown as text in
the GUI): ``r`` starts and stops the recording, ``n`` throws the take away
and rebuilds the scene (redo), ``s`` saves the stopped take, ``q`` ends the
session. The recorder stores the joint angles after every physics step and
resamples them to 100 Hz (:class:`~kinpractice.teach.recorder.Recorder`), as
for the scripted teacher.

What the recording means for a task (its reward when the take ends, how it
is fitted and stored) is the scene's business: a scene object
(:class:`TeachingScene`) is built by the task and handed to the session.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from kinpractice.teach.recorder import Recorder, Recording

logger = logging.getLogger(__name__)

#: Key -> session action (``r`` toggles the recording).
KEYS = {"r": "record", "n": "redo", "s": "save", "q": "quit"}

#: The on-screen help line.
HELP_TEXT = "drag the arm with the mouse   R: start/stop recording   N: redo   S: save   Q: quit"


# ---------------------------------------------------------------------- camera
@dataclass(frozen=True)
class GuiView:
    """A GUI camera: orbit about ``target_m`` (metres) at ``distance_m``, yaw and pitch in degrees.

    The GUI's own view is pybullet's ``computeViewMatrixFromYawPitchRoll(target,
    distance, yaw, pitch, 0, up=z)`` and its projection a 90 deg vertical field
    of view with near 0.01 m and far 1000 m at the window's aspect (checked
    against ``getDebugVisualizerCamera``), so a world point's pixel can be
    computed without asking the GUI (:meth:`pixel`).
    """

    target_m: tuple[float, float, float]
    distance_m: float
    yaw_deg: float
    pitch_deg: float

    def view_matrix(self) -> np.ndarray:
        """The 4x4 world-to-camera matrix (row-major numpy)."""
        from kinpractice.sim._silence import import_pybullet

        pybullet = import_pybullet()
        v = pybullet.computeViewMatrixFromYawPitchRoll(list(self.target_m), float(self.distance_m),
                                                       float(self.yaw_deg), float(self.pitch_deg), 0.0, 2)
        return np.asarray(v, dtype=float).reshape(4, 4).T

    @staticmethod
    def projection_matrix(width_px: int, height_px: int) -> np.ndarray:
        """The GUI's 4x4 projection matrix (row-major numpy) for a window of that size."""
        from kinpractice.sim._silence import import_pybullet

        pybullet = import_pybullet()
        p = pybullet.computeProjectionMatrixFOV(90.0, float(width_px) / float(height_px), 0.01, 1000.0)
        return np.asarray(p, dtype=float).reshape(4, 4).T

    def pixel(self, point_m, width_px: int, height_px: int) -> tuple[float, float]:
        """Window pixel (x right, y down, from the top-left corner) where the world point is drawn."""
        clip = self.projection_matrix(width_px, height_px) @ self.view_matrix() @ np.append(np.asarray(point_m, float), 1.0)
        if clip[3] <= 0:
            raise ValueError(f"the point {list(point_m)} m is behind the camera")
        ndc = clip[:3] / clip[3]
        return (ndc[0] + 1.0) / 2.0 * width_px, (1.0 - ndc[1]) / 2.0 * height_px

    def unproject(self, ndc_x: float, ndc_y: float, distance_m: float, width_px: int, height_px: int) -> np.ndarray:
        """World point seen at normalized device coordinates (ndc_x, ndc_y) in [-1, 1], ``distance_m`` from the eye."""
        inv = np.linalg.inv(self.projection_matrix(width_px, height_px) @ self.view_matrix())
        near = inv @ np.array([ndc_x, ndc_y, -1.0, 1.0])
        far = inv @ np.array([ndc_x, ndc_y, 1.0, 1.0])
        near, far = near[:3] / near[3], far[:3] / far[3]
        d = (far - near) / np.linalg.norm(far - near)
        eye = np.linalg.inv(self.view_matrix())[:3, 3]
        return eye + d * float(distance_m)

    def apply(self, client) -> None:
        """Point the GUI's camera at this view."""
        client.resetDebugVisualizerCamera(float(self.distance_m), float(self.yaw_deg), float(self.pitch_deg),
                                          list(self.target_m))


# ---------------------------------------------------------------------- scenes
class TeachingScene(Protocol):
    """What a task gives the session: a world with a compliant arm, and what a take means.

    Attributes
    ----------
    world : kinpractice.sim.World
    arm : kinpractice.sim.Arm
        In compliant mode, its payload model set for the held tool.
    view : GuiView
        The camera the GUI starts with.
    """

    world: object
    arm: object
    view: GuiView

    def end_take(self, recording: Recording) -> str:
        """The take is over (the arm is still where it was left): measure, return the text to show (the reward)."""

    def save(self, recording: Recording) -> str:
        """Fit and store the take; return the text to show (e.g. the database id). ValueError if it cannot."""

    def close(self) -> None:
        """Release the world (a GUI world leaves the window open for the next scene)."""


# ---------------------------------------------------------------------- input sources
class InputSource(Protocol):
    """What moves the arm and presses the keys."""

    realtime: bool

    def attach(self, scene: TeachingScene, t_s: float) -> None:
        """A new scene was built (at the start and after every redo) at session time ``t_s``, seconds."""

    def keys(self, scene: TeachingScene, t_s: float) -> list[str]:
        """Keys pressed since the last call (characters of :data:`KEYS`); ``t_s`` is the session time, seconds."""


class MouseAndKeys:
    """The person at the GUI: the mouse drags links (pybullet's picking), keys come from ``getKeyboardEvents``.

    The session runs in real time with this source (:attr:`realtime`), so a
    drag takes as long in the simulation as on the screen when the machine is
    fast enough.
    """

    realtime = True

    def __init__(self):
        self._down: set[int] = set()

    def attach(self, scene: TeachingScene, t_s: float) -> None:
        self._down.clear()

    def keys(self, scene: TeachingScene, t_s: float) -> list[str]:
        c = scene.world.client
        events = c.getKeyboardEvents()
        out = []
        for code, state in events.items():
            # A key pressed and released between two polls arrives as released only.
            if state & c.KEY_WAS_TRIGGERED:
                self._down.add(code)
            elif state & c.KEY_WAS_RELEASED and code not in self._down:
                pass
            else:
                continue
            if 0 <= code < 256 and chr(code).lower() in KEYS:
                out.append(chr(code).lower())
        for code, state in events.items():
            if state & c.KEY_WAS_RELEASED:
                self._down.discard(code)
        return out


@dataclass
class ScriptedHand:
    """A scripted stand-in for the mouse: pulls a point of one arm link along a path, presses keys at given times.

    pybullet's mouse picking joins the clicked point of a link to the mouse ray's
    point with a point-to-point constraint and moves that point in the plane of
    the screen; this hand does the same with a spring-damper on the grabbed
    point, ``F = K (p_grab + d(t) - p) - D v``, applied before every step with
    ``applyExternalForce`` at the point (world frame).

    Parameters
    ----------
    link_name : str
        Arm link grabbed (e.g. ``"arm_left_7_link"``, the wrist), at its centre of mass.
    displacement_m : callable t_s -> (3,)
        Where the hand has moved the grabbed point, metres from where it grabbed,
        ``t_s`` seconds after grabbing.
    grab_s, release_s : float
        Session times (seconds since the scene was built) of grabbing and letting go.
    keys_at : sequence of (t_s, key)
        Key presses (characters of :data:`KEYS`) at session times, seconds.
    stiffness_n_m, damping_ns_m : float
        The hand's spring (N/m) and damper (N s/m).
    max_force_n : float
        The pull is clipped to this magnitude, newtons (as the picking
        constraint's force limit).
    """

    link_name: str
    displacement_m: Callable[[float], Sequence[float]]
    grab_s: float
    release_s: float
    keys_at: Sequence[tuple[float, str]] = ()
    stiffness_n_m: float = 400.0
    damping_ns_m: float = 40.0
    max_force_n: float = 200.0
    #: Headless hands run as fast as the simulation goes.
    realtime: bool = False
    _grab: np.ndarray | None = field(default=None, repr=False)
    _offset_s: float = field(default=0.0, repr=False)
    _pending: list = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        if not (self.release_s > self.grab_s >= 0):
            raise ValueError(f"need 0 <= grab_s < release_s seconds, got {self.grab_s}, {self.release_s}")
        for t, key in self.keys_at:
            if key not in KEYS:
                raise ValueError(f"unknown key {key!r}; the session knows {sorted(KEYS)}")
        if self.stiffness_n_m < 0 or self.damping_ns_m < 0 or self.max_force_n <= 0:
            raise ValueError("the hand needs stiffness and damping >= 0 and max_force_n > 0")
        self._pending = sorted(self.keys_at)

    def attach(self, scene: TeachingScene, t_s: float) -> None:
        self._grab = None
        # Session time = the world's time plus this offset (a redo builds a new world at 0 s).
        self._offset_s = float(t_s) - scene.world.time_s
        arm = scene.arm
        link = arm.link_index(self.link_name)
        c = scene.world.client

        def pull() -> None:
            t = scene.world.time_s + self._offset_s
            if not (self.grab_s <= t < self.release_s):
                return
            state = c.getLinkState(arm.body_id, link, computeLinkVelocity=1)
            p, v = np.asarray(state[0]), np.asarray(state[6])
            if self._grab is None:
                self._grab = p.copy()
            target = self._grab + np.asarray(self.displacement_m(t - self.grab_s), dtype=float)
            force = self.stiffness_n_m * (target - p) - self.damping_ns_m * v
            n = np.linalg.norm(force)
            if n > self.max_force_n:
                force *= self.max_force_n / n
            c.applyExternalForce(arm.body_id, link, force.tolist(), p.tolist(), c.WORLD_FRAME)

        scene.world.add_pre_step(pull)

    def keys(self, scene: TeachingScene, t_s: float) -> list[str]:
        out = []
        while self._pending and self._pending[0][0] <= t_s:
            out.append(self._pending.pop(0)[1])
        return out


# ---------------------------------------------------------------------- the session
class _Overlay:
    """The on-screen text (GUI only; the lines are kept for headless callers too)."""

    def __init__(self, scene: TeachingScene, width_px: int, height_px: int):
        self.scene = scene
        self.lines = {"help": HELP_TEXT, "status": "", "result": ""}
        self._ids: dict[str, int] = {}
        self._size = (width_px, height_px)

    def show(self, key: str, text: str) -> None:
        if self.lines.get(key) == text and key in self._ids:
            return
        self.lines[key] = text
        world = self.scene.world
        if not world.gui:
            return
        c = world.client
        row = {"help": 0, "status": 1, "result": 2}[key]
        view = self.scene.view
        pos = view.unproject(-0.95, 0.92 - 0.07 * row, 0.5 * view.distance_m, *self._size)
        colour = {"help": [0.1, 0.1, 0.1], "status": [0.0, 0.2, 0.7], "result": [0.7, 0.1, 0.0]}[key]
        kwargs = {"replaceItemUniqueId": self._ids[key]} if key in self._ids else {}
        self._ids[key] = c.addUserDebugText(text or " ", pos.tolist(), textColorRGB=colour, textSize=1.2, **kwargs)


@dataclass
class TeachingResult:
    """What a session did.

    Attributes
    ----------
    saved : list of str
        The scene's text for every saved take.
    takes : list of Recording
        Every take that was stopped (saved or not), in order.
    messages : list of str
        Everything shown on the status and result lines, in order.
    stopped_by : str
        ``"quit"``, ``"window closed"`` or ``"time limit"``.
    """

    saved: list[str] = field(default_factory=list)
    takes: list[Recording] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    stopped_by: str = ""


def teach_by_hand(
    make_scene: Callable[[], TeachingScene],
    hand: InputSource,
    *,
    rate_hz: float = 100.0,
    poll_every_s: float = 0.025,
    max_session_s: float | None = None,
    window_px: tuple[int, int] = (1024, 768),
    info: dict | None = None,
    on_message: Callable[[str], None] | None = None,
) -> TeachingResult:
    """Run a teaching session until the quit key (or ``max_session_s`` of simulated time).

    Parameters
    ----------
    make_scene : callable () -> TeachingScene
        Builds the scene, at the start and at every redo (the old one is closed first).
    hand : InputSource
        :class:`MouseAndKeys` in the GUI, :class:`ScriptedHand` headless.
    rate_hz : float
        Recorder rate, Hz.
    poll_every_s : float
        Keys are read every this many simulated seconds (each read is a round
        trip to the GUI).
    max_session_s : float, optional
        Ends the session after this much simulated time, seconds.
    window_px : (int, int)
        GUI window size, pixels (places the on-screen text).
    info : dict, optional
        Added to every take's ``Recording.info``.
    on_message : callable (str), optional
        Called with every status and result line as it is shown (the command
        line prints them).

    Returns
    -------
    TeachingResult
    """
    recorder = Recorder(rate_hz=rate_hz)
    result = TeachingResult()
    holder = {"scene": make_scene()}
    try:
        _session(holder, make_scene, hand, recorder, result, poll_every_s, max_session_s, window_px, dict(info or {}),
                 on_message)
    finally:
        holder["scene"].close()
    return result


def _session(holder, make_scene, hand, recorder, result, poll_every_s, max_session_s, window_px, info,
             on_message) -> None:
    session_t = 0.0

    def begin(new_scene) -> tuple:
        holder["scene"] = new_scene
        if new_scene.world.gui:
            new_scene.view.apply(new_scene.world.client)
        hand.attach(new_scene, session_t)
        if hand.realtime:
            new_scene.world.realtime = True
        ov = _Overlay(new_scene, *window_px)
        ov.show("help", HELP_TEXT)
        return new_scene, ov

    def say(line: str, text: str) -> None:
        overlay.show(line, text)
        if not text:
            return
        result.messages.append(text)
        logger.info("%s", text)
        if on_message is not None:
            on_message(text)

    scene, overlay = begin(holder["scene"])
    world = scene.world
    dt = world.timestep_s
    poll_every = max(1, int(round(poll_every_s / dt)))
    state = "idle"
    take: Recording | None = None
    t_rec = 0.0
    steps = 0
    say("status", "ready: drag the arm with the mouse; R starts the recording")
    while True:
        if max_session_s is not None and session_t >= max_session_s:
            result.stopped_by = "time limit"
            break
        if steps % poll_every == 0:
            if world.gui and not world.client.isConnected():
                result.stopped_by = "window closed"
                break
            keys = hand.keys(scene, session_t)
            action = None
            for key in keys:
                action = KEYS[key]
                if action == "quit":
                    break
                if action == "record" and state == "idle":
                    recorder.clear()
                    t_rec = 0.0
                    recorder.add(0.0, scene.arm.joint_positions())
                    state = "recording"
                    say("status", "recording... R stops it")
                    say("result", "")
                elif action == "record" and state == "recording":
                    try:
                        take = recorder.finish(scene.arm.chain, scene.arm.joint_names,
                                               {**info, "teacher": "by hand", "steps": recorder.n_raw - 1})
                    except ValueError as exc:
                        state = "idle"
                        say("status", f"take too short ({exc}); R records again")
                        continue
                    result.takes.append(take)
                    state = "measuring"
                    say("status", f"stopped after {take.duration_s:.2f} s; measuring...")
                    say("result", scene.end_take(take))
                    state = "stopped"
                    say("status", "S saves the take, N redoes it")
                elif action == "save" and state == "stopped":
                    say("status", "fitting and storing...")
                    try:
                        text = scene.save(take)
                    except ValueError as exc:
                        say("status", f"not saved: {exc}; N redoes the take")
                        continue
                    result.saved.append(text)
                    state = "saved"
                    say("status", text + "; N teaches another, Q quits")
                elif action == "save":
                    say("status", {"idle": "nothing recorded yet: R starts the recording",
                                   "recording": "R stops the recording first",
                                   "saved": "this take is saved already"}[state])
                elif action == "redo":
                    scene.close()
                    scene, overlay = begin(make_scene())
                    world = scene.world
                    state = "idle"
                    take = None
                    say("status", "redo: the scene is as at the start; R starts the recording")
            if action == "quit":
                result.stopped_by = "quit"
                break
            if state == "recording" and steps % (4 * poll_every) == 0:
                text = f"recording {t_rec:.1f} s... R stops it"
                # Every half second of the take goes to the log and the terminal too.
                if int(t_rec / 0.5 + 1e-9) > int((t_rec - 4 * poll_every * dt) / 0.5 + 1e-9):
                    say("status", text)
                else:
                    overlay.show("status", text)
        world.step()
        steps += 1
        session_t += dt
        if state == "recording":
            t_rec += dt
            recorder.add(t_rec, scene.arm.joint_positions())


__all__ = ["HELP_TEXT", "KEYS", "GuiView", "InputSource", "MouseAndKeys", "ScriptedHand", "TeachingResult",
           "TeachingScene", "teach_by_hand"]
