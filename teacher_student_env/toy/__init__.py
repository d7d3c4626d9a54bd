"""The n-dimensional toy space of the paper's Appendix A, in one place.

=====================  ===============================================================
module                 what
=====================  ===============================================================
``toy.rules``          the rules: unlock and mastery counts, bounds, the shared helpers
``toy.student``        :class:`ToyStudent`, one simulated student (no RL)
``toy.vector``         :class:`VectorToyStudent`, many students stepped together in numpy
``toy.profiles``       skill profiles (:class:`SkillProfile`, :class:`ProfileDistribution`)
``toy.teacher_env``    :class:`VectorToyTeacherEnv` / :class:`ToyTeacherEnv`, the teacher
                       envs over the toy students (``teacher_student_env/ToyTeacher-v0``)
=====================  ===============================================================

Everything is importable from here (``from teacher_student_env.toy import ToyStudent``); the
teacher envs are imported on first use (they pull the gymnasium views). The old modules
``teacher_student_env.toy_profiles`` and ``teacher_student_env.envs.vector_toy`` still import,
with a DeprecationWarning, for one release.
"""

from __future__ import annotations

from typing import Any

from .profiles import PROFILES, ProfileDistribution, SkillProfile, get_profile, profile_names
from .rules import (
    MASTERED_COUNT,
    MAX_COUNT,
    MAX_CUBES_PER_DIM,
    MAX_IRRELEVANT_DIMS,
    MAX_N_DIMS,
    UNLOCK_COUNT,
)
from .student import ToyStudent
from .vector import DENSE_LIMIT, VectorToyStudent

__all__ = [
    "DENSE_LIMIT",
    "MASTERED_COUNT",
    "MAX_COUNT",
    "MAX_CUBES_PER_DIM",
    "MAX_IRRELEVANT_DIMS",
    "MAX_N_DIMS",
    "PROFILES",
    "UNLOCK_COUNT",
    "ProfileDistribution",
    "SkillProfile",
    "ToyStudent",
    "ToyTeacherEnv",
    "VectorToyStudent",
    "VectorToyTeacherEnv",
    "get_profile",
    "profile_names",
]

_LAZY = {"VectorToyTeacherEnv": "teacher_env", "ToyTeacherEnv": "teacher_env"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
