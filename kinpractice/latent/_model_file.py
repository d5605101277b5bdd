"""One-file container for latent models: an ``.npz`` of plain arrays plus JSON metadata.

Loading never runs code: the file is read with ``numpy.load(allow_pickle=False)``,
so only numeric arrays and a unicode string (the JSON metadata) can come out
of it. A shared file therefore cannot execute anything on the reader's machine,
unlike a pickled torch module.

Layout of the archive:

- ``__meta__``: 0-d unicode array holding a JSON object with at least
  ``format`` (str) and ``version`` (int);
- every other key: one float array (network weights, normalization, bounds).
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from typing import Any

import numpy as np

from kinpractice.userjson import one_line, parse_json

_META_KEY = "__meta__"

#: Kinds of metadata fields :func:`read_model_file` checks (``fields``), with what each expects.
META_KINDS = {
    "count": "a positive integer",
    "counts": "a non-empty list of positive integers",
    "seed": f"an integer in [0, {2**64 - 1}] (a torch / numpy seed)",
    "nonnegative": "a finite number >= 0",
}


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _meta_field_ok(kind: str, value: Any) -> bool:
    if kind == "count":
        return _is_int(value) and value >= 1
    if kind == "counts":
        return isinstance(value, list) and bool(value) and all(_is_int(v) and v >= 1 for v in value)
    if kind == "seed":
        return _is_int(value) and 0 <= value <= 2**64 - 1
    if kind == "nonnegative":
        return (_is_int(value) or isinstance(value, float)) and math.isfinite(value) and value >= 0
    raise ValueError(f"unknown metadata kind {kind!r}; expected one of {', '.join(META_KINDS)}")


def write_model_file(path: str | os.PathLike, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    """Write ``meta`` (JSON-able, with ``format`` and ``version``) and ``arrays`` to one ``.npz`` file.

    ``numpy.savez`` appends ``.npz`` to names lacking it; the file is opened
    here so the name the caller gave is the name on disk.
    """
    if "format" not in meta or "version" not in meta:
        raise ValueError("model metadata needs 'format' and 'version' entries")
    if _META_KEY in arrays:
        raise ValueError(f"array name {_META_KEY!r} is reserved for the metadata")
    payload = {_META_KEY: np.array(json.dumps(meta, sort_keys=True))}
    for name, value in arrays.items():
        arr = np.asarray(value)
        if arr.dtype == object:
            raise ValueError(f"array {name!r} has dtype object, which cannot be stored without pickle")
        payload[name] = arr
    with open(os.fspath(path), "wb") as fh:
        np.savez(fh, **payload)


def read_model_file(
    path: str | os.PathLike, expected_format: str, supported_versions: tuple[int, ...],
    fields: dict[str, str] | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a file written by :func:`write_model_file`, checking its format name and version.

    ``fields`` maps metadata entries that must be present to their kind (a key
    of :data:`META_KINDS`: ``"count"``, ``"counts"``, ``"seed"``,
    ``"nonnegative"``); each is checked here, so the model classes receive
    values they can use as they are.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file is not a readable ``.npz`` archive (corrupt or foreign), has
        no metadata, or holds another format or an unsupported version.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"model file {path!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as exc:
        raise ValueError(
            f"{path!r} is not a readable {expected_format} model file (expected an .npz archive "
            f"written by kinpractice): {exc}"
        ) from exc
    if _META_KEY not in arrays:
        raise ValueError(
            f"{path!r} is an .npz archive but not a {expected_format} model file: it has no "
            f"{_META_KEY!r} entry (found {sorted(arrays)[:8]})"
        )
    raw = arrays.pop(_META_KEY)
    if raw.shape != () or raw.dtype.kind != "U":
        raise ValueError(
            f"{path!r}: {_META_KEY!r} is an array of dtype {raw.dtype} and shape {raw.shape}; expected one "
            "unicode string holding a JSON object"
        )
    meta = parse_json(str(raw[()]), f"{path!r}: metadata {_META_KEY!r}")
    if not isinstance(meta, dict):
        raise ValueError(f"{path!r}: metadata must be a JSON object, got {type(meta).__name__}")
    if meta.get("format") != expected_format:
        raise ValueError(
            f"{path!r} holds format {meta.get('format')!r}, expected {expected_format!r}"
        )
    if meta.get("version") not in supported_versions:
        raise ValueError(
            f"{path!r} is {expected_format} version {meta.get('version')!r}; this kinpractice reads "
            f"versions {list(supported_versions)}"
        )
    for name, kind in (fields or {}).items():
        if name not in meta:
            raise ValueError(f"{path!r}: metadata lacks the field {name!r} ({META_KINDS[kind]})")
        if not _meta_field_ok(kind, meta[name]):
            raise ValueError(
                f"{path!r}: metadata field {name!r} is {one_line(json.dumps(meta[name]), 80)}; expected "
                f"{META_KINDS[kind]}"
            )
    return meta, arrays


def require_array(arrays: dict[str, np.ndarray], name: str, shape: tuple[int, ...], path: str) -> np.ndarray:
    """Return ``arrays[name]`` (dtype kept) after checking it exists, is a finite float array of ``shape``."""
    if name not in arrays:
        raise ValueError(f"{path!r}: model file lacks array {name!r}")
    arr = arrays[name]
    if not np.issubdtype(arr.dtype, np.floating) or arr.shape != shape:
        raise ValueError(
            f"{path!r}: array {name!r} has dtype {arr.dtype} and shape {arr.shape}, expected a float "
            f"array of shape {shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{path!r}: array {name!r} holds non-finite values")
    return arr
