"""Random: tasks uniform in the task space (paper, Sec. 4.2 "Random Task Curriculum")."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.teacher import Teacher

__all__ = ["RandomTeacher"]


class RandomTeacher(Teacher):
    """Uniform sampling in the box ``[low, high]``; ignores returns.

    Parameters
    ----------
    task_space: bounded 1-D Box.
    seed: seed of the teacher's generator.
    return_bounds: accepted for a uniform interface (returns are ignored).
    """

    name = "random"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        self._low = self.task_space.low.astype(np.float64)
        self._span = (self.task_space.high - self.task_space.low).astype(np.float64)

    def _sample(self) -> np.ndarray:
        return self._low + self.rng.random(self._low.shape[0]) * self._span

    def _sample_many(self, n: int) -> np.ndarray:
        return self._low + self.rng.random((n, self._low.shape[0])) * self._span

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        """Nothing to learn."""

    def sampling_horizon(self) -> int | None:
        """The distribution never changes: ``None``."""
        return None

    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "random", "low": [...], "high": [...], "n_updates": int}``."""
        return {
            "kind": self.name,
            "low": self.task_space.low.copy(),
            "high": self.task_space.high.copy(),
            "n_updates": int(self.n_updates),
        }
