"""Teachers that compare returns, values and thresholds: declared units, the student's value
estimate (``student.value``) and its per-step values (``student.last_episode_values``).

The rule (:mod:`teacher_student_env.units`): every quantity a teacher compares has one
declared unit, ``"undiscounted"`` or ``"discounted(gamma=g)"``; :meth:`UnitsMixin.compared_units`
lists them and mixing two raises a ValueError naming both. The run builder declares the
student's units (:meth:`UnitsMixin.declare_units`, :meth:`ValueFnMixin.set_value_fn`'s
``unit``); the connections are callables and units, not part of the teacher's state: set them
again after restoring.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from teacher_student_env.units import UNDISCOUNTED, check_same_unit, check_unit


class UnitsMixin:
    """``declare_units(returns=...)``, :meth:`compared_units` and the check of the rule."""

    #: the unit of the returns ``update`` receives (the Student protocol's default)
    returns_unit: str = UNDISCOUNTED

    def declare_units(self, *, returns: str | None = None, check: bool = True) -> None:
        """Declare the unit of the returns ``update`` will receive (the student's
        ``return_unit``; the run builder calls this). ValueError when the teacher would then
        compare quantities of different units (``check=False``: checked later, once the values
        are connected too)."""
        if returns is not None:
            self.returns_unit = check_unit("returns", returns)
        if check:
            self.check_units()

    def compared_units(self) -> dict[str, str]:
        """``{quantity: unit}`` of every number this teacher compares (none by default)."""
        return {}

    def check_units(self) -> str | None:
        """The one unit of :meth:`compared_units`; ValueError naming two that differ."""
        return check_same_unit(type(self).__name__, self.compared_units())

    #: set once :meth:`check_units_once` has passed (per instance)
    _units_checked: bool = False

    def check_units_once(self) -> None:
        """:meth:`check_units` on the first call (a teacher's first update, when the run
        builder has declared the returns' unit), nothing after it passed."""
        if not self._units_checked:
            self.check_units()
            self._units_checked = True


class ValueFnMixin(UnitsMixin):
    """``set_value_fn(fn, unit=...)`` and the checked call of ``fn``, shared by SPDL and the
    PLR family.

    ``value_fn`` is an optional ``f(tasks (n, d)) -> values (n,)``, e.g. ``student.value``,
    in the unit ``value_unit`` (a critic's value is discounted with the student's gamma).
    """

    value_fn: Callable[[np.ndarray], Any] | None = None
    value_unit: str | None = None

    def set_value_fn(self, fn: Callable[[np.ndarray], Any] | None, unit: str | None = None) -> None:
        """Use ``fn(tasks) -> values`` (e.g. ``student.value``) in the unit ``unit``
        (``"undiscounted"`` or ``"discounted(gamma=g)"``; required with a function, since the
        teacher compares the values with returns or a threshold). ValueError when the teacher
        would compare numbers of different units."""
        if fn is not None and not callable(fn):
            raise ValueError(f"value_fn must be callable or None; got {type(fn).__name__}")
        if fn is not None and unit is None:
            raise ValueError(
                f"{type(self).__name__}.set_value_fn needs unit=...: the unit of the values "
                "('undiscounted' or 'discounted(gamma=g)'; a critic's is discounted with the "
                "student's gamma, student.value_unit)")
        old = (self.value_fn, self.value_unit)
        self.value_fn = fn
        self.value_unit = None if fn is None else check_unit("unit", unit)
        try:
            self.check_units()
        except ValueError:
            self.value_fn, self.value_unit = old
            raise

    def _declared_value_unit(self) -> str:
        """``value_unit``; ValueError when a value function was set without one (assigned to
        ``value_fn`` directly instead of through :meth:`set_value_fn`)."""
        if self.value_unit is None:
            raise ValueError(
                f"{type(self).__name__} has a value_fn without a declared unit: connect it with "
                "set_value_fn(fn, unit=...) ('undiscounted' or 'discounted(gamma=g)')")
        return self.value_unit

    def _scaled_values(self, tasks: np.ndarray) -> np.ndarray:
        """``value_fn(tasks)`` as ``(n,)`` float64 after ``return_bounds`` scaling; ValueError
        unless it gives one finite value per task."""
        assert self.value_fn is not None
        raw = np.asarray(self.value_fn(tasks.copy()), dtype=np.float64).reshape(-1)
        if raw.shape != (tasks.shape[0],) or not np.all(np.isfinite(raw)):
            raise ValueError(f"value_fn must return one finite value per task ({tasks.shape[0]}); "
                             f"got {raw!r}")
        return np.asarray(self.scale_return(raw), dtype=np.float64)  # type: ignore[attr-defined]


def gae(rewards: np.ndarray, values: np.ndarray, bootstrap: float, gamma: float,
        lam: float) -> np.ndarray:
    """Generalised advantage estimates ``A_t`` over one episode, ``(T,)``: ``delta_t = r_t +
    gamma V(s_{t+1}) - V(s_t)`` (``V(s_T)`` = ``bootstrap``), ``A_t = delta_t + gamma lam
    A_{t+1}``. All in the values' unit (discounted with ``gamma``)."""
    r = np.asarray(rewards, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    nxt = np.append(v[1:], float(bootstrap))
    delta = r + gamma * nxt - v
    out = np.empty_like(delta)
    acc = 0.0
    for t in range(delta.shape[0] - 1, -1, -1):
        acc = delta[t] + gamma * lam * acc
        out[t] = acc
    return out


def positive_value_loss(ep: Any, lam: float) -> float:
    """dcd's positive value loss of one episode: the mean over its steps of ``max(0, A_t)``,
    the GAE with the episode's gamma and ``lam`` (``ep``: an
    :class:`~teacher_student_env.student.EpisodeValues`), in the values' unit."""
    adv = gae(ep.rewards, ep.values, ep.bootstrap, ep.gamma, lam)
    return float(np.mean(np.maximum(adv, 0.0)))


def discounted_return(ep: Any) -> float:
    """``sum_t gamma^t r_t`` of one episode, in the values' unit."""
    g = ep.gamma ** np.arange(ep.rewards.shape[0])
    return float(np.sum(g * ep.rewards))
