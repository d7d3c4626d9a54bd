"""Units of the numbers a teacher compares: returns, values, thresholds, regrets.

Every such number is either **undiscounted** (a plain sum of rewards: what
``Student.run_episode`` returns by default, the walkers' success threshold of 230) or
**discounted** with some gamma (a critic's value, a ``return_gamma`` return, currot's
delta of 4.0 on the point mass). A unit is a plain string:

>>> UNDISCOUNTED
'undiscounted'
>>> discounted(0.95)
'discounted(gamma=0.95)'
>>> check_unit("success_threshold_unit", "discounted(gamma=0.99)")
'discounted(gamma=0.99)'
>>> check_same_unit("SPDL", {"values": discounted(0.99), "success_threshold": UNDISCOUNTED})
Traceback (most recent call last):
    ...
ValueError: SPDL compares values (discounted(gamma=0.99)) with success_threshold (undiscounted): ...

The rule (``docs/architecture.md``, "Units"): each value-using teacher declares the unit of
every quantity it compares (``compared_units()``), and mixing two units raises, naming both;
nothing is ever converted. Students declare theirs through optional members read by
:func:`return_unit` and :func:`value_unit`.
"""

from __future__ import annotations

import re
from typing import Any

__all__ = ["UNDISCOUNTED", "check_same_unit", "check_unit", "discounted", "gamma_of",
           "return_unit", "value_unit"]

UNDISCOUNTED = "undiscounted"
_DISC = re.compile(r"^discounted\(gamma=([0-9.eE+-]+)\)$")


def discounted(gamma: float) -> str:
    """The unit of a sum of rewards discounted with ``gamma`` in [0, 1]."""
    from .checks import check_float

    g = check_float("gamma", gamma, 0.0, 1.0)
    return f"discounted(gamma={g:g})"


def check_unit(name: str, unit: Any) -> str:
    """``unit`` if it is ``"undiscounted"`` or ``"discounted(gamma=g)"`` with g in [0, 1]
    (TypeError for a non-string, ValueError naming ``name`` otherwise). A discounted unit is
    returned in its canonical spelling."""
    if not isinstance(unit, str):
        raise TypeError(f"{name} must be a unit string ('undiscounted' or "
                        f"'discounted(gamma=g)'); got {unit!r}")
    if unit == UNDISCOUNTED:
        return unit
    m = _DISC.match(unit.replace(" ", ""))
    if m is None:
        raise ValueError(f"{name} must be 'undiscounted' or 'discounted(gamma=g)' with g in "
                         f"[0, 1]; got {unit!r}")
    try:
        g = float(m.group(1))
    except ValueError:
        raise ValueError(f"{name}: bad gamma in {unit!r}") from None
    if not 0.0 <= g <= 1.0:
        raise ValueError(f"{name} must have gamma in [0, 1]; got {unit!r}")
    return discounted(g)


def gamma_of(unit: str) -> float | None:
    """The gamma of a discounted unit, None for ``"undiscounted"``."""
    unit = check_unit("unit", unit)
    m = _DISC.match(unit)
    return None if m is None else float(m.group(1))


def check_same_unit(owner: str, quantities: dict[str, str]) -> str | None:
    """The one unit of ``quantities`` (``{name: unit}``; None when empty). ValueError naming
    the first two quantities whose units differ: ``owner`` compares them, and a discounted
    number is never compared with an undiscounted one (nor two gammas)."""
    first: tuple[str, str] | None = None
    for name, unit in quantities.items():
        u = check_unit(f"unit of {name}", unit)
        if first is None:
            first = (name, u)
        elif u != first[1]:
            raise ValueError(
                f"{owner} compares {first[0]} ({first[1]}) with {name} ({u}): one is not in "
                "the other's unit, and units are never converted. Declare the quantities in one "
                "unit (e.g. a threshold in the values' unit, or the observed returns instead of "
                "the critic's values)")
    return None if first is None else first[1]


def return_unit(student: Any) -> str:
    """The unit of the returns ``student.run_episode`` hands back: its ``return_unit``
    member when it has one, else ``"undiscounted"`` (the Student protocol's default)."""
    unit = getattr(student, "return_unit", None)
    return UNDISCOUNTED if unit is None else check_unit("return_unit", unit)


def value_unit(student: Any) -> str | None:
    """The unit of ``student.value``'s estimates (its ``value_unit`` member), None when the
    student declares none (then a teacher cannot compare its values with anything)."""
    unit = getattr(student, "value_unit", None)
    return None if unit is None else check_unit("value_unit", unit)
