"""Environments: the parametric-env contract, the small PointMassReach and PointMassGate envs, and the three
views of the teacher-student loop (``TeacherStudentEnv``, ``TeacherEnv``, ``CurriculumWrapper``).

Names are imported lazily so that ``import teacher_student_env.envs`` stays cheap and never
pulls an optional dependency.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "CurriculumVectorEnv",
    "CurriculumWrapper",
    "ParametricEnv",
    "PointMassGateEnv",
    "PointMassGateVectorEnv",
    "PointMassReachEnv",
    "PolicyStudent",
    "TeacherEnv",
    "TeacherPolicy",
    "TeacherStudentEnv",
    "ToyTeacherEnv",
    "VectorToyTeacherEnv",
]

_WHERE = {
    "ParametricEnv": "parametric",
    "PointMassReachEnv": "point_mass",
    "PointMassGateEnv": "point_mass_gate",
    "PointMassGateVectorEnv": "point_mass_gate_vector",
    "TeacherStudentEnv": "teacher_student",
    "TeacherEnv": "teacher_env",
    "VectorToyTeacherEnv": ".toy.teacher_env",
    "ToyTeacherEnv": ".toy.teacher_env",
    "CurriculumWrapper": "curriculum",
    "CurriculumVectorEnv": "curriculum",
    "TeacherPolicy": "teacher_agent",
    "PolicyStudent": "policy_student",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        module = importlib.import_module(f".{_WHERE[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
