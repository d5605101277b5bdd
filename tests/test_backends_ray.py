"""The Ray rollout backend against the serial and process-pool backends, on the synthetic task ``reach3``.

``reach3`` (kinpractice.experiments.synthetic) is pure numpy, so a rollout costs milliseconds and the
tests measure the backends, not the task. Its reward carries sensor noise drawn from the rollout seed,
so a backend that lost or reordered the per-job seeds would give different numbers.

The tests that need Ray are defined only when ray is importable (``pip install 'kinpractice[ray]'``);
the checks of the error messages run always. The first Ray tests share one local Ray session (started
by the module fixture, 2 CPUs); the last two end it, to check the sessions a backend starts and the
error for an address where no cluster listens.
"""

import importlib.util
import logging
import socket
import sys

import numpy as np
import pytest

from kinpractice.experiments import get_experiment
from kinpractice.generalize import LWRGeneralizer
from kinpractice.learn import (
    ProcessPoolBackend,
    RayBackend,
    SerialBackend,
    dmp_from_movement,
    make_backend,
    rollout_seed,
    structured_search,
)

EXP = get_experiment("reach3")
TASK = EXP.make_task()
HAVE_RAY = importlib.util.find_spec("ray") is not None


@pytest.fixture(scope="module")
def setup():
    """LWR over the 8 corner demonstrations, and 12 jobs (the corners and 4 in-between queries)."""
    corners = EXP.demonstration_queries(TASK)
    demos = [EXP.demonstrate(TASK, q, seed=i) for i, q in enumerate(corners)]
    gen = LWRGeneralizer().fit(corners, [dmp_from_movement(mv) for mv in demos])
    queries = np.vstack([corners, EXP.test_queries(TASK, corners, quick=True)])
    jobs = [(gen.predict(q), q, rollout_seed(7, 1, i)) for i, q in enumerate(queries)]
    return gen, jobs


def assert_same_outcomes(got, expected):
    """Bit-identical outcomes: same job, same seed, same floating-point operations."""
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        assert a.reward == b.reward and a.failure == b.failure
        assert a.measurements == b.measurements
        assert a.trajectory.keys() == b.trajectory.keys()
        for key in a.trajectory:
            np.testing.assert_array_equal(a.trajectory[key], b.trajectory[key])


def test_missing_ray_is_one_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    with pytest.raises(ValueError, match=r"pip install 'kinpractice\[ray\]'"):
        RayBackend()
    with pytest.raises(ValueError, match="'process' or 'serial' backend"):
        make_backend("ray", workers=2)


def test_ray_arguments_are_checked_before_ray_is_needed(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # a bad argument must be reported first, ray or not
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="num_cpus must be a positive integer"):
            RayBackend(num_cpus=bad)
    with pytest.raises(ValueError, match="non-empty string"):
        RayBackend(address=" ")
    with pytest.raises(ValueError, match="applies only to a local Ray instance"):
        RayBackend(address="127.0.0.1:6379", num_cpus=2)
    # A cluster named by the environment, as `RAY_ADDRESS=... kinpractice ... --workers 2` would.
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:6379")
    with pytest.raises(ValueError, match="unset RAY_ADDRESS"):
        make_backend("ray", workers=2)


if HAVE_RAY:
    import ray

    @pytest.fixture(scope="module")
    def ray_session():
        """One local Ray session for the module, started as a user would (so no backend owns it)."""
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
                 ignore_reinit_error=True, logging_level=logging.WARNING)
        yield ray
        ray.shutdown()

    def test_outcomes_are_identical_to_serial_in_job_order(ray_session, setup):
        gen, jobs = setup
        serial = SerialBackend().map_execute(TASK, jobs)
        # Every job has its own reward, so outcomes returned out of order would not match.
        assert len({o.reward for o in serial}) == len(jobs)
        with ProcessPoolBackend(max_workers=2) as pool:
            pooled = pool.map_execute(TASK, jobs)
        with RayBackend() as rb:
            assert rb.map_execute(TASK, []) == []
            first = rb.map_execute(TASK, jobs)
            reversed_ = rb.map_execute(TASK, jobs[::-1])
            # A task error inside a Ray worker reaches the caller as the task's own ValueError.
            with pytest.raises(ValueError, match="query outside the task's query space"):
                rb.map_execute(TASK, [(jobs[0][0], [2.0, 0.2, 0.0], 1)])
        assert_same_outcomes(pooled, serial)
        assert_same_outcomes(first, serial)
        assert_same_outcomes(reversed_, serial[::-1])
        # Outcomes are ordinary arrays, not read-only views of Ray's shared memory.
        assert all(o.trajectory["q"].flags.writeable for o in first)
        # The session was the user's: closing the backend leaves it running.
        assert ray.is_initialized()

    def test_structured_search_is_identical_on_every_backend(ray_session, setup):
        gen, _ = setup
        query = EXP.test_queries(TASK, EXP.demonstration_queries(TASK), quick=True)[1]
        # A threshold above what 16 executions reach, so the search runs to its budget: 4 epochs of
        # K = 3 rollouts plus evaluations, every one of which must match.
        cfg = EXP.search_config(threshold=0.99, max_executions=16, n_rollouts=3)
        results = {"serial": structured_search(TASK, gen, query, config=cfg, seed=5, backend=SerialBackend())}
        with ProcessPoolBackend(max_workers=2) as pool:
            results["process"] = structured_search(TASK, gen, query, config=cfg, seed=5, backend=pool)
        with RayBackend() as rb:
            results["ray"] = structured_search(TASK, gen, query, config=cfg, seed=5, backend=rb)
        ref = results["serial"]
        assert ref.executions == 16 and ref.epochs >= 3 and not ref.accepted
        for name in ("process", "ray"):
            res = results[name]
            assert res.rewards == ref.rewards, name
            assert res.evaluation_rewards == ref.evaluation_rewards, name
            assert (res.executions, res.epochs, res.accepted, res.rollout_seed) == (
                ref.executions, ref.epochs, ref.accepted, ref.rollout_seed), name
            np.testing.assert_array_equal(res.movement.to_vector(), ref.movement.to_vector(), err_msg=name)
            np.testing.assert_array_equal(res.query_found, ref.query_found, err_msg=name)

    def test_a_session_started_by_backends_ends_with_the_last_close(ray_session, setup):
        # Runs after the tests using the module's session and ends it, so that the backends start their own.
        _, jobs = setup
        ray.shutdown()
        serial = SerialBackend().map_execute(TASK, jobs[:3])
        a, b = RayBackend(num_cpus=1), make_backend("ray")
        assert not ray.is_initialized()  # constructing a backend starts nothing
        assert_same_outcomes(a.map_execute(TASK, jobs[:3]), serial)
        assert ray.cluster_resources()["CPU"] == 1.0  # the local instance got num_cpus
        assert_same_outcomes(b.map_execute(TASK, jobs[:3]), serial)  # b joins a's session
        b.close()
        assert ray.is_initialized()  # a still uses it
        assert_same_outcomes(a.map_execute(TASK, jobs[:3]), serial)
        a.close()
        assert not ray.is_initialized()
        a.close()  # closing twice is harmless

    def test_an_address_where_no_cluster_listens_is_one_clear_error(setup, monkeypatch):
        # Runs after the tests using the module's session and ends it: with a session open, a backend
        # uses that session whatever its address, so the address is only checked with none open.
        _, jobs = setup
        ray.shutdown()
        monkeypatch.delenv("RAY_ADDRESS", raising=False)
        with socket.socket() as s:  # a loopback port that was free a moment ago: nothing listens there
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        with pytest.raises(ValueError, match=f"no Ray cluster answers at '127.0.0.1:{port}'"):
            RayBackend(address=f"127.0.0.1:{port}").map_execute(TASK, jobs[:1])
        with pytest.raises(ValueError, match="must be 'HOST:PORT'"):
            RayBackend(address="my-cluster").map_execute(TASK, jobs[:1])
