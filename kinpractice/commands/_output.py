"""Where commands write: one check of every output path, done before any work.

The rule, the same for every command (and said in each option's help):

- an output **file** goes into a directory that must already exist (nothing
  creates it); an existing file of that name is a database the command grows,
  or is refused, as the command says;
- an output **directory** is created if it is missing, but its parent directory
  must exist.

So a typo in a path is reported at once, with one line and exit status 2,
instead of after a long simulation or as a stray new directory tree.
"""

from __future__ import annotations

import os
from pathlib import Path

#: Appended to the help of an option naming an output file.
FILE_RULE = "its directory must exist"
#: Appended to the help of an option naming an output directory.
DIRECTORY_RULE = "created if missing; its parent directory must exist"


def _parent_ready(path: Path, option: str, what: str) -> None:
    parent = path.parent
    if not parent.exists():
        raise FileNotFoundError(f"{option} {path}: directory {parent} does not exist; create it first ({what})")
    if not parent.is_dir():
        raise ValueError(f"{option} {path}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PermissionError(f"{option} {path}: directory {parent} is not writable")


def output_file(path: str | os.PathLike, option: str = "--out", *, suffix: str | None = None,
                must_exist: bool = False) -> Path:
    """Check an output file before any work: its directory exists and is writable, it is not a directory.

    Parameters
    ----------
    suffix : str, optional
        Required extension, e.g. ``".gif"`` (case-insensitive).
    must_exist : bool
        The file is grown in place and must already exist (``practice --db``).

    Raises
    ------
    ValueError, FileNotFoundError, PermissionError
        With a one-line message naming ``option``; nothing is created.
    """
    p = Path(path)
    if suffix is not None and p.suffix.lower() != suffix.lower():
        raise ValueError(f"{option} must name a {suffix} file, got {str(p)!r}")
    if p.is_dir():
        raise ValueError(f"{option} {p} is a directory; expected a file name")
    if must_exist and not p.exists():
        raise FileNotFoundError(f"{option} {p} does not exist")
    _parent_ready(p, option, "output files go into existing directories")
    if p.exists() and not os.access(p, os.W_OK):
        raise PermissionError(f"{option} {p} is not writable")
    return p


def output_directory(path: str | os.PathLike, option: str = "--out", *, empty: bool = False) -> Path:
    """Check an output directory before any work: it is a directory or missing, and its parent exists.

    The directory itself is not created here (the command creates it when it
    first writes), so a refused command leaves nothing behind.

    Parameters
    ----------
    empty : bool
        Refuse an existing directory that holds anything (``db export``).
    """
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise ValueError(f"{option} {p} exists and is not a directory")
        if empty and any(p.iterdir()):
            raise ValueError(f"{option} {p} is not empty; expected a new or empty directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise PermissionError(f"{option} {p} is not writable")
        return p
    _parent_ready(p, option, "an output directory is created, its parent is not")
    return p


def check_seed(seed: int, option: str = "--seed") -> int:
    """Refuse a negative seed (numpy's seeds, and so every rollout seed, are non-negative) before any work."""
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"{option} must be a non-negative integer, got {seed!r}")
    return int(seed)
