"""Tasks a teacher handed out and has not had back yet (Robust PLR, ACCEL, SFL, GoalGAN,
Setter-Solver)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["PendingTasks"]


class PendingTasks:
    """Tasks handed out and not yet given back: ``[(task, tag), ...]`` in issue order.

    :meth:`pop` finds the first entry within ``tol`` of the returned task on every dimension
    (views that pass tasks through a normalised action, such as the AEC env, give them back
    equal up to rounding) and removes it; an unknown task gives None (the teacher then treats
    it as a task it did not propose). At most ``cap`` entries are kept (the oldest are
    dropped).
    """

    def __init__(self, cap: int = 1024, tol: Any = 0.0) -> None:
        self.cap = cap
        self.tol = np.asarray(tol, dtype=np.float64)
        self.items: list[tuple[np.ndarray, list[Any]]] = []

    def push(self, task: np.ndarray, tag: list[Any]) -> None:
        self.items.append((np.array(task, dtype=np.float64), list(tag)))
        if len(self.items) > self.cap:
            del self.items[0]

    def pop(self, task: np.ndarray) -> tuple[list[Any], np.ndarray] | None:
        """``(tag, proposed task)`` of the first matching entry (removed), else None."""
        for i, (t, tag) in enumerate(self.items):
            if np.all(np.abs(t - task) <= self.tol):
                del self.items[i]
                return tag, t
        return None

    def first(self, task: np.ndarray) -> tuple[int, list[Any], np.ndarray] | None:
        """``(index, tag, proposed task)`` of the first matching entry, left in place (its
        ``tag`` may be changed in place: GoalGAN gathers a task's rollouts there), else None."""
        for i, (t, tag) in enumerate(self.items):
            if np.all(np.abs(t - task) <= self.tol):
                return i, tag, t
        return None

    def remove_at(self, i: int) -> None:
        """Drop entry ``i`` (from :meth:`first`)."""
        del self.items[i]

    def __len__(self) -> int:
        return len(self.items)

    def to_plain(self) -> list[Any]:
        return [[t.tolist(), list(tag)] for t, tag in self.items]

    def from_plain(self, items: Any, d: int) -> None:
        out = []
        for t, tag in items:
            arr = np.asarray(t, dtype=np.float64)
            if arr.shape != (d,):
                raise ValueError(f"pending task of shape {arr.shape}, not ({d},)")
            out.append((arr, list(tag)))
        self.items = out
