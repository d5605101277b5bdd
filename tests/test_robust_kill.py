"""A killed or interrupted ``practice`` leaves no worker process behind (Linux: reads /proc)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from kinpractice.experiments import get_experiment
from kinpractice.experiments.pipeline import record_demonstrations
from kinpractice.knowledge import KnowledgeBase

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")


def _stat(pid: int) -> tuple[int, str] | None:
    """(parent pid, state letter) of ``pid``, or None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    return int(fields[1]), fields[0]


def _alive(pid: int) -> bool:
    stat = _stat(pid)
    return stat is not None and stat[1] != "Z"  # a zombie has ended; only its exit status is left


def _children(pid: int) -> list[int]:
    return [int(d) for d in os.listdir("/proc") if d.isdigit() and (_stat(int(d)) or (0,))[0] == pid]


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


@pytest.fixture(scope="module")
def demo_db(tmp_path_factory) -> Path:
    exp = get_experiment("reach3")
    path = tmp_path_factory.mktemp("kill") / "demos.db"
    with KnowledgeBase(path, create=True) as kb:
        record_demonstrations(exp, exp.make_task(), kb, seed=0)
    return path


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "Ctrl-C"])
def test_no_worker_outlives_practice(tmp_path, demo_db, signum):
    db = tmp_path / "demos.db"
    db.write_bytes(demo_db.read_bytes())
    # Enough query points that the run is still going when the signal comes, also where most searches
    # succeed at their first execution (40 points took 12 s on an idle machine).
    proc = subprocess.Popen(
        [sys.executable, "-m", "kinpractice.cli", "practice", "reach3", "--db", str(db), "--add", "200",
         "--workers", "2", "--backend", "process", "--seed", "1"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        # A shell without job control starts background commands with SIGINT ignored, and Python
        # keeps an inherited SIG_IGN: give the child the default disposition, as a terminal would.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120  # a loaded machine needs tens of seconds to start the pool
        workers: list[int] = []
        while time.monotonic() < deadline and proc.poll() is None:
            workers = [p for p in _children(proc.pid) if "multiprocessing" in _cmdline(p)]
            if sum("spawn" in _cmdline(p) for p in workers) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None and len(workers) >= 2, "the pool never started"
        os.kill(proc.pid, signum)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if signum == signal.SIGINT:
        assert proc.returncode == 130, err
        assert err.strip().splitlines()[-1] == "kinpractice practice: interrupted", err
    # The watcher polls every 0.25 s; the margin covers a machine busy with other processes.
    gone_by = time.monotonic() + 10
    while any(_alive(p) for p in workers) and time.monotonic() < gone_by:
        time.sleep(0.05)
    left = [(p, _cmdline(p)[:80]) for p in workers if _alive(p)]
    for p, _ in left:  # do not leave them running when the test fails
        os.kill(p, signal.SIGKILL)
    assert not left, f"worker processes outlived practice: {left}"
    # What was committed before the signal is a resumable database.
    with KnowledgeBase(db, readonly=True) as kb:
        assert kb.count("reach3", "demonstration") == 8
