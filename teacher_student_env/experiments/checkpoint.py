"""Compact checkpoints of nested plain-data state: arrays in an ``.npz``, the rest as JSON.

A toy run's state (teacher, student, curve so far) holds large arrays (the ALP database has
one row per episode), too big for JSON text. :func:`save_state` stores every numpy array of
the nested state as one member of an ``.npz`` file and the skeleton (dicts, lists, numbers,
strings, generator states with their big Python ints) as JSON in a member of its own, written
to a temporary file and renamed; :func:`load_state` reads it back with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["load_state", "save_state"]

_REF = "__array_ref__"


def _split(obj: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(obj, np.ndarray):
        key = f"a{len(arrays)}"
        arrays[key] = obj
        return {_REF: key}
    if isinstance(obj, dict):
        return {str(k): _split(v, arrays) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_split(v, arrays) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise ValueError(f"state holds a value of type {type(obj).__name__}, which is not plain data")


def _join(obj: Any, arrays: Any) -> Any:
    if isinstance(obj, dict):
        if set(obj) == {_REF}:
            return np.asarray(arrays[obj[_REF]])
        return {k: _join(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_join(v, arrays) for v in obj]
    return obj


def save_state(path: str | os.PathLike, state: Any) -> None:
    """Atomically write nested plain-data ``state`` to ``path`` (an ``.npz`` file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    skeleton = _split(state, arrays)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, __skeleton__=np.asarray(json.dumps(skeleton)), **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def load_state(path: str | os.PathLike) -> Any:
    """Read :func:`save_state` output; ValueError naming the file when it is corrupt."""
    try:
        with np.load(path, allow_pickle=False) as data:
            skeleton = json.loads(str(data["__skeleton__"]))
            arrays = {k: data[k] for k in data.files if k != "__skeleton__"}
    except (OSError, ValueError, KeyError, EOFError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: corrupt checkpoint ({type(exc).__name__}: {exc})") from None
    except Exception as exc:  # noqa: BLE001 - zipfile.BadZipFile and friends
        raise ValueError(f"{path}: corrupt checkpoint ({type(exc).__name__}: {exc})") from None
    return _join(skeleton, arrays)
