"""Tasks by name: the one place the command line and the experiments find a task.

A task is registered under a name with the ``"module:attribute"`` of its
:class:`~kinpractice.tasks.spec.TaskSpec` (a subclass, an instance, or a
function returning one); the module is imported only when the task is asked
for, so listing the tasks stays fast. This is how gymnasium registers
environments (``register(id, entry_point="pkg.module:Class")``).

Three ways in:

- the built-in tasks, registered below;
- :func:`register`, called by any module (e.g. at the top of a one-file
  task); ``get_spec("pkg.module:name")`` imports ``pkg.module`` first, so the
  command line reaches such a task without any configuration
  (``kinpractice record mytask:tiny --out demos.db``);
- the entry-point group ``kinpractice.tasks`` of installed distributions:
  an entry ``tiny = "mypkg.tiny:TinySpec"`` in a package's
  ``[project.entry-points."kinpractice.tasks"]`` registers the task ``tiny``,
  read with :func:`importlib.metadata.entry_points`.
"""

from __future__ import annotations

import importlib
import logging
from importlib import metadata

__all__ = ["ENTRY_POINT_GROUP", "register", "get_spec", "task_names", "is_registered"]

logger = logging.getLogger(__name__)

#: The entry-point group third-party packages declare tasks in.
ENTRY_POINT_GROUP = "kinpractice.tasks"

_REGISTRY: dict[str, object] = {}
_BUILTIN = {
    "pouring": "kinpractice.tasks.pouring.spec:PouringSpec",
    "reach3": "kinpractice.tasks.reach3:Reach3Spec",
    "throwing": "kinpractice.tasks.throwing.spec:ThrowingSpec",
}
_entry_points_read = False


def _check_name(name) -> str:
    if not isinstance(name, str) or not name or ":" in name or name != name.strip():
        raise ValueError(f"a task name must be a non-empty string without ':' or surrounding blanks, got {name!r}")
    return name


def register(name: str, spec) -> None:
    """Register the task ``name``.

    Parameters
    ----------
    name : str
        The task's name: the word on the command line and ``Task.name``.
    spec : str or TaskSpec subclass or TaskSpec instance or callable
        ``"module:attribute"`` (imported when the task is first asked for), or
        the spec itself, or a function returning a spec.

    Raises
    ------
    ValueError
        For a malformed name or ``"module:attribute"`` string, or a name
        already registered with another spec.
    """
    _check_name(name)
    if isinstance(spec, str):
        module, _, attr = spec.partition(":")
        if not module or not attr:
            raise ValueError(f"spec of task {name!r} must be 'module:attribute', got {spec!r}")
    old = _REGISTRY.get(name)
    if old is not None and _target(old) != _target(spec):
        raise ValueError(f"the task {name!r} is already registered (as {_target(old)!r}); choose another name")
    _REGISTRY[name] = spec


def _target(spec):
    """``"module:qualname"`` of a class or function (what a lazy registration of it says), else ``spec``."""
    if isinstance(spec, str):
        return spec
    module, qualname = getattr(spec, "__module__", None), getattr(spec, "__qualname__", None)
    return f"{module}:{qualname}" if module and qualname else spec


def _read_entry_points() -> None:
    global _entry_points_read
    if _entry_points_read:
        return
    _entry_points_read = True
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            register(ep.name, ep.value)
        except ValueError as exc:
            # One broken third-party declaration must not take every other task down with it.
            logger.warning("ignoring the %s entry point %r: %s", ENTRY_POINT_GROUP, ep.name, exc)


def _ensure() -> None:
    for name, target in _BUILTIN.items():
        _REGISTRY.setdefault(name, target)
    _read_entry_points()


def task_names() -> list[str]:
    """The registered task names, sorted (built-in, registered, and from entry points)."""
    _ensure()
    return sorted(_REGISTRY)


def is_registered(name: str) -> bool:
    """Whether ``name`` is registered (without importing it)."""
    _ensure()
    return name in _REGISTRY


def _resolve(target, name: str):
    from kinpractice.tasks.spec import TaskSpec

    if isinstance(target, str):
        module, _, attr = target.partition(":")
        try:
            obj = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            raise ValueError(f"the task {name!r} is registered as {target!r}, but {exc}") from exc
        for part in attr.split("."):
            if not hasattr(obj, part):
                raise ValueError(f"the task {name!r} is registered as {target!r}, but {module} has no {attr!r}")
            obj = getattr(obj, part)
        target = obj
    if isinstance(target, type) and issubclass(target, TaskSpec):
        spec = target()
    elif isinstance(target, TaskSpec):
        spec = target
    elif callable(target):
        spec = target()
    else:
        spec = target
    if not isinstance(spec, TaskSpec):
        raise ValueError(f"the task {name!r} resolves to {type(spec).__name__}, not a kinpractice TaskSpec")
    return spec


def get_spec(name: str):
    """The :class:`~kinpractice.tasks.spec.TaskSpec` of the task ``name``.

    ``name`` is a registered name, or ``"pkg.module:name"``: ``pkg.module`` is
    imported first (it may :func:`register` ``name`` when imported; a module
    attribute ``name`` holding a spec also works). A spec registered as a class
    or a factory is instantiated on every call.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the registered ones) or a
        registration that does not lead to a TaskSpec.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"a task name must be a non-empty string, got {name!r}")
    _ensure()
    if ":" in name:
        module, _, short = name.partition(":")
        if not module or not short:
            raise ValueError(f"task {name!r}: expected 'module:name'")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            raise ValueError(f"task {name!r}: cannot import {module!r} ({exc})") from exc
        if short in _REGISTRY:
            return _resolve(_REGISTRY[short], short)
        if hasattr(mod, short):
            return _resolve(getattr(mod, short), name)
        raise ValueError(f"task {name!r}: importing {module!r} registered no task {short!r} and it has no "
                         f"attribute {short!r}")
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r}; expected one of {', '.join(sorted(_REGISTRY))} "
                         "or 'module:name' of a module that registers one")
    return _resolve(_REGISTRY[name], name)
