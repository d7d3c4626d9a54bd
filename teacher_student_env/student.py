"""The Student protocol: what a teacher-side loop needs from a learner.

Any object with these members is a student: the toy space's ``ToyStudent``, the torchrl
``SACStudent``, or your own. ``TeacherEnv`` and ``run.train`` only use this protocol.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from gymnasium import spaces

__all__ = ["EpisodeValues", "Student", "episode_values_function", "value_function"]


@runtime_checkable
class Student(Protocol):
    """A learner that plays one episode per task.

    Attributes
    ----------
    task_space:
        The bounded Box of tasks it accepts.

    Optional member (not part of the runtime check, so students without it still
    satisfy ``Student``): ``value(tasks) -> np.ndarray`` of shape ``(n,)``, the student's value
    estimate at the initial observation of each task's episode (a critic's estimate of the
    return it expects; no episode is played and no state changes). Teachers that can use it
    (SPDL) take it as a ``value_fn``; :func:`value_function` returns it or None.
    ``SACStudent`` and ``TorchRLStudent`` (with Q networks or a ``value_fn``) implement it.

    Optional units (:mod:`teacher_student_env.units`): ``return_unit``, the unit of the
    returns ``run_episode`` hands back (default ``"undiscounted"``; ``PPOStudent`` with
    ``return_gamma`` says ``"discounted(gamma=...)"``), and ``value_unit``, the unit of
    ``value`` (a critic's estimate is discounted with the student's gamma). The run builder
    declares both to the teacher, which refuses to compare numbers of different units.

    Optional per-step values: ``last_episode_values() -> EpisodeValues``, the rewards and the
    critic's values along the last episode ``run_episode`` played (for scores computed over
    the episode's steps, as dcd's positive value loss: Robust PLR, ACCEL, PLR), or None when
    the student cannot give them (e.g. after a batched ``run_episodes``).
    :func:`episode_values_function` returns the method or None. ``SACStudent``,
    ``PPOStudent`` and ``TorchRLStudent`` (with a critic and a ``gamma``) implement it.
    """

    task_space: spaces.Box

    def run_episode(self, task: np.ndarray) -> float:
        """Play one episode of the environment built from ``task`` while learning; return
        the episodic return (undiscounted sum of rewards)."""
        ...

    def evaluate(self, tasks: np.ndarray) -> np.ndarray:
        """Play one episode per row of ``tasks`` (shape ``(n, d)``) without learning;
        returns shape ``(n,)``. Leaves the student's learning state unchanged."""
        ...

    def state_dict(self) -> dict[str, Any]:
        """The student's state (plain data, plus torch tensors for neural students)."""
        ...

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state written by :meth:`state_dict`."""
        ...


def value_function(student: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    """``student.value`` when the student has a usable value estimate, else None.

    A student without a ``value`` method, or whose ``has_value`` is False (a
    ``TorchRLStudent`` without a critic), has none.
    """
    fn = getattr(student, "value", None)
    if fn is None or not callable(fn) or not getattr(student, "has_value", True):
        return None
    return fn


@dataclass(frozen=True)
class EpisodeValues:
    """The rewards and values along one episode, in the student's own units.

    ``task``: the task played, ``(d,)``. ``rewards``: ``r_0 .. r_{T-1}``, ``(T,)``, T >= 1.
    ``values``: the critic's ``V(s_0) .. V(s_{T-1})``, ``(T,)``, discounted with ``gamma``.
    ``bootstrap``: ``V(s_T)`` when the episode was cut by a time limit, 0.0 when it
    terminated. ``gamma``: the discount in [0, 1] the values are in (the unit
    ``discounted(gamma)``). The values are computed when asked for, with the critic as it is
    then (after the episode; dcd records them during the rollout, with the same networks
    within a PPO rollout).
    """

    task: np.ndarray
    rewards: np.ndarray
    values: np.ndarray
    bootstrap: float
    gamma: float

    def __post_init__(self) -> None:
        r = np.asarray(self.rewards, dtype=np.float64).reshape(-1)
        v = np.asarray(self.values, dtype=np.float64).reshape(-1)
        if r.shape[0] < 1 or v.shape != r.shape:
            raise ValueError(f"EpisodeValues needs T >= 1 rewards and as many values; got "
                             f"{r.shape[0]} rewards and {v.shape[0]} values")
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(v)) and np.isfinite(self.bootstrap)):
            raise ValueError("EpisodeValues: rewards, values and bootstrap must be finite")
        if not 0.0 <= float(self.gamma) <= 1.0:
            raise ValueError(f"EpisodeValues: gamma must be in [0, 1]; got {self.gamma!r}")
        object.__setattr__(self, "rewards", r)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "task", np.asarray(self.task, dtype=np.float64).reshape(-1))
        object.__setattr__(self, "bootstrap", float(self.bootstrap))
        object.__setattr__(self, "gamma", float(self.gamma))

    @property
    def unit(self) -> str:
        """``"discounted(gamma=...)"``: the unit of the values (and of the GAE built on them)."""
        from .units import discounted

        return discounted(self.gamma)


def episode_values_function(student: Any) -> Callable[[], EpisodeValues | None] | None:
    """``student.last_episode_values`` when the student can report per-step values (a
    ``has_episode_values`` member, when present, must be true), else None."""
    fn = getattr(student, "last_episode_values", None)
    if fn is None or not callable(fn) or not getattr(student, "has_episode_values", True):
        return None
    return fn
