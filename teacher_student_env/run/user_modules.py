"""Importing a user's modules: how registered teachers and envs reach the run builder.

``tse train --import`` and ``tse bench --import`` (here and in every bench worker) call
:func:`import_user_modules`; a module registers its teacher with ``baselines.register`` or
its env with ``gymnasium.register`` at import time.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["import_user_modules", "is_factory_ref", "resolve_factory"]


def _file_module_name(path: Path) -> str:
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:10]
    return f"_tse_user_{path.stem}_{digest}"


def is_factory_ref(name: object) -> bool:
    """Whether a student name is a ``"module:callable"`` (or ``"file.py:callable"``)
    reference to a factory of your own rather than a built-in name (``sac``, ``ppo``, ``toy``)."""
    return isinstance(name, str) and ":" in name


def resolve_factory(ref: str, what: str = "student") -> Any:
    """The callable named by ``ref``: ``"package.module:callable"`` (imported like any module:
    it must be importable, e.g. from the current directory) or ``"path/to/file.py:callable"``
    (the file is imported once, as ``--import`` does). ValueError naming ``ref`` when the
    module or the attribute is missing or the attribute is not callable."""
    module_part, sep, attr = ref.rpartition(":")
    if not sep or not module_part or not attr:
        raise ValueError(f"{what} factory must look like 'module:callable' or "
                         f"'file.py:callable'; got {ref!r}")
    import_user_modules([module_part])
    if module_part.endswith(".py"):
        module = sys.modules[_file_module_name(Path(module_part).resolve())]
    else:
        module = importlib.import_module(module_part)
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"{what} factory {ref!r}: {module_part} has no {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise TypeError(f"{what} factory {ref!r} is not callable ({type(obj).__name__})")
    return obj


def import_user_modules(imports: Sequence[str]) -> None:
    """Import each entry (a module name, or the path of a ``.py`` file) once.

    ValueError naming the entry when it cannot be found; errors raised by the module itself
    propagate.
    """
    for item in imports:
        if item.endswith(".py"):
            path = Path(item).resolve()
            if not path.is_file():
                raise ValueError(f"--import {item}: no such file")
            mod_name = _file_module_name(path)
            if mod_name in sys.modules:
                continue
            spec = importlib.util.spec_from_file_location(mod_name, path)
            if spec is None or spec.loader is None:
                raise ValueError(f"--import {item}: not a Python file")
            module = importlib.util.module_from_spec(spec)
            sys.modules[mod_name] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                sys.modules.pop(mod_name, None)
                raise
        else:
            try:
                importlib.import_module(item)
            except ModuleNotFoundError as exc:
                if exc.name and item.startswith(exc.name):
                    raise ValueError(f"--import {item}: no module named {exc.name!r}") from None
                raise
