"""Parsing of command-line values shared by the subcommands (``NAME=VALUE`` parameters,
counts such as ``2e6``, task bounds). Turning a spec into objects is
:func:`teacher_student_env.run.build_run`'s job, and only its."""

from __future__ import annotations

import json
from typing import Any

from ..checks import check_real_array


def parse_value(text: str) -> Any:
    """A command-line value: JSON when it parses (``256``, ``1e-3``, ``[64, 64]``, ``null``,
    ``true``), else the string itself."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_params(items: list[str] | None, flag: str) -> dict[str, Any]:
    """``["fit_rate=100", "n_components=[2,10]"]`` -> ``{"fit_rate": 100, ...}``."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{flag} takes NAME=VALUE; got {item!r}")
        out[key.strip().replace("-", "_")] = parse_value(value)
    return out


def parse_count(text: str, flag: str) -> int:
    """``"2e6"`` or ``"2000000"`` -> 2000000 (a positive whole number)."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{flag} must be a number such as 2e6; got {text!r}") from None
    if not value.is_integer() or value < 1:
        raise ValueError(f"{flag} must be a whole number >= 1; got {text!r}")
    return int(value)


def parse_bounds(text: str | None) -> list[list[float]] | None:
    """``--task-bounds``: JSON ``[[0, 4], [0, 6]]`` or ``0:4,0:6``; None stays None."""
    if text is None:
        return None
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        try:
            value = [[float(x) for x in pair.split(":")] for pair in text.split(",")]
        except ValueError:
            raise ValueError(
                f"--task-bounds must look like '[[0, 4], [0, 6]]' or '0:4,0:6'; got {text!r}"
            ) from None
    # JSON strings or bools ([["0", "4"]]) are refused, not parsed: TypeError
    arr = check_real_array("--task-bounds", value)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"--task-bounds must be [low, high] pairs; got {text!r}")
    return arr.tolist()
