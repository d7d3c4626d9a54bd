"""The Student protocol: what a teacher-side loop needs from a learner.

Any object with these members is a student: the toy space's ``ToyStudent``, the torchrl
``SACStudent``, or your own. ``TeacherEnv`` and ``run.train`` only use this protocol.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from gymnasium import spaces

__all__ = ["Student"]


@runtime_checkable
class Student(Protocol):
    """A learner that plays one episode per task.

    Attributes
    ----------
    task_space:
        The bounded Box of tasks it accepts.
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
