"""The knowledge database: round trip of every field, validation, state, clear errors on foreign files."""

from __future__ import annotations

import io
import sqlite3
import time

import numpy as np
import pytest

from kinpractice.knowledge import (
    SCHEMA_VERSION,
    KnowledgeBase,
    KnowledgeBaseError,
    Movement,
)


def full_movement(rng: np.random.Generator, task: str = "pouring", m: int = 2, p: int = 147) -> Movement:
    """A movement with every field set, arrays of several shapes and dtypes, and awkward floats."""
    query = rng.uniform(size=m)
    query[0] = 0.1 + 0.2  # 0.30000000000000004: survives only if stored bit for bit
    parameters = rng.normal(size=p)
    parameters[:4] = [1 / 3, 5e-324, 1.7976931348623157e308, -0.0]
    return Movement(
        task=task,
        query=query,
        parameters=parameters,
        layout={"kind": "dmp", "n_basis": 20, "dof": 7, "alpha_z": 48.0, "y0": np.linspace(-1, 1, 7), "tau": 1 / 7},
        trajectory={
            "t": np.linspace(0.0, 1.3, 131),
            "q": rng.normal(size=(131, 7)),
            "tool_pose": rng.normal(size=(131, 7)).astype(np.float32),
            "contacts": rng.integers(0, 5, size=(131,)).astype(np.int16),
            "grasped": rng.random(131) > 0.5,
            "stiffness": np.array(3.25),  # 0-d
            "nothing": np.zeros((0, 3)),  # empty
            "nan_marks": np.array([np.nan, np.inf, -np.inf, 1.0]),  # raw recordings may hold NaN
        },
        source="practice",
        reward=1 / 3,
        measurements={"glass_l": 0.19999999999999998, "spill_l": 0.0, "scale_kg": None},
        seed=2**100 + 7,  # SeedSequence entropy is 128-bit: must not overflow SQLite's int64
        extra={"experiment": "expansion-1", "target": [0.4, -0.1], "nested": {"ok": True, "n": 3}},
    )


def assert_same(stored: Movement, original: Movement) -> None:
    assert stored.task == original.task
    for name in ("query", "parameters"):
        a, b = getattr(stored, name), getattr(original, name)
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert list(stored.trajectory) == list(original.trajectory)  # order kept
    for key, b in original.trajectory.items():
        a = stored.trajectory[key]
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), key
    assert stored.layout == original.layout
    assert stored.source == original.source
    assert stored.reward == original.reward
    assert stored.measurements == original.measurements
    assert stored.seed == original.seed
    assert stored.extra == original.extra


def test_round_trip_of_every_field(tmp_path):
    rng = np.random.default_rng(1)
    originals = [full_movement(rng) for _ in range(3)]
    minimal = Movement("throwing", [0.5, 1.0, 2.0], np.arange(164.0), source="rollout")
    before = time.time()
    path = tmp_path / "k.db"
    with KnowledgeBase(path, create=True) as kb:
        ids = [kb.add(m) for m in originals] + [kb.add(minimal)]
        assert kb.schema_version == SCHEMA_VERSION
    after = time.time()
    assert ids == [1, 2, 3, 4]
    with KnowledgeBase(path) as kb:  # reopened: nothing lives only in memory
        assert len(kb) == 4
        for i, original in zip(ids, originals):
            stored = kb.get(i)
            assert stored.id == i
            assert before <= stored.created <= after
            assert_same(stored, original)
            assert stored.same_as(kb.movements()[i - 1])
        stored = kb.get(4)
        assert_same(stored, minimal)
        assert stored.reward is None and stored.seed is None and stored.trajectory == {}
        # layout arrays come back as JSON lists (documented), with the same numbers exactly
        assert stored.layout == {} and kb.get(1).layout["y0"] == np.linspace(-1, 1, 7).tolist()
        assert kb.tasks() == ["pouring", "throwing"]
        assert kb.ids(task="pouring") == [1, 2, 3]
        assert kb.count(source="rollout") == 1 and kb.count("pouring", "practice") == 3
        assert 2 in kb and 99 not in kb
        Q, W = kb.queries("pouring"), kb.parameters("pouring")
        assert Q.shape == (3, 2) and W.shape == (3, 147)
        np.testing.assert_array_equal(Q, np.stack([m.query for m in originals]))  # exact: float64 blobs
        np.testing.assert_array_equal(W, np.stack([m.parameters for m in originals]))
        light = kb.movements("pouring", with_trajectory=False)
        assert [m.trajectory for m in light] == [{}, {}, {}]
        with pytest.raises(KeyError, match="no movement with id 99"):
            kb.get(99)


def test_same_as_is_bitwise():
    a = full_movement(np.random.default_rng(2))
    b = full_movement(np.random.default_rng(2))
    assert a.same_as(b)
    b.parameters[3] = 0.0  # was -0.0: equal under ==, different bits
    assert not a.same_as(b)
    b = full_movement(np.random.default_rng(2))
    b.trajectory["tool_pose"] = b.trajectory["tool_pose"].astype(np.float64)  # same values, other dtype
    assert not a.same_as(b)
    b = full_movement(np.random.default_rng(2))
    b.trajectory = dict(reversed(list(b.trajectory.items())))  # same arrays, other order
    assert not a.same_as(b)


def test_movement_from_an_outcome(tmp_path):
    from kinpractice.tasks.base import Outcome

    outcome = Outcome(reward=0.0, measurements={"glass_l": 0.05, "spill_l": 0.1},
                      trajectory={"t": np.linspace(0, 1, 5), "q": np.zeros((5, 7))}, failure="bottle dropped")
    m = Movement.from_outcome("pouring", [0.4, 0.6], np.ones(147), {"kind": "dmp"}, outcome, seed=9,
                              extra={"run": 3})
    with KnowledgeBase(tmp_path / "k.db", create=True) as kb:
        stored = kb.get(kb.add(m))
    assert stored.source == "rollout" and stored.reward == 0.0 and stored.seed == 9
    assert stored.measurements == {"glass_l": 0.05, "spill_l": 0.1}
    assert stored.extra == {"run": 3, "failure": "bottle dropped"}
    np.testing.assert_array_equal(stored.trajectory["t"], np.linspace(0, 1, 5))  # exact: raw float64 bytes


def test_training_set_and_snapshot_stay_consistent_with_a_concurrent_writer(tmp_path):
    path = tmp_path / "k.db"
    rng = np.random.default_rng(4)
    with KnowledgeBase(path, create=True) as writer, KnowledgeBase(path, readonly=True) as reader:
        for _ in range(3):
            writer.add(Movement("pouring", rng.uniform(size=2), rng.normal(size=10), source="demonstration"))
        writer.add(Movement("pouring", rng.uniform(size=2), rng.normal(size=10), source="practice"))
        ids, Q, W = reader.training_set("pouring")
        assert ids.tolist() == [1, 2, 3, 4] and Q.shape == (4, 2) and W.shape == (4, 10)
        for i, q, w in zip(ids, Q, W):
            stored = reader.get(int(i))
            assert stored.query.tobytes() == q.tobytes() and stored.parameters.tobytes() == w.tobytes()
        ids, Q, W = reader.training_set("pouring", source="demonstration")
        assert ids.tolist() == [1, 2, 3]
        with reader.snapshot():
            before = reader.queries("pouring")
            writer.add(Movement("pouring", [0.5, 0.5], np.zeros(10)))
            assert len(reader) == 4  # the snapshot does not see the new commit...
            np.testing.assert_array_equal(reader.queries("pouring"), before)
            with pytest.raises(ValueError, match="inside snapshot"):
                reader.readonly = False  # even a writable handle may not write inside a snapshot
                reader.add(Movement("pouring", [0.5, 0.5], np.zeros(10)))
        reader.readonly = True
        assert len(reader) == 5  # ...and sees it right after


def test_created_is_kept_when_given_and_id_is_assigned(tmp_path):
    m = Movement("pouring", [0.1], [1.0, 2.0], created=1234567890.125, id=77)
    with KnowledgeBase(tmp_path / "k.db", create=True) as kb:
        new_id = kb.add(m)
        assert new_id == 1  # the database assigns ids; a copied movement's old id is ignored
        assert kb.get(new_id).created == 1234567890.125


def test_state_is_committed_with_the_movement(tmp_path):
    path = tmp_path / "k.db"
    with KnowledgeBase(path, create=True) as kb:
        assert kb.get_state("accepted", 0) == 0
        kb.add(Movement("pouring", [0.1], [1.0]), state={"accepted": 1, "best": {"q": [0.1], "R": 0.5}})
        kb.set_state("phase", "expansion")
        kb.update_state({"accepted": 2, "rng_state": [1, 2, 3]})
    with KnowledgeBase(path) as kb:
        assert kb.state() == {"accepted": 2, "best": {"q": [0.1], "R": 0.5}, "phase": "expansion", "rng_state": [1, 2, 3]}
        with pytest.raises(ValueError, match="finite"):
            kb.set_state("bad", float("nan"))
        with pytest.raises(ValueError, match="JSON"):
            kb.set_state("bad", object())
        assert "bad" not in kb.state()


def test_add_many_is_all_or_nothing(tmp_path):
    with KnowledgeBase(tmp_path / "k.db", create=True) as kb:
        kb.add(Movement("pouring", [0.1, 0.2], [1.0]))

        def batch():
            yield Movement("pouring", [0.3, 0.4], [2.0])
            yield Movement("pouring", [0.5, 0.6], [3.0])
            yield Movement("pouring", [0.5, 0.6, 0.7], [4.0])  # wrong query dimension

        with pytest.raises(ValueError, match="has 3 values.*have 2"):
            kb.add_many(batch(), state={"accepted": 3})
        assert len(kb) == 1 and kb.get_state("accepted") is None
        ids = kb.add_many([Movement("pouring", [0.3, 0.4], [2.0]), Movement("pouring", [0.5, 0.6], [3.0])],
                          state={"accepted": 3})
        assert ids == [2, 3]  # the rolled-back batch left no trace, not even in the id sequence
        assert len(kb) == 3 and kb.get_state("accepted") == 3


def test_validation_on_add(tmp_path):
    with pytest.raises(ValueError, match=r"query .* must be finite.*entries \[1\]"):
        Movement("pouring", [0.1, np.nan], [1.0])
    with pytest.raises(ValueError, match="parameters .* must be finite"):
        Movement("pouring", [0.1], [1.0, np.inf])
    with pytest.raises(ValueError, match="non-empty 1-D"):
        Movement("pouring", np.zeros((2, 2)), [1.0])
    with pytest.raises(ValueError, match="source must be one of demonstration, practice, rollout"):
        Movement("pouring", [0.1], [1.0], source="dream")
    with pytest.raises(ValueError, match="layout.*key 1 of type int"):
        Movement("pouring", [0.1], [1.0], layout={1: "x"})
    with pytest.raises(ValueError, match=r"layout\['f'\] holds a builtin_function"):
        Movement("pouring", [0.1], [1.0], layout={"f": print})
    with pytest.raises(ValueError, match="measurement 'glass_l' is nan"):
        Movement("pouring", [0.1], [1.0], measurements={"glass_l": float("nan")})
    with pytest.raises(ValueError, match="trajectory array 'names' has dtype object"):
        Movement("pouring", [0.1], [1.0], trajectory={"names": np.array([{}, None], dtype=object)})
    with pytest.raises(ValueError, match="reward must be finite"):
        Movement("pouring", [0.1], [1.0], reward=float("inf"))
    with KnowledgeBase(tmp_path / "k.db", create=True) as kb:
        kb.add(Movement("pouring", [0.1, 0.2], np.zeros(5)))
        m = Movement("pouring", [0.1, 0.2], np.zeros(5))
        m.query = np.array([0.1, np.nan])  # mutated after construction: add checks again
        with pytest.raises(ValueError, match="must be finite"):
            kb.add(m)
        with pytest.raises(ValueError, match="has 3 values, but the 'pouring' movements already in .* have 2"):
            kb.add(Movement("pouring", [0.1, 0.2, 0.3], np.zeros(5)))
        kb.add(Movement("throwing", [0.1, 0.2, 0.3], np.zeros(164)))  # another task, its own dimension
        kb.add(Movement("pouring", [0.3, 0.4], np.zeros(6)))
        with pytest.raises(ValueError, match="parameters vectors of different lengths.*5 values: ids \\[1\\]"):
            kb.parameters("pouring")
        with pytest.raises(ValueError, match="no movements of task 'sweeping'.*tasks present: pouring, throwing"):
            kb.queries("sweeping")
        with pytest.raises(ValueError, match="source must be one of"):
            kb.count(source="demo")
    with KnowledgeBase(tmp_path / "k.db", readonly=True) as kb:
        with pytest.raises(ValueError, match="opened read-only"):
            kb.add(Movement("pouring", [0.1, 0.2], np.zeros(5)))
        assert len(kb) == 3


def test_a_second_connection_sees_each_commit(tmp_path):
    path = tmp_path / "k.db"
    with KnowledgeBase(path, create=True) as writer, KnowledgeBase(path, readonly=True) as reader:
        for n in range(1, 4):
            writer.add(Movement("pouring", [0.1 * n], [float(n)]), state={"n": n})
            assert len(reader) == n and reader.get_state("n") == n


def test_a_held_write_lock_gives_a_clear_error_after_the_timeout(tmp_path):
    path = tmp_path / "k.db"
    KnowledgeBase(path, create=True).close()
    other = sqlite3.connect(path, isolation_level=None)
    other.execute("BEGIN IMMEDIATE")  # another process in the middle of its own add
    try:
        with KnowledgeBase(path, timeout=0.2) as kb:
            start = time.monotonic()
            with pytest.raises(KnowledgeBaseError, match="cannot write to .*another process may hold its write lock"):
                kb.add(Movement("pouring", [0.1], [1.0]))
            # it waited before giving up: SQLite's busy handler sleeps exactly the 0.2 s timeout in steps;
            # 0.15 leaves room for clock granularity, not for skipping the wait
            assert time.monotonic() - start >= 0.15
            other.execute("ROLLBACK")
            assert kb.add(Movement("pouring", [0.1], [1.0])) == 1
    finally:
        other.close()


# -- foreign, corrupt and missing files -------------------------------------------------------


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.db does not exist"):
        KnowledgeBase(tmp_path / "nope.db")
    with pytest.raises(KnowledgeBaseError, match="is a directory"):
        KnowledgeBase(tmp_path)


def test_random_bytes_text_npz_and_empty_files(tmp_path):
    rng = np.random.default_rng(0)
    noise = tmp_path / "noise.db"
    noise.write_bytes(rng.bytes(8192))
    with pytest.raises(KnowledgeBaseError, match="not an SQLite file at all.*binary file"):
        KnowledgeBase(noise)
    text = tmp_path / "notes.db"
    text.write_text("query,reward\n0.1,0.5\n")
    with pytest.raises(KnowledgeBaseError, match="not an SQLite file at all.*text file"):
        KnowledgeBase(text)
    npz = tmp_path / "arrays.npz"
    np.savez(npz, a=np.zeros(3))
    with pytest.raises(KnowledgeBaseError, match="zip/npz archive"):
        KnowledgeBase(npz)
    empty = tmp_path / "empty.db"
    empty.write_bytes(b"")
    with pytest.raises(KnowledgeBaseError, match="empty file"):
        KnowledgeBase(empty)
    with KnowledgeBase(empty, create=True) as kb:  # an empty file may become a database on request
        assert len(kb) == 0


def _filled(path, n=30):
    rng = np.random.default_rng(3)
    with KnowledgeBase(path, create=True) as kb:
        for _ in range(n):
            kb.add(Movement("pouring", rng.uniform(size=2), rng.normal(size=147),
                            trajectory={"q": rng.normal(size=(300, 7))}))
    assert not path.with_name(path.name + "-wal").exists()  # closing merged the log into the file
    return path


def test_truncated_database(tmp_path):
    path = _filled(tmp_path / "k.db")
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.truncate(size // 2)
    for verify in (True, False):
        with pytest.raises(KnowledgeBaseError, match=r"damaged or unreadable SQLite file .*truncated: the file is"):
            KnowledgeBase(path, verify=verify)
    with open(path, "r+b") as fh:
        fh.truncate(60)
    with pytest.raises(KnowledgeBaseError, match="truncated: 60 bytes, shorter than the 100-byte SQLite header"):
        KnowledgeBase(path)


def test_overwritten_pages_are_found(tmp_path):
    original = _filled(tmp_path / "k.db")
    data = original.read_bytes()
    pages = len(data) // 4096
    damaged = tmp_path / "damaged.db"
    noise = np.random.default_rng(5).bytes(4096)
    middle = pages // 2
    damaged.write_bytes(data[: middle * 4096] + noise + data[(middle + 1) * 4096 :])
    with pytest.raises(KnowledgeBaseError, match="damaged or unreadable SQLite file"):
        KnowledgeBase(damaged)  # found by the quick_check on opening, before any read
    # Every kind of page (b-tree interior/leaf, overflow chains of array blobs): noise over any one
    # of them is reported as a KnowledgeBaseError by opening or by reading, never a wrong array.
    for page in range(1, pages, 7):
        damaged.write_bytes(data[: page * 4096] + noise + data[(page + 1) * 4096 :])
        with pytest.raises(KnowledgeBaseError):
            with KnowledgeBase(damaged) as kb:
                kb.movements()


def test_foreign_sqlite_and_wrong_schema(tmp_path):
    foreign = tmp_path / "shop.db"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE customers (id INTEGER, name TEXT)")
    con.commit()
    con.close()
    with pytest.raises(KnowledgeBaseError, match=r"SQLite database of another application.*its tables: customers"):
        KnowledgeBase(foreign)

    other_meta = tmp_path / "other.db"
    con = sqlite3.connect(other_meta)
    con.execute("CREATE TABLE meta (key TEXT, value TEXT)")
    con.execute("INSERT INTO meta VALUES ('format', 'mlflow')")
    con.commit()
    con.close()
    with pytest.raises(KnowledgeBaseError, match="format='mlflow', expected 'kinpractice-knowledge'"):
        KnowledgeBase(other_meta)

    for version, message in (("2", "schema version 2, written by a newer kinpractice"),
                             ("two", "unreadable schema_version 'two'"),
                             ("0", "schema version 0; expected 1")):
        path = tmp_path / f"v{version}.db"
        KnowledgeBase(path, create=True).close()
        con = sqlite3.connect(path)
        con.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (version,))
        con.commit()
        con.close()
        with pytest.raises(KnowledgeBaseError, match=message):
            KnowledgeBase(path)

    no_column = tmp_path / "nocol.db"
    KnowledgeBase(no_column, create=True).close()
    con = sqlite3.connect(no_column)
    con.execute("ALTER TABLE movements DROP COLUMN layout")
    con.commit()
    con.close()
    with pytest.raises(KnowledgeBaseError, match="table 'movements' lacks the columns layout"):
        KnowledgeBase(no_column)


def test_damaged_or_pickled_array_blob(tmp_path):
    path = tmp_path / "k.db"
    with KnowledgeBase(path, create=True) as kb:
        kb.add(Movement("pouring", [0.1], [1.0], trajectory={"q": np.zeros(3)}))
        kb.add(Movement("pouring", [0.2], [2.0]))
    pickled = io.BytesIO()
    np.save(pickled, np.array([{"evil": 1}], dtype=object), allow_pickle=True)
    con = sqlite3.connect(path)
    con.execute("UPDATE trajectories SET array = ? WHERE movement_id = 1", (pickled.getvalue(),))
    con.execute("UPDATE movements SET query = ? WHERE id = 2", (b"garbage",))
    con.commit()
    con.close()
    with KnowledgeBase(path) as kb:
        with pytest.raises(KnowledgeBaseError, match=r"movement 1 in .*: trajectory array 'q' is not a valid \.npy array.*allow_pickle"):
            kb.get(1)
        with pytest.raises(KnowledgeBaseError, match=r"movement 2 in .*: column query is not a valid \.npy array"):
            kb.get(2)
