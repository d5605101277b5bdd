"""``kinpractice teach pouring`` in a real pybullet GUI under Xvfb, driven by xdotool.

The test starts its own X server (``Xvfb``), runs the command in a
subprocess, waits for the session's status lines on its stdout, presses the
keys with ``xdotool``, drags the mouse over the arm (its pixel computed from
the teaching view, :meth:`GuiView.pixel`) and reads the saved demonstration
back from the database.
"""

from __future__ import annotations

import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

QUERY = (0.5, 0.15, 0.5)
WIDTH, HEIGHT = 800, 600


def _require(tool: str, package: str) -> None:
    if shutil.which(tool) is None:
        pytest.skip(f"{package} not installed (apt-get install {package}); the GUI test needs it")


@pytest.fixture()
def xvfb(xvfb_display):
    _require("xdotool", "xdotool")
    return xvfb_display


class _Lines:
    """The subprocess's stdout, line by line, waited on with a timeout."""

    def __init__(self, stream):
        self.q: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            self.q.put(line.rstrip("\n"))
        self.q.put(None)

    def wait_for(self, text: str, timeout_s: float) -> str:
        self.times = getattr(self, "times", {})
        start = time.monotonic()
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                line = self.q.get(timeout=max(0.01, deadline - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"no line with {text!r} within {timeout_s} s; saw {self.seen}") from None
            if line is None:
                raise AssertionError(f"the command ended before printing {text!r}; saw {self.seen}")
            self.seen.append(line)
            if text in line:
                self.times[text] = round(time.monotonic() - start, 1)
                return line


@pytest.mark.gui
def test_teach_pouring_in_the_gui_by_mouse(xvfb, tmp_path):
    from kinpractice.knowledge import KnowledgeBase
    from kinpractice.tasks.pouring.by_hand import flange_pixel, pouring_view
    from kinpractice.tasks.pouring.task import PouringTask

    t_start = time.monotonic()
    env = {**os.environ, "DISPLAY": xvfb}
    db = tmp_path / "taught.db"
    cmd = [sys.executable, "-m", "kinpractice.cli", "teach", "pouring", "--query", ",".join(map(str, QUERY)),
           "--out", str(db), "--width", str(WIDTH), "--height", str(HEIGHT)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            cwd=Path(__file__).resolve().parents[1])

    def xdo(*args) -> str:
        return subprocess.run(["xdotool", *map(str, args)], env=env, check=True, capture_output=True,
                              text=True, timeout=20).stdout

    try:
        lines = _Lines(proc.stdout)
        lines.wait_for("ready:", 300)
        window = xdo("search", "--name", "Bullet").split()[0]
        task = PouringTask()
        u, v = flange_pixel(task, QUERY, WIDTH, HEIGHT)
        xdo("mousemove", "--window", window, int(u), int(v))
        xdo("key", "r")
        lines.wait_for("recording...", 60)
        # Drag to the left of the screen by 120 px in 12 moves, then hold the mouse there until
        # the take is 0.5 s long in simulated time (the session prints it): under Xvfb on a loaded
        # machine the simulation runs many times slower than real time, and the picking
        # constraint needs a few tenths of a simulated second to pull the arm to the mouse.
        drag_px = np.array([-120.0, 0.0])
        xdo("mousedown", "1")
        for k in range(1, 13):
            xdo("mousemove", "--window", window, int(u + drag_px[0] * k / 12), int(v + drag_px[1] * k / 12))
            time.sleep(0.05)
        lines.wait_for("recording 0.", 240)  # the first half-second line: 0.5 s (or 0.6 s at a poll boundary)
        xdo("mouseup", "1")
        xdo("key", "r")
        lines.wait_for("S saves", 240)
        xdo("key", "s")
        lines.wait_for("saved as movement", 120)
        xdo("key", "q")
        lines.wait_for("demonstration(s) saved", 60)
        assert proc.wait(30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    elapsed = time.monotonic() - t_start

    with KnowledgeBase(db) as kb:
        movements = kb.movements("pouring", "demonstration")
    assert len(movements) == 1
    m = movements[0]
    np.testing.assert_allclose(m.query, QUERY, rtol=0, atol=1e-12)
    t = np.asarray(m.trajectory["t"])
    # 100 Hz: the recorder's samples are exactly 10 ms apart.
    np.testing.assert_allclose(np.diff(t), 0.01, rtol=0, atol=1e-9)
    assert m.extra["teacher"]["input"] == "mouse"
    # The drag pulled the gripper 120 px to the left; the flange's pixel must follow mostly
    # leftwards. The picked point is on the gripper's surface a few cm from the flange and
    # the compliant wrist turns under the pull, so only direction and a third of the length
    # are asserted: at least 40 px left, and at most half as much sideways (within 27 deg).
    view = pouring_view(QUERY[:2])
    p0 = np.array(view.pixel(m.trajectory["tool_pos"][0], WIDTH, HEIGHT))
    p1 = np.array(view.pixel(m.trajectory["tool_pos"][-1], WIDTH, HEIGHT))
    moved = p1 - p0
    assert moved[0] < -40, f"the flange moved {moved} px on screen; the mouse dragged it {drag_px} px"
    assert abs(moved[1]) < 0.5 * abs(moved[0]), f"the flange moved {moved} px; the drag was horizontal"
    print(f"GUI teaching test: {elapsed:.1f} s wall (waits, s: {lines.times}); flange moved {moved.round(1)} px; "
          f"{len(t)} samples")
