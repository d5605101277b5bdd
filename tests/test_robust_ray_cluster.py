"""Losing a Ray node in the middle of a run: the run finishes on the other node, to the serial run's database.

A two-node cluster on this machine (``ray.cluster_utils.Cluster``: a head and a
worker node, one CPU each). During ``practice`` (structured search on the
synthetic ``reach3``) and ``throw collect`` (PoWER on the synthetic throw),
the worker node is killed right after a batch of rollouts was submitted, so
some of them are queued or running there. Ray runs them again on the head
node (``RAY_MAX_RETRIES``); rollouts are deterministic in their job, so the
database must equal the serial run's, bit for bit, with nothing lost or
twice. Only the ``created`` wall-clock time of a movement may differ.
"""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest

from kinpractice.experiments import get_experiment
from kinpractice.experiments.pipeline import record_demonstrations
from kinpractice.knowledge import KnowledgeBase
from kinpractice.learn import SerialBackend

pytestmark = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs ray")


class _KillingRay:
    """``ray`` itself, except that the ``at``-th ``ray.get`` first removes ``node`` from ``cluster``."""

    def __init__(self, ray, cluster, node, at: int):
        self._ray, self._cluster, self._node, self._at = ray, cluster, node, at
        self.gets = 0
        self.killed = False

    def __getattr__(self, name):
        return getattr(self._ray, name)

    def get(self, refs, *args, **kwargs):
        self.gets += 1
        if self.gets == self._at:
            self._cluster.remove_node(self._node, allow_graceful=False)
            self.killed = True
        return self._ray.get(refs, *args, **kwargs)


class _SlowOnNode:
    """``task``, but its rollouts on the node ``node_id`` first wait ``delay_s``: they are in flight when it dies."""

    def __init__(self, task, node_id: str, delay_s: float = 1.0):
        self.task, self.node_id, self.delay_s = task, node_id, delay_s
        self.name, self.query_space = task.name, getattr(task, "query_space", None)

    def execute(self, *args, **kwargs):
        import time

        import ray

        if ray.get_runtime_context().get_node_id() == self.node_id:
            time.sleep(self.delay_s)
        return self.task.execute(*args, **kwargs)

    def __getattr__(self, name):  # what else the experiment asks of the task
        if name == "task":
            raise AttributeError(name)
        return getattr(self.task, name)


@pytest.fixture(scope="module")
def cluster():
    import ray
    from ray.cluster_utils import Cluster

    if ray.is_initialized():
        ray.shutdown()
    # Fast failure detection: a dead node is noticed in about a second instead of tens of them.
    config = {"health_check_initial_delay_ms": 0, "health_check_period_ms": 500,
              "health_check_failure_threshold": 2}
    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "_system_config": config})
    ray.init(address=c.address, log_to_driver=False, logging_level="WARNING")
    # Workers cannot import this test module: its task wrapper travels by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield c
    ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    ray.shutdown()
    c.shutdown()


def _killing_backend(cluster, at: int):
    import ray

    from kinpractice.learn import RayBackend

    node = cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    backend = RayBackend()
    backend._ray = _KillingRay(ray, cluster, node, at)
    return backend, node.unique_id


def _rows(path) -> tuple[list, dict]:
    """Every stored field of every movement except the wall-clock ``created``, and the state."""
    with KnowledgeBase(path, readonly=True) as kb:
        rows = [(m.id, m.task, m.source, m.query.tobytes(), m.parameters.tobytes(), m.layout, m.reward,
                 m.measurements, m.seed, m.extra, {k: (a.dtype.str, a.shape, a.tobytes()) for k, a in m.trajectory.items()})
                for m in kb.movements()]
        return rows, kb.state()


def test_practice_survives_a_lost_node(tmp_path, cluster):
    from kinpractice.experiments.practice import practice

    exp = get_experiment("reach3")
    task = exp.make_task()
    demos = tmp_path / "demos.db"
    with KnowledgeBase(demos, create=True) as kb:
        record_demonstrations(exp, task, kb, seed=0)
    serial, lost = tmp_path / "serial.db", tmp_path / "lost.db"
    serial.write_bytes(demos.read_bytes())
    lost.write_bytes(demos.read_bytes())
    # The shortcut acceptance lets a 20-execution budget add movements, which is what this test needs to compare.
    cfg = exp.search_config(max_executions=20, acceptance="any-rollout")
    backend, node_id = _killing_backend(cluster, at=3)
    for path, run_backend, run_task in ((serial, SerialBackend(), task), (lost, backend, _SlowOnNode(task, node_id))):
        with KnowledgeBase(path) as kb:
            practice(exp, run_task, kb, 3, method="lwr", config=cfg, seed=4, backend=run_backend, progress=False)
    assert backend._ray.killed and backend._ray.gets > 3
    backend.close()
    a, b = _rows(serial), _rows(lost)
    assert len(a[0]) > 8 and a == b


def test_throw_collect_survives_a_lost_node(tmp_path, cluster):
    from kinpractice.experiments.latent_collect import CollectConfig, collect_rollouts
    from kinpractice.tasks.throwing.latent import synthetic_latent_setup
    from kinpractice.tasks.throwing.synthetic import SyntheticThrowingTask

    task = SyntheticThrowingTask()
    config = CollectConfig(seed=3, iterations_per_target=3, batch_targets=4)
    serial, lost = tmp_path / "serial.db", tmp_path / "lost.db"
    backend, node_id = _killing_backend(cluster, at=2)
    for path, run_backend, run_task in ((serial, SerialBackend(), task), (lost, backend, _SlowOnNode(task, node_id))):
        with KnowledgeBase(path, create=True) as kb:
            result = collect_rollouts(synthetic_latent_setup(run_task), kb, 12, config, backend=run_backend)
        assert result["done"] == 12
    assert backend._ray.killed and backend._ray.gets == 3
    backend.close()
    a, b = _rows(serial), _rows(lost)
    assert len(a[0]) == 13 and a == b  # the demonstration and 12 rollouts, none lost, none twice
    assert len({row[0] for row in b[0]}) == 13
    assert np.all([row[2] in ("demonstration", "rollout") for row in b[0]])


def test_rollouts_a_cluster_lost_for_good_are_one_line(monkeypatch, tmp_path, capsys):
    """Past its retries Ray raises a system error: a BackendError, and one line with exit 1 on the command line."""
    import ray

    from kinpractice.cli import main
    from kinpractice.commands import db as db_command
    from kinpractice.learn import RayBackend
    from kinpractice.learn.backends import BackendError

    class LostCluster:
        exceptions = ray.exceptions

        def put(self, value):
            return value

        def get(self, refs):
            raise ray.exceptions.NodeDiedError("node 1a2b died\nwhile running")

        def cancel(self, ref, force=False):
            pass

    backend = RayBackend()
    backend._ray = LostCluster()
    monkeypatch.setattr(backend, "_connect", lambda: type("Remote", (), {"remote": staticmethod(lambda *a: a)}))
    exp = get_experiment("reach3")
    task = exp.make_task()
    demo = exp.demonstrate(task, exp.demonstration_queries(task)[0], seed=0)
    from kinpractice.learn import dmp_from_movement

    with pytest.raises(BackendError, match="lost rollouts of this batch .* rerun the same command to resume"):
        backend.map_execute(task, [(dmp_from_movement(demo), demo.query, 0)])

    def lost(args):
        return backend.map_execute(task, [(dmp_from_movement(demo), demo.query, 0)])

    monkeypatch.setattr(db_command, "_info", lost)
    assert main(["db", "info", str(tmp_path / "x.db")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "NodeDiedError: node 1a2b died while running" in err, err
