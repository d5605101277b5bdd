"""Progress bars only on a terminal; one plain log line at the start and end of a stage otherwise."""

from __future__ import annotations

import io
import logging

import pytest

from kinpractice.progress import Progress


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.INFO)
        self.records = []

    def emit(self, record):
        self.records.append(record)


@pytest.fixture()
def progress_log():
    # The command line's handler stops propagation (plain lines on stderr), so listen on the logger itself.
    log = logging.getLogger("kinpractice.progress")
    handler, level = _Records(), log.level
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    yield handler
    log.removeHandler(handler)
    log.setLevel(level)


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_not_a_terminal_gives_log_lines_and_no_carriage_returns(progress_log):
    stream = io.StringIO()
    with Progress(total=5, desc="collect", unit="throw", file=stream) as bar:
        for _ in range(5):
            bar.update(1)
        bar.set_postfix_str("R 0.9")
    assert stream.getvalue() == ""
    lines = [r.getMessage() for r in progress_log.records]
    assert lines[0] == "collect: started (0/5 throw)"
    assert lines[1].startswith("collect: 5/5 throw in ") and lines[1].endswith("(R 0.9)")
    assert len(lines) == 2


def test_a_terminal_gets_the_tqdm_bar_and_no_log_lines(progress_log):
    stream = _Terminal()
    with Progress(total=3, desc="practice pouring", unit="movement", file=stream) as bar:
        bar.update(3)
    assert "\r" in stream.getvalue() and "3/3" in stream.getvalue()
    assert progress_log.records == []


def test_disabled_shows_nothing(progress_log):
    stream = _Terminal()
    with Progress(total=3, desc="x", file=stream, enabled=False) as bar:
        bar.update(3)
    assert stream.getvalue() == "" and progress_log.records == []


def test_reset_logs_the_finished_sub_stage(progress_log):
    bar = Progress(total=2, desc="learn", file=io.StringIO())
    bar.update(2)
    bar.set_description("learn latent/exact")
    bar.reset(total=4)
    bar.update(4)
    bar.close()
    lines = [r.getMessage() for r in progress_log.records]
    assert lines[1].startswith("learn latent/exact: 2/2 it") and lines[2].startswith("learn latent/exact: 4/4 it")


def test_the_command_line_prints_stage_lines_on_stderr_when_it_is_not_a_terminal(capsys):
    from kinpractice.progress import send_progress_to_stderr

    send_progress_to_stderr()
    send_progress_to_stderr()  # once is enough; a second call adds no second handler
    with Progress(total=2, desc="demos", unit="demo") as bar:
        bar.update(2)
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "demos: started (0/2 demo)" and err[1].startswith("demos: 2/2 demo in ")
    assert len(err) == 2 and "\r" not in "".join(err)
