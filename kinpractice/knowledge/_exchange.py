"""Export a knowledge database to npz + JSON files and import it back (no pickle anywhere).

Layout of an export directory::

    movements.json          format, schema version, meta, state, and per movement
                            every scalar/JSON field plus the name of its npz file
    movement_000001.npz     "query", "parameters" and "trajectory/<name>" arrays

``movements.json`` is written last (to a temporary name, then renamed), so a
directory that has it holds a complete export. Reading uses
``np.load(allow_pickle=False)`` and ``json``; nothing in an export can run
code. A round trip reproduces every field exactly (float64 bit for bit:
arrays travel as ``.npy``, scalars as JSON with Python's shortest
round-trip float repr).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from kinpractice.knowledge._database import SCHEMA_VERSION, KnowledgeBase
from kinpractice.knowledge._movement import Movement
from kinpractice.userjson import one_line, read_json_file

EXPORT_FORMAT = "kinpractice-knowledge-export"
INDEX_NAME = "movements.json"
_TRAJECTORY_PREFIX = "trajectory/"


def _open(db: KnowledgeBase | str | os.PathLike, **kwargs: Any) -> tuple[KnowledgeBase, bool]:
    if isinstance(db, KnowledgeBase):
        return db, False
    return KnowledgeBase(db, **kwargs), True


def _write_arrays(kb: KnowledgeBase, directory: Path) -> dict:
    """Write one npz per movement; return the index that describes them."""
    entries = []
    for movement_id in kb.ids():
        movement = kb.get(movement_id)
        arrays_name = f"movement_{movement_id:06d}.npz"
        arrays = {"query": movement.query, "parameters": movement.parameters}
        arrays.update({_TRAJECTORY_PREFIX + name: a for name, a in movement.trajectory.items()})
        # np.savez names members "<key>.npy"; these keys never clash with its own arguments.
        np.savez(directory / arrays_name, **arrays)
        entries.append(
            {
                "id": movement.id,
                "task": movement.task,
                "source": movement.source,
                "layout": movement.layout,
                "reward": movement.reward,
                "measurements": movement.measurements,
                "seed": movement.seed,
                "extra": movement.extra,
                "created": movement.created,
                "trajectory": list(movement.trajectory),
                "arrays": arrays_name,
            }
        )
    return {
        "format": EXPORT_FORMAT,
        "schema_version": SCHEMA_VERSION,
        "exported": time.time(),
        "exported_from": str(kb.path),
        "meta": kb.meta,
        "state": kb.state(),
        "movements": entries,
    }


def export_database(db: KnowledgeBase | str | os.PathLike, directory: str | os.PathLike) -> Path:
    """Write every movement and the state of ``db`` to ``directory``, a new or empty directory.

    A missing ``directory`` is created (its parent must exist). Everything is
    written to a temporary directory first and moved into place at the end,
    ``movements.json`` last, so a failed export leaves nothing behind and a
    directory holding ``movements.json`` holds a complete export. Returns the
    path of ``movements.json``.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ValueError(f"export target {directory} exists and is not a directory")
    if directory.is_dir() and any(directory.iterdir()):
        raise ValueError(f"export target {directory} is not empty; expected a new or empty directory")
    if not directory.exists() and not directory.parent.is_dir():
        raise FileNotFoundError(f"cannot create export directory {directory}: {directory.parent} does not exist")
    kb, owned = _open(db, readonly=True)
    staging = Path(tempfile.mkdtemp(prefix=".export-", dir=directory if directory.is_dir() else directory.parent))
    try:
        with kb.snapshot():  # a consistent copy even while another process appends
            index = _write_arrays(kb, staging)
        tmp = staging / INDEX_NAME
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(index, fh, indent=1, allow_nan=False, ensure_ascii=False)
            fh.flush()
            os.fsync(fh.fileno())
        if directory.is_dir():
            for entry in index["movements"]:
                os.replace(staging / entry["arrays"], directory / entry["arrays"])
            os.replace(tmp, directory / INDEX_NAME)
            staging.rmdir()
        else:
            os.rename(staging, directory)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    finally:
        if owned:
            kb.close()
    return directory / INDEX_NAME


def _read_index(directory: Path) -> dict:
    index_path = directory / INDEX_NAME
    if not directory.is_dir():
        raise FileNotFoundError(f"knowledge export directory {directory} does not exist")
    if not index_path.is_file():
        raise FileNotFoundError(
            f"{directory} is not a knowledge export: it has no {INDEX_NAME} (an interrupted export never writes it)"
        )
    index = read_json_file(index_path, "knowledge export index")
    if not isinstance(index, dict) or index.get("format") != EXPORT_FORMAT:
        found = index.get("format") if isinstance(index, dict) else type(index).__name__
        raise ValueError(
            f"{index_path} is not a knowledge export: format is {one_line(repr(found), 80)}, expected {EXPORT_FORMAT!r}"
        )
    version = index.get("schema_version")
    if not _is_int(version) or version > SCHEMA_VERSION or version < 1:
        raise ValueError(
            f"{index_path} has schema version {one_line(repr(version), 80)}; this kinpractice reads version "
            f"{SCHEMA_VERSION}"
        )
    if not isinstance(index.get("movements"), list):
        raise ValueError(f"{index_path}: field 'movements' must be a list of movement objects")
    if not isinstance(index.get("state", {}), dict):
        raise ValueError(f"{index_path}: field 'state' must be an object of progress entries")
    return index


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_entry_fields(entry: dict, what: str) -> None:
    """Types of the scalar fields of one movements.json entry (Movement checks the rest)."""
    if not _is_int(entry["id"]) or entry["id"] < 1:
        raise ValueError(f"{what}: field 'id' is {one_line(repr(entry['id']), 80)}; expected a positive integer")
    names = entry["trajectory"]
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
        raise ValueError(
            f"{what}: field 'trajectory' is {one_line(json.dumps(names), 80)}; expected a list of array names (text)"
        )
    if len(set(names)) != len(names):
        raise ValueError(f"{what}: field 'trajectory' names an array twice: {one_line(json.dumps(names), 80)}")
    for field in ("task", "source"):
        if not isinstance(entry[field], str):
            raise ValueError(f"{what}: field {field!r} is {one_line(json.dumps(entry[field]), 80)}; expected text")
    for field in ("reward", "created"):
        value = entry[field]
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ValueError(f"{what}: field {field!r} is {one_line(json.dumps(value), 80)}; expected a number or null")
    if entry["created"] is None:
        raise ValueError(f"{what}: field 'created' is null; expected a unix time in seconds")
    if entry["seed"] is not None and not _is_int(entry["seed"]):
        raise ValueError(f"{what}: field 'seed' is {one_line(json.dumps(entry['seed']), 80)}; expected an integer or null")
    for field in ("layout", "measurements", "extra"):
        if not isinstance(entry[field], dict):
            raise ValueError(f"{what}: field {field!r} is {one_line(json.dumps(entry[field]), 80)}; expected an object")


def _load_movement(directory: Path, entry: Any, position: int) -> Movement:
    what = f"movement #{position} of {directory / INDEX_NAME}"
    if not isinstance(entry, dict):
        raise ValueError(f"{what} is a {type(entry).__name__}, expected an object")
    required = {"id", "task", "source", "layout", "reward", "measurements", "seed", "extra", "created",
                "trajectory", "arrays"}
    missing = required - set(entry)
    if missing:
        raise ValueError(f"{what} lacks the fields {', '.join(sorted(missing))}")
    arrays_name = entry["arrays"]
    if not isinstance(arrays_name, str) or Path(arrays_name).name != arrays_name or arrays_name in ("", ".", ".."):
        raise ValueError(
            f"{what}: field 'arrays' is {one_line(repr(arrays_name), 80)}; expected a plain file name in the directory"
        )
    _check_entry_fields(entry, what)
    arrays_path = directory / arrays_name
    if not arrays_path.is_file():
        raise FileNotFoundError(f"{what} needs {arrays_path}, which does not exist")
    try:
        with np.load(arrays_path, allow_pickle=False) as npz:
            if not isinstance(npz, np.lib.npyio.NpzFile):
                raise ValueError("it is a single .npy array, not an npz archive")
            arrays = {key: npz[key] for key in npz.files}
    except (ValueError, OSError, EOFError, MemoryError, zipfile.BadZipFile, KeyError) as exc:
        raise ValueError(f"{arrays_path} is not a readable npz file of numeric arrays: {one_line(exc)}") from None
    names = entry["trajectory"]
    expected_keys = {"query", "parameters", *(_TRAJECTORY_PREFIX + n for n in names)}
    if set(arrays) != expected_keys:
        raise ValueError(
            f"{arrays_path} holds the arrays {one_line(sorted(arrays), 120)}, but {INDEX_NAME} expects "
            f"{one_line(sorted(expected_keys), 120)}"
        )
    for key, array in arrays.items():
        if array.dtype.kind not in "biufc":
            raise ValueError(f"{arrays_path}: array {key!r} has dtype {array.dtype}; expected a numeric or bool array")
    for key in ("query", "parameters"):
        array = arrays[key]
        if array.ndim != 1 or array.size == 0 or array.dtype.kind not in "iuf":
            raise ValueError(
                f"{arrays_path}: array {key!r} has dtype {array.dtype} and shape {array.shape}; expected a "
                "non-empty 1-D array of real numbers"
            )
    try:
        return Movement(
            task=entry["task"],
            query=arrays["query"],
            parameters=arrays["parameters"],
            layout=entry["layout"],
            trajectory={name: arrays[_TRAJECTORY_PREFIX + name] for name in names},
            source=entry["source"],
            reward=entry["reward"],
            measurements=entry["measurements"],
            seed=entry["seed"],
            extra=entry["extra"],
            created=entry["created"],
            id=entry["id"],
        )
    except (ValueError, TypeError, OverflowError) as exc:
        raise ValueError(f"{what} is invalid: {one_line(exc)}") from None


def import_database(
    directory: str | os.PathLike,
    db: KnowledgeBase | str | os.PathLike,
    *,
    keep_ids: bool = True,
) -> list[int]:
    """Read an export from ``directory`` into ``db`` (a KnowledgeBase, or a path created if missing).

    The whole import is one transaction: on any error nothing is stored.
    With ``keep_ids`` (a faithful copy) every movement keeps its id, a clash
    with an id already in ``db`` is an error, and the exported state is
    written too. With ``keep_ids=False`` the movements get new ids and the
    state is not imported (progress counters of another run would be
    meaningless here). Returns the ids in ``db``.
    """
    directory = Path(directory)
    index = _read_index(directory)
    movements = [_load_movement(directory, entry, i) for i, entry in enumerate(index["movements"])]
    if isinstance(db, KnowledgeBase):
        return _insert_all(db, movements, index, keep_ids)
    target = Path(db)
    if target.exists():
        with KnowledgeBase(target) as kb:
            return _insert_all(kb, movements, index, keep_ids)
    # A new database is built under a temporary name and linked into place only when complete:
    # a failed import leaves no file, and a file another process created meanwhile is not replaced.
    if not target.parent.is_dir():
        raise FileNotFoundError(f"cannot create {target}: directory {target.parent} does not exist")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".importing", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        with KnowledgeBase(tmp, create=True) as kb:
            ids = _insert_all(kb, movements, index, keep_ids)
        try:
            os.link(tmp, target)
        except FileExistsError:
            raise ValueError(f"{target} was created by another process during the import; nothing was written "
                             "to it") from None
        except OSError:  # a file system without hard links
            os.replace(tmp, target)
    finally:
        for leftover in (tmp, Path(f"{tmp}-wal"), Path(f"{tmp}-shm")):
            leftover.unlink(missing_ok=True)
    return ids


def _insert_all(kb: KnowledgeBase, movements: list[Movement], index: dict, keep_ids: bool) -> list[int]:
    kb._writable()
    with kb._transaction():
        ids = [kb._insert(m, keep_id=keep_ids) for m in movements]
        if keep_ids and index.get("state"):
            kb._write_state(index["state"])
    return ids
