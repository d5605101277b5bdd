"""``--gui`` / ``--realtime`` on the simulation commands: the plumbing headless, one real run under Xvfb."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from kinpractice.cli import build_parser, main
from kinpractice.commands._gui import GUI_COMMANDS, apply_gui_options
from kinpractice.sim import world as world_module


@pytest.fixture()
def restore_gui_default():
    yield
    world_module.set_default_gui(False)


@pytest.mark.parametrize("argv", [
    ["record", "pouring", "--out", "x.db"], ["record", "throwing", "--out", "x.db"],
    ["render", "pouring", "--query", "0.5,0.15,0.6", "--out", "x.gif"], ["render", "throwing", "--out", "x.gif"],
    ["evaluate", "pouring", "--db", "x.db"], ["practice", "pouring", "--db", "x.db", "--add", "1"],
    ["reproduce", "pouring", "--out", "d"], ["reproduce", "throwing", "--out", "d"],
])
def test_every_simulation_command_takes_gui_and_realtime(argv):
    assert argv[0] in GUI_COMMANDS
    args = build_parser().parse_args(argv + ["--gui", "--realtime"])
    assert args.gui and args.realtime
    assert not build_parser().parse_args(argv).gui


def test_gui_forces_the_serial_backend_and_the_world_default(monkeypatch, restore_gui_default):
    monkeypatch.setattr(world_module, "display_problem", lambda: None)
    args = build_parser().parse_args(["practice", "pouring", "--db", "x.db", "--add", "1", "--backend", "process",
                                      "--workers", "2",
                                      "--gui", "--realtime"])
    apply_gui_options(args)
    assert args.backend == "serial" and args.workers == 1
    assert world_module.default_gui() and world_module._GUI.realtime


def test_without_gui_worlds_stay_direct(restore_gui_default):
    args = build_parser().parse_args(["practice", "pouring", "--db", "x.db", "--add", "1", "--backend", "process"])
    apply_gui_options(args)
    assert args.backend == "process" and not world_module.default_gui()
    with world_module.World() as w:
        assert not w.gui
        assert w.client.getConnectionInfo()["connectionMethod"] == w.client.DIRECT


def test_gui_without_a_display_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path, restore_gui_default):
    monkeypatch.delenv("DISPLAY", raising=False)
    code = main(["record", "throwing", "--out", str(tmp_path / "t.db"), "--gui"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "DISPLAY is not set" in err[0]
    assert not (tmp_path / "t.db").exists()
    assert not world_module.default_gui()


def test_realtime_needs_gui(capsys):
    assert main(["render", "throwing", "--out", "x.gif", "--realtime"]) == 2
    assert "needs --gui" in capsys.readouterr().err


@pytest.mark.gui
def test_record_throwing_with_gui_under_xvfb_gives_the_same_demonstration(xvfb_display, tmp_path):
    """The teacher's guiding runs in the GUI client; the stored demonstration is bit for bit the DIRECT one."""
    from kinpractice.knowledge import KnowledgeBase

    env = {**os.environ, "DISPLAY": xvfb_display}
    gui_db, direct_db = tmp_path / "gui.db", tmp_path / "direct.db"
    queries = tmp_path / "q.json"
    # One demonstration, where the teacher's flick lands within a centimetre without aiming
    # (about 1.12 m, 0.25 rad), so it is one guiding and one throw in the GUI.
    queries.write_text("[[1.12, 0.25]]")
    t0 = time.monotonic()
    run = subprocess.run([sys.executable, "-m", "kinpractice.cli", "record", "throwing", "--out", str(gui_db),
                          "--queries", str(queries), "--gui"],
                         env=env, capture_output=True, text=True, timeout=300, cwd=Path(__file__).resolve().parents[1])
    gui_s = time.monotonic() - t0
    assert run.returncode == 0, run.stderr[-2000:]
    assert "recorded 1 throwing demonstrations" in run.stdout
    assert main(["record", "throwing", "--out", str(direct_db), "--queries", str(queries)]) == 0
    with KnowledgeBase(gui_db) as a, KnowledgeBase(direct_db) as b:
        (ma,), (mb,) = a.movements("throwing"), b.movements("throwing")
    np.testing.assert_array_equal(ma.parameters, mb.parameters)
    np.testing.assert_array_equal(ma.query, mb.query)
    print(f"record throwing --gui under Xvfb: {gui_s:.1f} s wall")


@pytest.mark.gui
def test_a_throw_with_gui_is_shown_in_the_gui_and_lands_where_the_direct_throw_lands(xvfb_display, monkeypatch,
                                                                                    restore_gui_default):
    """With --gui a throw runs in the GUI connection, ball flight stepped in pybullet; the landing is DIRECT's."""
    from kinpractice.sim._silence import import_pybullet
    from kinpractice.tasks.throwing.task import ThrowingTask

    pb = import_pybullet()
    task = ThrowingTask()
    movement = task.demonstrate().dmp
    query = np.array([0.7, 0.1])
    direct = task.execute(movement, query, seed=3)
    assert direct.measurements.get("landing_x") is not None, direct.failure
    monkeypatch.setenv("DISPLAY", xvfb_display)
    world_module.set_default_gui(True)
    try:
        shown = task.execute(movement, query, seed=3)
        gui_id = world_module.gui_client()._client
        # The throw's bodies (arm with spoon, ball, floor, basket) stay in the window until the next throw.
        assert pb.getNumBodies(physicsClientId=gui_id) >= 4
        assert pb.getConnectionInfo(physicsClientId=gui_id)["connectionMethod"] == pb.GUI
    finally:
        world_module.close_gui()
    assert shown.failure == direct.failure
    # The DIRECT throw integrates the free flight in numpy with pybullet's own recurrence
    # (equal to pybullet stepping it to rounding, tests/test_throwing_fast_paths.py); 1 mm is the
    # fast paths' contract.
    for key in ("landing_x", "landing_y"):
        assert shown.measurements[key] == pytest.approx(direct.measurements[key], abs=1e-3)
