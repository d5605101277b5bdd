"""Progress of long runs: a tqdm bar on a terminal, one plain log line per stage otherwise.

In a log file a tqdm bar is a carriage-return line per update. So the bar is
shown only when its stream is a terminal (tqdm's ``disable=None``); when it
is not, the stage's start and end are logged instead, one line each, on the
``kinpractice.progress`` logger (the command line sends it to stderr).
"""

from __future__ import annotations

import logging
import sys
import time

logger = logging.getLogger(__name__)


class Progress:
    """A tqdm bar (terminal) or two log lines (not a terminal) for one stage of a run.

    Parameters
    ----------
    total : int or None
        Number of steps of the stage, if known.
    desc : str
        Name of the stage.
    unit : str
        What one step is ("demo", "throw", "movement").
    initial : int
        Steps already done (a resumed run).
    enabled : bool
        False: neither a bar nor log lines.
    file : stream, optional
        Where the bar goes (stderr by default).
    """

    def __init__(self, total=None, desc: str = "", unit: str = "it", initial: int = 0, enabled: bool = True,
                 file=None, **tqdm_kwargs):
        from tqdm import tqdm

        self.file = sys.stderr if file is None else file
        self.bar = tqdm(total=total, desc=desc, unit=unit, initial=initial, file=self.file,
                        disable=None if enabled else True, dynamic_ncols=True, **tqdm_kwargs)
        self.log_lines = bool(enabled) and bool(self.bar.disable)
        self.total, self.desc, self.unit = total, desc, unit
        self.n = int(initial)
        self.postfix = ""
        self._t0 = time.perf_counter()
        self._closed = False
        if self.log_lines:
            logger.info("%s: started%s", desc, f" ({self.n}/{total} {unit})" if total is not None else "")

    def update(self, n: int = 1) -> None:
        self.n += int(n)
        self.bar.update(n)

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        self.postfix = str(text)
        self.bar.set_postfix_str(text, refresh=refresh)

    def set_description(self, desc: str) -> None:
        self.desc = str(desc)
        self.bar.set_description(desc)

    def reset(self, total=None) -> None:
        """Start the bar again (a new sub-stage with ``total`` steps)."""
        if self.log_lines and self.n:
            self._log_done()
        self.n, self.total, self._t0 = 0, total, time.perf_counter()
        self.bar.reset(total=total)

    def write(self, line: str) -> None:
        """Print a line to stdout without breaking the bar."""
        from tqdm import tqdm

        tqdm.write(line, file=sys.stdout)

    def _log_done(self) -> None:
        total = f"/{self.total}" if self.total is not None else ""
        tail = f" ({self.postfix})" if self.postfix else ""
        logger.info("%s: %d%s %s in %.1f s%s", self.desc, self.n, total, self.unit, time.perf_counter() - self._t0, tail)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.bar.close()
        if self.log_lines:
            self._log_done()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is when a line is logged (it may be replaced after setup)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def send_progress_to_stderr() -> None:
    """Show the ``kinpractice.progress`` log lines on stderr, as plain lines (the command line calls this)."""
    if any(isinstance(h, _StderrHandler) for h in logger.handlers):
        return
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("%(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False


__all__ = ["Progress", "send_progress_to_stderr"]
