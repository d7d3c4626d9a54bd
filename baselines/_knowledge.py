"""The expert knowledge of the distribution-following teachers (SPDL, CURROT), declared once.

Both are told where the curriculum starts and ends and what return counts as mastered
(TeachMyAgent's *high* knowledge): ``success_threshold`` (a raw return, in the declared
``success_threshold_unit``), ``initial_distribution`` and ``target_distribution`` (task
distributions, or their dicts). The names and their order are those of
:mod:`teacher_student_env.knowledge`.
"""

from __future__ import annotations

from typing import Any

from gymnasium import spaces

from teacher_student_env.checks import check_float
from teacher_student_env.units import check_unit


class CurriculumKnowledgeMixin:
    """Takes, checks and keeps the three knowledge arguments; the distributions are left to
    the subclass (kept as given in :attr:`_initial_arg` / :attr:`_target_arg`).

    ValueError naming every missing one (with :attr:`knowledge_help`, the subclass's words on
    what they mean to it); ``success_threshold`` must be finite, its unit a declared one.
    """

    #: what the three arguments mean to the subclass (ends the "needs ..." error)
    knowledge_help: str = ""

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        success_threshold: float | None = None,
        initial_distribution: Any = None,
        target_distribution: Any = None,
        success_threshold_unit: str = "undiscounted",
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, **hyperparameters)
        self.success_threshold_unit = check_unit("success_threshold_unit", success_threshold_unit)
        missing = [n for n, v in (("initial_distribution", initial_distribution),
                                  ("target_distribution", target_distribution),
                                  ("success_threshold", success_threshold)) if v is None]
        if missing:
            raise ValueError(f"{type(self).__name__} needs {', '.join(missing)}: {self.knowledge_help}")
        self.success_threshold = check_float("success_threshold", success_threshold)
        self._initial_arg = initial_distribution
        self._target_arg = target_distribution
