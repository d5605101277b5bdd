"""Where rollouts run: in this process, in a local process pool, or on Ray.

Every backend offers ``map_execute(task, jobs) -> list[Outcome]`` with
``jobs = [(movement, query, seed), ...]`` and returns the outcomes in job
order. The seed of every rollout is part of its job (derived by the learner
from the run seed, the epoch and the rollout index with
:func:`rollout_seed`), never from the worker that runs it, so the results for
a run seed are the same whatever the backend and the number of workers.

The Task is pickled to the workers (tasks keep plain configuration in
attributes and build a fresh simulator world inside ``execute``; see
``kinpractice.tasks.base``). Worker processes are started with the 'spawn'
(or 'forkserver') method, never 'fork': a forked child would inherit a
parent's pybullet client and threads.

Ray
---
``RayBackend`` (``--backend ray`` on the command line; needs
``pip install 'kinpractice[ray]'``) runs every rollout as a Ray task.

- On one machine: ``--backend ray --workers 2`` (or
  ``RayBackend(num_cpus=2)``) starts a local Ray instance with 2 CPUs,
  without the dashboard and without forwarding the workers' logs; starting
  it takes a few seconds, so it pays off only for long rollouts or many
  machines.
- On a cluster: start it with ``ray start --head`` on the head node and
  ``ray start --address=HEAD:6379`` on the others (each node needs
  kinpractice installed, with the same versions as the driver), then run the
  command with ``RAY_ADDRESS=HEAD:6379`` in its environment (or pass
  ``RayBackend(address=...)``); leave ``--workers`` unset.
- A session this process already had (the user's own ``ray.init``) is used
  as it is and left running. A session a RayBackend started is shared by the
  RayBackends open at the same time and shut down (or, for a cluster,
  disconnected from) when the last of them closes.

Faults: a rollout whose Ray worker or node dies is run again elsewhere (up
to :data:`RAY_MAX_RETRIES` times; rollouts are deterministic in their job,
so the outcome is the same); past that, :class:`BackendError` says so in one
line and nothing of the batch is stored, so rerunning the command resumes.
Worker processes end with the run: pool workers when their parent process
dies (SIGKILL included) or on Ctrl-C, Ray workers when their node's raylet
dies (with a local instance, together with the driver).

The task goes into Ray's object store once per ``map_execute`` call, not
once per rollout. Outcomes are bit-identical to ``SerialBackend``'s for the
same jobs, as for the process pool; ``tests/test_backends_ray.py`` checks it
on the synthetic task ``reach3``, rollouts and a whole structured search. (Ray
workers run with ``OMP_NUM_THREADS=1``: a task whose numbers depend on the
BLAS thread count would differ between backends.)
"""

from __future__ import annotations

import copy
import ctypes
import logging
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Sequence

import numpy as np

__all__ = [
    "BackendError",
    "SerialBackend",
    "ProcessPoolBackend",
    "RayBackend",
    "make_backend",
    "rollout_seed",
    "BACKENDS",
]


class BackendError(RuntimeError):
    """The backend lost rollouts (a cluster that went away); the command line prints it as one line, exit 1."""


#: Names accepted by :func:`make_backend`.
BACKENDS = ("serial", "process", "ray")


def rollout_seed(run_seed: int, *key: int) -> int:
    """A 32-bit rollout seed from the run seed and a key such as (epoch, index).

    ``np.random.SeedSequence(run_seed, spawn_key=key)`` gives statistically
    independent streams for distinct keys, so neighbouring rollouts do not
    share noise, and the value depends only on (run seed, key).
    """
    if int(run_seed) != run_seed or run_seed < 0:
        raise ValueError(f"run seed must be a non-negative integer, got {run_seed!r}")
    if any(int(k) != k or k < 0 for k in key):
        raise ValueError(f"seed key entries must be non-negative integers, got {key!r}")
    ss = np.random.SeedSequence(int(run_seed), spawn_key=tuple(int(k) for k in key))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def _check_jobs(jobs: Sequence[tuple[Any, Any, int]]) -> list[tuple[Any, np.ndarray, int]]:
    out = []
    for i, job in enumerate(jobs):
        if len(job) != 3:
            raise ValueError(f"job {i} must be (movement, query, seed), got {len(job)} items")
        movement, query, seed = job
        if int(seed) != seed:
            raise ValueError(f"job {i} seed must be an integer, got {seed!r}")
        out.append((movement, np.asarray(query, dtype=float), int(seed)))
    return out


def _execute_job(task, movement, query, seed):
    return task.execute(movement, query, seed=seed)


#: Seconds between two looks of a worker's watcher thread at its parent.
PARENT_POLL_S = 0.25
_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def _exit_if_orphaned(parent_pid: int) -> None:
    if os.getppid() != parent_pid:
        os._exit(1)


_WATCHED_PARENT: list[int] = []


def _start_parent_watch(parent_pid: int) -> None:
    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            _exit_if_orphaned(parent_pid)

    threading.Thread(target=watch, name="kinpractice-parent-watch", daemon=True).start()


def _ray_execute_job(task, movement, query, seed):
    # A Ray worker is a child of its node's raylet; with a local instance the raylet dies with the
    # driver, and its workers would go on with their rollouts for tens of seconds. The first rollout
    # in a worker starts a thread that ends the worker when its raylet is gone.
    if not _WATCHED_PARENT:
        _WATCHED_PARENT.append(os.getppid())
        if _WATCHED_PARENT[0] != 1:
            _start_parent_watch(_WATCHED_PARENT[0])
    return task.execute(movement, query, seed=seed)


def _watch_parent(parent_pid: int) -> None:
    """Initializer of pool workers: end this worker when the process that started it dies.

    A SIGKILLed parent cannot shut its pool down, and its workers would go on
    running the batch's rollouts. On Linux the kernel signals the worker when
    its parent goes (``prctl(PR_SET_PDEATHSIG)``); it sends the signal when the
    parent *thread* that spawned the worker ends, too, so the handler checks
    that the worker was really orphaned (re-parented) before it exits.
    Everywhere, a daemon thread also polls ``os.getppid()`` every
    :data:`PARENT_POLL_S` seconds. Ctrl-C is left to the parent, which ends
    the pool: workers ignore SIGINT, so they print no KeyboardInterrupt of
    their own.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            signal.signal(signal.SIGUSR1, lambda signum, frame: _exit_if_orphaned(parent_pid))
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGUSR1), 0, 0, 0)
        except (OSError, AttributeError, ValueError):  # no libc prctl: the watcher thread alone does it
            pass
    _exit_if_orphaned(parent_pid)  # the parent may have died before prctl took effect
    _start_parent_watch(parent_pid)


class SerialBackend:
    """Run rollouts one after the other in the calling process."""

    name = "serial"

    def map_execute(self, task, jobs):
        """Execute ``task.execute(movement, query, seed=seed)`` for every job, in order."""
        return [_execute_job(task, *job) for job in _check_jobs(jobs)]

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ProcessPoolBackend:
    """Run rollouts in a local pool of worker processes (the default backend).

    Parameters
    ----------
    max_workers : int, optional
        Number of worker processes; ``os.cpu_count()`` by default.
    context : {'spawn', 'forkserver'}, default 'spawn'
        Start method of the workers.

    Notes
    -----
    The pool is created on first use and reused until :meth:`close` (or the
    end of a ``with`` block); spawning a Python process with numpy costs about
    a second, more than a cheap rollout.
    """

    name = "process"

    def __init__(self, max_workers: int | None = None, context: str = "spawn") -> None:
        if context not in ("spawn", "forkserver"):
            raise ValueError(f"context must be 'spawn' or 'forkserver' (never 'fork' with pybullet), got {context!r}")
        if max_workers is not None and (int(max_workers) != max_workers or max_workers < 1):
            raise ValueError(f"max_workers must be a positive integer, got {max_workers!r}")
        self.max_workers = int(max_workers) if max_workers is not None else (os.cpu_count() or 1)
        self.context = context
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.max_workers, mp_context=multiprocessing.get_context(self.context),
                initializer=_watch_parent, initargs=(os.getpid(),),
            )
        return self._pool

    def map_execute(self, task, jobs):
        """Execute the jobs in the pool; outcomes come back in job order."""
        checked = _check_jobs(jobs)
        if not checked:
            return []
        pool = self._executor()
        futures = [pool.submit(_execute_job, task, *job) for job in checked]
        return [f.result() for f in futures]

    def close(self, terminate: bool | None = None) -> None:
        """Shut the worker processes down.

        ``terminate=True`` kills rollouts still running instead of waiting for
        them; None (the default) does so when an exception, e.g. Ctrl-C's
        KeyboardInterrupt, is propagating through the caller, so an interrupted
        run ends at once rather than after its batch.
        """
        if self._pool is None:
            return
        if terminate is None:
            terminate = sys.exc_info()[0] is not None
        pool, self._pool = self._pool, None
        if terminate:
            # ProcessPoolExecutor has no public way to stop running work (before Python 3.14).
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(terminate=exc_type is not None)


#: How often Ray runs a rollout again when its worker process or node dies.
RAY_MAX_RETRIES = 3

# The Ray session that RayBackends started in this process (its key, see
# _session_key) and how many RayBackends use it: the last one to close shuts it
# down. A session the user started (ray.init before any RayBackend) is never
# recorded here, so no RayBackend shuts it down.
_RAY_STARTED = {"key": None, "users": 0}


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError(
            "the 'ray' backend needs the optional dependency ray; install it with "
            "`pip install 'kinpractice[ray]'` (or `pip install ray`), or use the 'process' or 'serial' backend"
        ) from None
    return ray


def _session_key(ray) -> tuple[str, str]:
    # The node id is new for every Ray instance started, the job id for every
    # driver connection to a cluster: together they tell one session from the
    # next even after a ray.shutdown() and ray.init() elsewhere.
    ctx = ray.get_runtime_context()
    return (ctx.get_node_id(), ctx.get_job_id())


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Raise ValueError unless something accepts TCP connections at ``HOST:PORT`` (or ``ray://HOST:PORT``).

    ``ray.init`` retries an address where nothing listens for minutes; a plain
    connection attempt tells the user at once. 'auto' and 'local' are Ray's
    own names and are left to it.
    """
    hostport = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        if address in ("auto", "local"):
            return
        raise ValueError(f"Ray address must be 'HOST:PORT', 'ray://HOST:PORT' or 'auto', got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise ValueError(
            f"no Ray cluster answers at {address!r} ({exc}); start one there with `ray start --head`, "
            "or check the address (RAY_ADDRESS)"
        ) from None


class RayBackend:
    """Run rollouts as Ray tasks (optional dependency: ``pip install 'kinpractice[ray]'``).

    Parameters
    ----------
    address : str, optional
        Address of a running Ray cluster (``'HOST:6379'``; ``'auto'`` for one
        started with ``ray start`` on this machine; ``'ray://HOST:10001'`` for
        Ray Client, which needs ``ray[client]``). None takes the
        ``RAY_ADDRESS`` environment variable when it is set, else starts a
        new local Ray instance.
    num_cpus : int, optional
        CPUs of a local instance started here (``os.cpu_count()`` when None):
        how many rollouts run at once. Not allowed with a cluster address,
        whose nodes declare their own CPUs.

    Notes
    -----
    The session is joined, or started (a few seconds), on the first
    non-empty :meth:`map_execute`, not at construction; see the module
    docstring for which sessions :meth:`close` shuts down.
    """

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        if num_cpus is not None and (isinstance(num_cpus, bool) or int(num_cpus) != num_cpus or num_cpus < 1):
            raise ValueError(f"num_cpus must be a positive integer, got {num_cpus!r}")
        if address is None:
            address = os.environ.get("RAY_ADDRESS") or None
        if address is not None and (not isinstance(address, str) or not address.strip()):
            raise ValueError(f"address must be a non-empty string such as 'HOST:6379', got {address!r}")
        if address is not None and num_cpus is not None:
            raise ValueError(
                f"num_cpus ({num_cpus}) applies only to a local Ray instance; the cluster at {address!r} "
                "has its own CPUs (leave num_cpus / --workers unset, or unset RAY_ADDRESS for a local run)"
            )
        self._ray = _import_ray()
        self.address = address
        self.num_cpus = int(num_cpus) if num_cpus is not None else None
        self._key: tuple[str, str] | None = None
        self._counted = False
        self._remote = None

    def _connect(self):
        ray = self._ray
        if self._remote is not None and ray.is_initialized() and _session_key(ray) == self._key:
            return self._remote
        self._release(shutdown=False)  # our session, if any, went away under us
        if not ray.is_initialized():
            quiet = {"log_to_driver": False, "ignore_reinit_error": True, "logging_level": logging.WARNING}
            if self.address is None:
                # 'local' starts a new instance even if a `ray start` cluster runs on this machine.
                ray.init(address="local", num_cpus=self.num_cpus or os.cpu_count() or 1,
                         include_dashboard=False, **quiet)
            else:
                _check_reachable(self.address)
                ray.init(address=self.address, **quiet)
            _RAY_STARTED.update(key=_session_key(ray), users=0)
        self._key = _session_key(ray)
        if self._key == _RAY_STARTED["key"]:
            _RAY_STARTED["users"] += 1
            self._counted = True
        # A rollout whose worker or node dies is run again elsewhere (rollouts are deterministic in
        # their job, so a retry gives the same outcome); an exception raised by the task is not retried.
        self._remote = ray.remote(max_retries=RAY_MAX_RETRIES, retry_exceptions=False)(_ray_execute_job)
        return self._remote

    def map_execute(self, task, jobs):
        """Execute the jobs as Ray tasks; outcomes come back in job order."""
        checked = _check_jobs(jobs)
        if not checked:
            return []
        remote = self._connect()
        task_ref = self._ray.put(task)
        refs = [remote.remote(task_ref, *job) for job in checked]
        errors = self._ray.exceptions
        try:
            outcomes = self._ray.get(refs)
        except errors.RayTaskError:  # the task raised: its own exception, not the cluster's
            raise
        except errors.RayError as exc:
            for ref in refs:  # what is still queued or running would only keep CPUs busy
                try:
                    self._ray.cancel(ref, force=True)
                except (errors.RayError, ValueError, TypeError):
                    pass
            message = " ".join(str(exc).split())[:200]
            raise BackendError(
                f"the Ray cluster lost rollouts of this batch even after {RAY_MAX_RETRIES} retries "
                f"({type(exc).__name__}: {message}); the batch was not stored: rerun the same command to resume"
            ) from None
        # deepcopy turns Ray's read-only zero-copy numpy arrays into ordinary
        # ones, so callers may modify outcomes as with the other backends.
        return [copy.deepcopy(out) for out in outcomes]

    def _release(self, shutdown: bool) -> None:
        if self._counted and _RAY_STARTED["key"] == self._key:
            _RAY_STARTED["users"] -= 1
            if _RAY_STARTED["users"] <= 0:
                if shutdown and self._ray.is_initialized() and _session_key(self._ray) == self._key:
                    self._ray.shutdown()
                _RAY_STARTED.update(key=None, users=0)
        self._counted = False
        self._key = None
        self._remote = None

    def close(self) -> None:
        """Leave the Ray session; shut it down if RayBackends started it and this is the last one using it."""
        self._release(shutdown=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_backend(name: str = "process", workers: int | None = None):
    """A backend by name: 'serial', 'process' (local pool of ``workers``) or 'ray'.

    For 'ray', ``workers`` is the CPU count of a local Ray instance; set
    ``RAY_ADDRESS`` in the environment to use a running cluster instead
    (then leave ``workers`` unset). See :class:`RayBackend`.
    """
    if name == "serial":
        return SerialBackend()
    if name == "process":
        return ProcessPoolBackend(max_workers=workers)
    if name == "ray":
        return RayBackend(num_cpus=workers)
    raise ValueError(f"unknown backend {name!r}; expected one of {', '.join(BACKENDS)}")
