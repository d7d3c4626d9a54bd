"""Hyperparameter checks shared by the baseline teachers (ValueError naming the argument)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["check_choice", "check_float", "check_int", "check_int_range", "check_vector"]


def check_int(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    """``value`` as an int in ``[lo, hi]`` (``hi=None``: no upper bound), else ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an int in {_interval(lo, hi)}; got {value!r}")  # noqa: TRY004
    if value < lo or (hi is not None and value > hi):
        raise ValueError(f"{name} must be in {_interval(lo, hi)}; got {value}")
    return int(value)


def check_float(
    name: str,
    value: Any,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """``value`` as a finite float in the interval (open or closed ends), else ValueError."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number; got {value!r}")  # noqa: TRY004
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number; got {value!r}") from None
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    allowed = f"{left}{lo:g}, {hi:g}{right}"
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number in {allowed}; got {v}")
    if (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi):
        raise ValueError(f"{name} must be in {allowed}; got {v}")
    return v


def check_int_range(name: str, value: Any, lo: int) -> tuple[int, int]:
    """A pair ``(a, b)`` of ints with ``lo <= a <= b`` (an int ``k`` means ``(k, k)``)."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        value = (value, value)
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (min, max) of ints >= {lo}; got {value!r}") from None
    a = check_int(f"{name}[0]", a, lo)
    b = check_int(f"{name}[1]", b, lo)
    if a > b:
        raise ValueError(f"{name} must be (min, max) with min <= max; got ({a}, {b})")
    return (a, b)


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}; got {value!r}")
    return str(value)


def check_vector(name: str, value: Any, dim: int) -> tuple[float, ...]:
    """A sequence of ``dim`` finite numbers (a scalar is repeated), as a tuple of floats."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {dim} numbers; got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(dim, float(arr))
    if arr.shape != (dim,):
        raise ValueError(f"{name} must have {dim} entries (one per task dimension); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def _interval(lo: int, hi: int | None) -> str:
    return f"[{lo}, {hi}]" if hi is not None else f"[{lo}, inf)"
