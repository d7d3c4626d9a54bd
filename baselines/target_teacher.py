"""Target: tasks drawn from the target distribution itself (the curriculum literature's
"Default" condition: no curriculum, train directly on the tasks to be solved; Klink et al.)."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.distributions import as_distribution
from teacher_student_env.teacher import Teacher

__all__ = ["TargetTeacher"]


class TargetTeacher(Teacher):
    """Samples every task from ``target_distribution``; ignores returns.

    Parameters
    ----------
    task_space: bounded 1-D Box.
    seed: seed of the teacher's generator.
    return_bounds: accepted for a uniform interface (returns are ignored).
    target_distribution: a task distribution (:mod:`teacher_student_env.distributions`) or
        its dict; required (envs declare theirs, e.g. PointMassGate's two narrow gates).
    """

    name = "target"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        target_distribution: Any = None,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        if target_distribution is None:
            raise ValueError("TargetTeacher needs target_distribution (a task distribution or its "
                             "dict; envs declare theirs in teacher_defaults)")
        self._dist = as_distribution(target_distribution, self.task_space, "target_distribution")
        self.target_distribution = self._dist.to_dict()

    def _sample(self) -> np.ndarray:
        return self._dist.sample(1, self.rng)[0]

    def _sample_many(self, n: int) -> np.ndarray:
        return self._dist.sample(n, self.rng)

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        """Nothing to learn."""

    def sampling_horizon(self) -> int | None:
        """The distribution never changes: ``None``."""
        return None

    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "target", "distribution": dict, "n_updates": int}``, plus the mixture's
        ``means``/``covariances``/``weights`` when it is one (drawn by ``tse plot``)."""
        out: dict[str, Any] = {"kind": self.name, "distribution": self.target_distribution,
                               "n_updates": int(self.n_updates)}
        for key in ("means", "covariances", "weights"):
            if key in self.target_distribution:
                out[key] = self.target_distribution[key]
        return out
