"""Export to npz + JSON and import back; the ``kinpractice db`` commands."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest

from kinpractice.cli import main
from kinpractice.knowledge import KnowledgeBase, Movement, export_database, import_database

try:  # tests/ as a plain directory (pytest's default rootdir-relative import)...
    from test_knowledge_database import assert_same, full_movement
except ImportError:  # ...or as a package
    from tests.test_knowledge_database import assert_same, full_movement


@pytest.fixture
def filled(tmp_path):
    rng = np.random.default_rng(7)
    path = tmp_path / "k.db"
    with KnowledgeBase(path, create=True) as kb:
        for _ in range(3):
            kb.add(full_movement(rng))
        kb.add(Movement("pouring", [0.5, 0.25], rng.normal(size=147), source="demonstration", reward=0.75),
               state={"accepted": 4, "rng": {"bit_generator": "PCG64", "state": 2**127 + 1}})
        kb.add(Movement("throwing", [0.1, 0.2, 0.3], np.zeros(164), source="rollout"))
    return path


def test_export_import_round_trip_is_exact(filled, tmp_path):
    out = tmp_path / "export"
    index_path = export_database(filled, out)
    assert index_path == out / "movements.json"
    index = json.loads(index_path.read_text())
    assert index["format"] == "kinpractice-knowledge-export" and len(index["movements"]) == 5
    assert sorted(p.name for p in out.iterdir()) == ["movement_00000%d.npz" % i for i in range(1, 6)] + ["movements.json"]
    with np.load(out / "movement_000001.npz", allow_pickle=False) as npz:  # plain arrays, no pickle
        assert {"query", "parameters", "trajectory/q", "trajectory/stiffness"} <= set(npz.files)

    copy = tmp_path / "copy.db"
    assert import_database(out, copy) == [1, 2, 3, 4, 5]
    with KnowledgeBase(filled) as a, KnowledgeBase(copy) as b:
        for x, y in zip(a.movements(), b.movements(), strict=True):
            assert_same(y, x)
            assert y.id == x.id and y.created == x.created  # exact: floats as shortest-repr JSON
            assert y.same_as(x)
        assert b.state() == a.state() and b.get_state("rng")["state"] == 2**127 + 1


def test_import_is_one_transaction_and_ids_may_be_renumbered(filled, tmp_path):
    out = tmp_path / "export"
    export_database(filled, out)
    target = tmp_path / "target.db"
    with KnowledgeBase(target, create=True) as kb:
        kb.add(Movement("pouring", [0.9, 0.9], np.ones(147)), state={"accepted": 1})
    with pytest.raises(ValueError, match="movement id 1 is already in"):
        import_database(out, target)
    with KnowledgeBase(target) as kb:
        assert len(kb) == 1  # nothing of the failed import was stored
    assert import_database(out, target, keep_ids=False) == [2, 3, 4, 5, 6]
    with KnowledgeBase(target) as kb, KnowledgeBase(filled, readonly=True) as original:
        assert kb.count("pouring") == 5 and kb.get_state("accepted") == 1  # state of another run not merged
        assert kb.get(2).same_as(original.get(1), compare_id=False)


def test_export_refuses_to_overwrite_and_bad_exports_are_reported(filled, tmp_path):
    out = tmp_path / "export"
    export_database(filled, out)
    with pytest.raises(ValueError, match="is not empty; expected a new or empty directory"):
        export_database(filled, out)
    with pytest.raises(FileNotFoundError, match="has no movements.json"):
        import_database(tmp_path, tmp_path / "x.db")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        import_database(tmp_path / "nowhere", tmp_path / "x.db")

    index = json.loads((out / "movements.json").read_text())

    def import_with(changed: dict, name: str):
        broken = tmp_path / name
        broken.mkdir()
        for p in out.glob("*.npz"):
            (broken / p.name).write_bytes(p.read_bytes())
        (broken / "movements.json").write_text(json.dumps(changed))
        return import_database(broken, tmp_path / f"{name}.db")

    with pytest.raises(ValueError, match="format is 'something-else'"):
        import_with({**index, "format": "something-else"}, "fmt")
    with pytest.raises(ValueError, match="schema version 9"):
        import_with({**index, "schema_version": 9}, "ver")
    escape = json.loads(json.dumps(index))
    escape["movements"][0]["arrays"] = "../k.db"
    with pytest.raises(ValueError, match="expected a plain file name"):
        import_with(escape, "escape")
    lying = json.loads(json.dumps(index))
    lying["movements"][0]["trajectory"].append("force")
    with pytest.raises(ValueError, match="trajectory/force"):
        import_with(lying, "lying")
    bad_query = json.loads(json.dumps(index))
    bad_query["movements"][1]["source"] = "dream"
    with pytest.raises(ValueError, match="movement #1 .* is invalid: Movement.source must be one of"):
        import_with(bad_query, "badsource")
    assert not (tmp_path / "badsource.db").exists()  # the export is read in full before the target is opened
    (out / "movement_000002.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="movement_000002.npz is not a readable npz file"):
        import_database(out, tmp_path / "y.db")


# -- the command line -------------------------------------------------------------------------


def test_cli_info_export_import(filled, tmp_path, capsys):
    assert main(["db", "info", str(filled)]) == 0
    text = capsys.readouterr().out
    assert "schema version 1" in text
    assert "task pouring: 4 movements (1 demonstration, 3 practice)" in text
    assert "task throwing: 1 movements (1 rollout)" in text
    assert "state keys: accepted, rng" in text

    assert main(["db", "info", "--json", str(filled)]) == 0
    summary = json.loads(capsys.readouterr().out)
    pouring = summary["tasks"]["pouring"]
    assert summary["movements"] == 5 and pouring["by_source"] == {"demonstration": 1, "practice": 3}
    with KnowledgeBase(filled) as kb:
        q = kb.queries("pouring")
        r = np.array([m.reward for m in kb.movements("pouring")])
    assert pouring["query_min"] == q.min(axis=0).tolist() and pouring["query_max"] == q.max(axis=0).tolist()
    # mean of 4 float64 rewards: summation order may differ in the last bit
    assert pouring["rewards"]["mean"] == pytest.approx(r.mean(), rel=1e-15)
    assert pouring["rewards"]["count"] == 4 and pouring["n_parameters"] == [147]
    assert summary["tasks"]["throwing"]["rewards"] == {"count": 0}

    out = tmp_path / "export"
    assert main(["db", "export", str(filled), str(out)]) == 0
    assert "exported 5 movements" in capsys.readouterr().out
    copy = tmp_path / "copy.db"
    assert main(["db", "import", str(out), str(copy)]) == 0
    assert "imported 5 movements" in capsys.readouterr().out
    assert main(["db", "import", "--new-ids", str(out), str(copy)]) == 0
    capsys.readouterr()
    with KnowledgeBase(copy) as kb:
        assert len(kb) == 10


def test_cli_errors_are_one_line_with_exit_2(filled, tmp_path, capsys):
    foreign = tmp_path / "shop.db"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE customers (id INTEGER)")
    con.commit()
    con.close()
    noise = tmp_path / "noise.db"
    noise.write_bytes(np.random.default_rng(0).bytes(1000))
    out = tmp_path / "export"
    out.mkdir()
    (out / "movements.json").write_text("{}")
    cases = [
        (["db", "info", str(tmp_path / "missing.db")], "missing.db does not exist"),
        (["db", "info", str(foreign)], "SQLite database of another application"),
        (["db", "info", str(noise)], "not an SQLite file at all"),
        (["db", "export", str(filled), str(out)], "is not empty; expected a new or empty"),
        (["db", "import", str(out), str(tmp_path / "n.db")], "is not a knowledge export"),
        (["db", "import", str(tmp_path / "nowhere"), str(tmp_path / "n.db")], "does not exist"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("kinpractice db: error: ") and message in err, (argv, err)
        assert err.count("\n") == 1, err  # one line, no traceback
