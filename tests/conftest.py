"""Fixtures shared by the test modules."""

import os
import shutil
import subprocess
import time

import pytest


@pytest.fixture()
def xvfb_display():
    """A private virtual X display (``":N"``) for a GUI test; the test skips, saying why, without Xvfb."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb not installed (apt-get install xvfb); the GUI test needs it")
    n = next((n for n in range(90, 200) if not os.path.exists(f"/tmp/.X11-unix/X{n}")
              and not os.path.exists(f"/tmp/.X{n}-lock")), None)
    if n is None:
        pytest.skip("no free X display number in :90..:199")
    proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    while not os.path.exists(f"/tmp/.X11-unix/X{n}"):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.skip(f"Xvfb :{n} did not start")
        time.sleep(0.05)
    try:
        yield f":{n}"
    finally:
        proc.terminate()
        proc.wait(10)
