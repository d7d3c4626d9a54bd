"""Task spaces: bounded boxes of task parameters, and the checks every component shares.

A task space is a ``gymnasium.spaces.Box`` of dtype float64 and shape ``(d,)``. Optional
dimension names are stored on the box as the attribute ``dim_names`` (a tuple of ``d``
strings). Teachers, environments and students all validate tasks with :func:`check_task`
so that the same bad input gets the same clear error everywhere.

>>> space = make_task_space([0.0, 0.0], [3.0, 6.0], names=["stump_height", "stump_spacing"])
>>> space.shape, dim_names(space)
((2,), ('stump_height', 'stump_spacing'))
>>> check_task([1.5, 2.0], space)
array([1.5, 2. ])
>>> normalise_task([1.5, 6.0], space)
array([0., 1.])
>>> check_task([4.0, 2.0], space)
Traceback (most recent call last):
    ...
ValueError: task [4.0, 2.0] is outside the task space; allowed range per dimension: [[0, 3], [0, 6]]
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from .checks import check_real_array, numeric_array

__all__ = [
    "check_return",
    "check_returns",
    "check_task",
    "check_tasks",
    "denormalise_task",
    "dim_names",
    "make_task_space",
    "normalise_task",
    "task_space_from_dict",
    "task_space_to_dict",
]


def make_task_space(
    low: Sequence[float] | np.ndarray,
    high: Sequence[float] | np.ndarray,
    names: Sequence[str] | None = None,
) -> spaces.Box:
    """Build a float64 task space ``[low, high]`` (shape ``(d,)``) with optional dimension names.

    Raises ValueError when the bounds are not finite, not 1-D, of different shapes, or when
    ``low > high`` on some dimension, or when ``names`` does not have ``d`` entries.
    """
    low_a = check_real_array("task space bounds (low)", low)  # ["0", "1"] or [True]: TypeError
    high_a = check_real_array("task space bounds (high)", high)
    if low_a.ndim != 1 or high_a.shape != low_a.shape or low_a.size == 0:
        raise ValueError(
            f"task space bounds must be two non-empty 1-D sequences of the same length; "
            f"got low shape {low_a.shape} and high shape {high_a.shape}"
        )
    if not (np.all(np.isfinite(low_a)) and np.all(np.isfinite(high_a))):
        raise ValueError("task space bounds must be finite numbers")
    if np.any(low_a > high_a):
        bad = int(np.argmax(low_a > high_a))
        raise ValueError(
            f"task space bounds: low[{bad}]={low_a[bad]} is above high[{bad}]={high_a[bad]}"
        )
    box = spaces.Box(low=low_a, high=high_a, dtype=np.float64)
    if names is not None:
        names_t = tuple(str(n) for n in names)
        if len(names_t) != low_a.size:
            raise ValueError(
                f"names must have one entry per dimension ({low_a.size}); got {len(names_t)}"
            )
        box.dim_names = names_t  # type: ignore[attr-defined]
    return box


def as_task_space(space: Any) -> spaces.Box:
    """Accept a float Box (any float dtype, 1-D) and return a float64 Box with the same bounds.

    Raises TypeError for anything that is not a Box, ValueError for a Box that is not bounded,
    1-D and non-empty (shape ``(0,)`` is refused here, the one place every teacher and
    parametric env goes through).
    """
    if not isinstance(space, spaces.Box):
        raise TypeError(f"task_space must be a gymnasium.spaces.Box; got {type(space).__name__}")
    if len(space.shape) != 1:
        raise ValueError(f"task_space must be 1-D; got shape {space.shape}")
    if space.shape[0] == 0:
        raise ValueError("task_space must be non-empty (at least one task dimension); got shape (0,)")
    if not space.is_bounded("both"):
        raise ValueError("task_space must be bounded on both sides")
    if space.dtype == np.float64:
        return space
    return make_task_space(space.low, space.high, getattr(space, "dim_names", None))


def dim_names(space: spaces.Box) -> tuple[str, ...]:
    """The dimension names of a task space (``p0, p1, ...`` when none were given)."""
    names = getattr(space, "dim_names", None)
    if names is None:
        return tuple(f"p{i}" for i in range(space.shape[0]))
    return tuple(names)


def task_space_to_dict(space: spaces.Box) -> dict[str, Any]:
    """Plain-data form of a task space: ``{"low": [...], "high": [...], "names": [...]|None}``."""
    names = getattr(space, "dim_names", None)
    return {
        "low": [float(v) for v in space.low],
        "high": [float(v) for v in space.high],
        "names": list(names) if names is not None else None,
    }


def task_space_from_dict(data: dict[str, Any]) -> spaces.Box:
    """Inverse of :func:`task_space_to_dict`."""
    try:
        return make_task_space(data["low"], data["high"], data.get("names"))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"task space dict must hold 'low' and 'high' lists: {exc}") from None


def _bounds_message(space: spaces.Box) -> str:
    return f"[{', '.join(f'[{lo:g}, {hi:g}]' for lo, hi in zip(space.low, space.high))}]"


def check_task(task: Any, space: spaces.Box, name: str = "task") -> np.ndarray:
    """Return ``task`` as a float64 array of the space's shape.

    TypeError when ``task`` does not hold numbers (strings, bools, objects); ValueError for
    a wrong shape, a non-finite value or a value outside the space. The error names the argument (``name``), the expected shape and the allowed range.
    Tasks must be finite and inside ``[low, high]`` (a relative tolerance of 1e-12 of the
    range is accepted and clipped away, so that affine round trips do not fail).
    """
    # Fast path (the hot path of every teacher update): a float64 array of the right shape
    # inside the (finite) bounds. NaN and inf fail a comparison and take the full checks.
    if (
        type(task) is np.ndarray
        and task.dtype == np.float64
        and task.shape == space.shape
        and (task >= space.low).all()
        and (task <= space.high).all()
    ):
        return task.copy()
    arr = numeric_array(task, name)
    if arr.shape != space.shape:
        raise ValueError(f"{name} must have shape {space.shape}; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf); got {arr.tolist()}")
    tol = 1e-12 * np.maximum(space.high - space.low, 1.0)
    if np.any(arr < space.low - tol) or np.any(arr > space.high + tol):
        raise ValueError(
            f"{name} {arr.tolist()} is outside the task space; allowed range per dimension: "
            f"{_bounds_message(space)}"
        )
    return np.clip(arr, space.low, space.high)


def check_tasks(tasks: Any, space: spaces.Box, name: str = "tasks") -> np.ndarray:
    """Batched :func:`check_task`: returns a float64 array of shape ``(n, d)``."""
    d = space.shape[0]
    # fast path: a float64 (n, d) array inside the bounds (NaN fails the comparisons)
    if (
        type(tasks) is np.ndarray
        and tasks.dtype == np.float64
        and tasks.ndim == 2
        and tasks.shape[1] == d
        and (tasks >= space.low).all()
        and (tasks <= space.high).all()
    ):
        return tasks.copy()
    arr = numeric_array(tasks, name)
    if arr.ndim != 2 or arr.shape[1] != d:
        raise ValueError(f"{name} must have shape (n, {d}); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    tol = 1e-12 * np.maximum(space.high - space.low, 1.0)
    bad = np.any((arr < space.low - tol) | (arr > space.high + tol), axis=1)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(
            f"{name}[{i}] = {arr[i].tolist()} is outside the task space; allowed range per "
            f"dimension: {_bounds_message(space)}"
        )
    return np.clip(arr, space.low, space.high)


def _number(value: Any, name: str) -> float:
    """A real number (int or float, numpy scalars and 0-d arrays included) as a float.

    TypeError for bools, strings and anything else (no silent ``float("1.5")``).
    """
    if type(value) is float:  # the hot path
        return value
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a number, not a bool; got {value!r}")
    if isinstance(value, numbers.Real):  # int, float, numpy integer and floating scalars
        return float(value)
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        return float(value)
    raise TypeError(f"{name} must be a number (int or float); got {type(value).__name__} {value!r}")


def check_return(value: Any, name: str = "episodic_return") -> float:
    """Return ``value`` as a finite float.

    TypeError for a non-number (strings such as ``"1.5"``, bools, arrays of more than one
    value), ValueError for NaN or an infinity; both name ``name``.
    """
    out = _number(value, name)
    if not np.isfinite(out):
        raise ValueError(f"{name} must be a finite number (no NaN or inf); got {out}")
    return out


def check_returns(values: Any, n: int, name: str = "returns") -> np.ndarray:
    """Return ``values`` as a finite float64 array of shape ``(n,)``.

    TypeError when they are not numbers (strings, bools), ValueError for a wrong shape or a
    non-finite value.
    """
    arr = numeric_array(values, name)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), one per task; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite numbers (no NaN or inf)")
    return arr


def normalise_task(task: np.ndarray, space: spaces.Box) -> np.ndarray:
    """Map tasks (shape ``(..., d)``) affinely from the space onto ``[-1, 1]^d``.

    A degenerate dimension (``low == high``) maps to 0.
    """
    span = space.high - space.low
    safe = np.where(span > 0, span, 1.0)
    out = 2.0 * (np.asarray(task, dtype=np.float64) - space.low) / safe - 1.0
    return np.where(span > 0, out, 0.0)


def denormalise_task(action: np.ndarray, space: spaces.Box) -> np.ndarray:
    """Map points (shape ``(..., d)``) affinely from ``[-1, 1]^d`` onto the task space."""
    a = np.asarray(action, dtype=np.float64)
    out = space.low + (a + 1.0) * 0.5 * (space.high - space.low)
    return np.clip(out, space.low, space.high)
