"""Argument checks shared by the whole library: one place, one message style.

Follows gymnasium: a wrong *type* raises ``TypeError``, a wrong *value* (out of range, not
finite, unknown choice) raises ``ValueError``. Every message names the argument and the
allowed range. Every public constructor and method checks its arguments with these helpers
before it changes any state.

>>> check_int("n_dims", 3, 1, 20)
3
>>> check_int("n_dims", 3.0, 1, 20)
Traceback (most recent call last):
    ...
TypeError: n_dims must be an int in [1, 20]; got 3.0
>>> check_float("fit_rate", 0, 0, 1, lo_open=True)
Traceback (most recent call last):
    ...
ValueError: fit_rate must be in (0, 1]; got 0.0
>>> check_seed(None), check_int_range("n_components", 4, 1)
(None, (4, 4))
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

__all__ = [
    "check_budget",
    "check_choice",
    "check_float",
    "check_history",
    "check_int",
    "check_int_range",
    "check_layer_widths",
    "check_real",
    "check_real_array",
    "check_reals",
    "check_return_bounds",
    "check_seed",
    "check_unit_interval_pair",
    "check_vector",
    "numeric_array",
    "renamed_argument",
]


def _interval(lo: float, hi: float | None) -> str:
    return f"[{lo}, {hi}]" if hi is not None else f"[{lo}, inf)"


def check_int(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    """``value`` as an int in ``[lo, hi]`` (``hi=None``: no upper bound).

    ``TypeError`` if it is not an int (bools and floats are refused), ``ValueError`` if it is
    out of range.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int in {_interval(lo, hi)}; got {value!r}")
    if value < lo or (hi is not None and value > hi):
        raise ValueError(f"{name} must be in {_interval(lo, hi)}; got {value}")
    return int(value)


def check_seed(value: Any, name: str = "seed", *, allow_none: bool = True) -> int | None:
    """A seed: an int ``>= 0`` (what ``np.random.default_rng`` accepts), or ``None`` where
    ``allow_none`` (the default; a run spec needs a fixed seed and passes ``False``)."""
    allowed = "a non-negative int or None" if allow_none else "a non-negative int"
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be {allowed}; got {value!r}")
    if value < 0:
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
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
    """``value`` as a finite float in the interval (open or closed ends).

    ``TypeError`` for a non-number (bools and strings included), ``ValueError`` for NaN, an
    infinity or a value outside the interval.
    """
    if isinstance(value, (bool, str, bytes)) or not isinstance(value, (int, float, np.integer,
                                                                       np.floating)):
        raise TypeError(f"{name} must be a number; got {value!r}")
    v = float(value)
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
        raise TypeError(f"{name} must be a pair (min, max) of ints >= {lo}; got {value!r}") from None
    a = check_int(f"{name}[0]", a, lo)
    b = check_int(f"{name}[1]", b, lo)
    if a > b:
        raise ValueError(f"{name} must be (min, max) with min <= max; got ({a}, {b})")
    return (a, b)


def check_choice(name: str, value: Any, choices: tuple[str, ...] | list[str]) -> str:
    """``value`` if it is one of ``choices``, else ``ValueError`` listing them."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}; got {value!r}")
    return value


def check_vector(name: str, value: Any, dim: int) -> tuple[float, ...]:
    """A sequence of ``dim`` finite numbers (a scalar is repeated), as a tuple of floats."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be {dim} numbers; got {value!r}")
    arr = arr.astype(np.float64)
    if arr.ndim == 0:
        arr = np.full(dim, float(arr))
    if arr.shape != (dim,):
        raise ValueError(
            f"{name} must have {dim} entries (one per task dimension); got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def check_real(name: str, value: Any, *, finite: bool = True) -> float:
    """A real number coming from user code (a student's return, an env's reward), as a float.

    Accepted: ``int``, ``float``, numpy integer and floating scalars and 0-d numeric arrays
    (numpy's, or another library's with ``__array__``, such as a 0-d torch tensor).
    ``TypeError`` for anything else, never coerced: strings (``"1.5"``), bools (``True``,
    ``np.bool_``), ``None``, arrays of one or more values, other objects. With ``finite``
    (the default) ``ValueError`` for NaN or an infinity. ``name`` says where the number came
    from (``"MyStudent.run_episode's return"``).
    """
    if type(value) is float:  # the hot path
        v = value
    elif isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a number (int or float), not a bool; got {value!r}")
    elif isinstance(value, numbers.Real) or (  # int, float, numpy integer/floating scalars
            isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf"):
        v = float(value)
    elif hasattr(value, "__array__") and not isinstance(value, np.ndarray) and (
            _zero_d_numeric(value)):  # a 0-d numeric array of another library (torch)
        v = float(np.asarray(value))
    else:
        raise TypeError(
            f"{name} must be a number (int or float); got {type(value).__name__} {value!r}")
    if finite and not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number (no NaN or inf); got {v}")
    return v


def check_real_array(name: str, values: Any) -> np.ndarray:
    """Numbers from user code as a float64 array of their own shape (a copy).

    ``TypeError`` unless they are ints or floats: strings (``[["0", "4"]]``), bools, ``None``,
    objects and ragged lists are refused, never parsed (``np.asarray(x, float)`` would parse
    ``"1.5"`` and turn ``True`` into 1).
    """
    return _number_array(values, name, "numbers", copy=True)


def _number_array(values: Any, name: str, noun: str, *, copy: bool) -> np.ndarray:
    """The one implementation of :func:`check_real_array` and :func:`numeric_array`."""
    if isinstance(values, np.ndarray) and values.dtype.kind in "iuf":
        return values.astype(np.float64, copy=copy)
    if isinstance(values, (str, bytes)):
        raise TypeError(f"{name} must be {noun}; got the string {values!r}")
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {noun}; got {values!r}") from None
    if arr.dtype.kind not in "iuf":
        what = {"b": "bools", "U": "strings", "S": "bytes", "O": "objects"}.get(
            arr.dtype.kind, f"dtype {arr.dtype}")
        raise TypeError(f"{name} must be {noun} (ints or floats); got {what}: {values!r}")
    if _holds_bool(values):  # [True, 0.5] makes a float array: the bool would become 1.0
        raise TypeError(f"{name} must be {noun} (ints or floats); got a bool among them: {values!r}")
    return arr.astype(np.float64, copy=copy)


def _holds_bool(values: Any) -> bool:
    """Whether a (nested) list or tuple holds a bool or ``np.bool_`` (arrays are typed)."""
    if isinstance(values, (bool, np.bool_)):
        return True
    if isinstance(values, (list, tuple)):
        return any(_holds_bool(v) for v in values)
    return isinstance(values, np.ndarray) and values.dtype.kind == "b"


def _zero_d_numeric(value: Any) -> bool:
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - any failure: not a number
        return False
    return arr.ndim == 0 and arr.dtype.kind in "iuf"


def check_reals(name: str, values: Any, n: int | None = None, *, finite: bool = True) -> np.ndarray:
    """Numbers from user code (a student's ``evaluate`` returns) as a float64 array ``(n,)``.

    ``TypeError`` as :func:`check_real_array`; ``ValueError`` for another shape than ``(n,)``
    (any 1-D length when ``n`` is None) and, with ``finite``, for NaN or an infinity (naming
    the index).
    """
    arr = check_real_array(name, values)
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        want = "(n,)" if n is None else f"({n},)"
        raise ValueError(f"{name} must have shape {want}; got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        i = int(np.argmax(~np.isfinite(arr)))
        raise ValueError(f"{name} must be finite numbers (no NaN or inf); got {arr[i]} at index {i}")
    return arr


def numeric_array(value: Any, name: str) -> np.ndarray:
    """``value`` as a float64 array if it holds numbers (ints or floats), else TypeError (no
    copy when it already is one).

    Strings (``"1.5"``), bools, ``None`` and other objects are refused rather than coerced:
    ``np.asarray(["0.5"], dtype=float)`` would silently parse text and ``True`` would become 1.
    """
    return _number_array(value, name, "an array of numbers", copy=False)


def check_return_bounds(bounds: Any, name: str = "return_bounds") -> tuple[float, float] | None:
    """``None``, or a pair ``(lo, hi)`` of finite numbers with ``lo < hi`` (and ``hi - lo``
    finite) as Python floats: the linear map ``(r - lo) / (hi - lo)`` of raw returns onto
    [0, 1] that teachers and the loop apply. TypeError for strings or non-numbers (``"1.5"``,
    bools), ValueError for anything else that is not such a pair."""
    if bounds is None:
        return None
    if isinstance(bounds, (str, bytes)):
        raise TypeError(f"{name} must be a pair (lo, hi) of numbers or None; got {bounds!r}")
    try:
        lo_raw, hi_raw = bounds
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (lo, hi) or None; got {bounds!r}") from None
    lo = check_real(f"{name}[0]", lo_raw, finite=False)
    hi = check_real(f"{name}[1]", hi_raw, finite=False)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi and math.isfinite(hi - lo)):
        raise ValueError(f"{name} must be finite with lo < hi (and hi - lo finite); got ({lo}, {hi})")
    return (float(lo), float(hi))


def check_budget(value: Any, name: str) -> int | None:
    """A budget (episodes, steps, a capacity): an int >= 1, or None (unlimited); ValueError
    otherwise (bools refused)."""
    if value is None:
        return None
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name} must be an int >= 1 or None; got {value!r}")
    return int(value)


def check_history(history: Any) -> int:
    """The loop's observation window ``H``: an int >= 0."""
    if not isinstance(history, (int, np.integer)) or isinstance(history, bool) or history < 0:
        raise ValueError(f"history must be an int >= 0 (window of past pairs); got {history!r}")
    return int(history)


def check_layer_widths(name: str, value: Any) -> tuple[int, ...]:
    """Hidden layer widths: a non-empty sequence of ints >= 1 (TypeError for a bare int or a
    non-sequence, ValueError for an empty one or a bad width)."""
    if isinstance(value, (int, np.integer)) or not hasattr(value, "__iter__"):
        raise TypeError(f"{name} must be a sequence of layer widths (ints >= 1); got {value!r}")
    out = tuple(check_int(f"{name}[{i}]", v, 1) for i, v in enumerate(value))
    if not out:
        raise ValueError(f"{name} must name at least one hidden layer; got {value!r}")
    return out


def check_unit_interval_pair(name: str, value: Any) -> tuple[float, float]:
    """A pair ``(low, high)`` in [0, 1] with ``low <= high`` (a band of probabilities)."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a pair (low, high) in [0, 1]; got {value!r}") from None
    lo = check_float(f"{name}[0]", lo, 0.0, 1.0)
    hi = check_float(f"{name}[1]", hi, 0.0, 1.0)
    if lo > hi:
        raise ValueError(f"{name} must have low <= high; got ({lo}, {hi})")
    return (lo, hi)


def renamed_argument(where: str, old: str, old_value: Any, new: str, new_value: Any, *,
                     stacklevel: int = 3) -> Any:
    """The value of an argument renamed from ``old`` to ``new`` (kept one release):
    ``new_value``, or ``old_value`` with a DeprecationWarning (``stacklevel`` counted from
    here: 3 is the caller of the function that calls this) when the old name was given.
    TypeError when both were (pass ``new_value=None`` where the new name has a non-None
    default, which cannot tell "given")."""
    import warnings

    if old_value is None:
        return new_value
    warnings.warn(f"{where}({old}=...) is deprecated; pass {new}", DeprecationWarning,
                  stacklevel=stacklevel)
    if new_value is not None:
        raise TypeError(f"pass {new} or {old} (deprecated), not both")
    return old_value
