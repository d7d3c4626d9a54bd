"""teacher_student_env: the Continuous Teacher-Student framework (Portelas et al., CoRL 2019).

Core pieces importable with numpy, scipy and scikit-learn alone; torch, Box2D, pymunk and
ray are imported only by the modules that need them. The three views of the loop
(``TeacherStudentEnv``, ``TeacherEnv``, ``CurriculumWrapper``) are imported lazily.
"""

from typing import Any

from .registration import register_envs
from .spaces import make_task_space
from .student import Student
from .teacher import Teacher

register_envs()

__version__ = "0.1.0"

_LAZY = {
    "TeacherStudentEnv": "teacher_student_env.envs.teacher_student",
    "TeacherEnv": "teacher_student_env.envs.teacher_env",
    "VectorToyTeacherEnv": "teacher_student_env.toy.teacher_env",
    "ToyTeacherEnv": "teacher_student_env.toy.teacher_env",
    "CurriculumWrapper": "teacher_student_env.envs.curriculum",
    "CurriculumVectorEnv": "teacher_student_env.envs.curriculum",
    "TeacherPolicy": "teacher_student_env.envs.teacher_agent",
    "PolicyStudent": "teacher_student_env.envs.policy_student",
    "ToyStudent": "teacher_student_env.toy",
    "VectorToyStudent": "teacher_student_env.toy",
    "LoopConfig": "teacher_student_env.loop",
}

__all__ = [
    "CurriculumVectorEnv",
    "CurriculumWrapper",
    "LoopConfig",
    "PolicyStudent",
    "Student",
    "Teacher",
    "TeacherEnv",
    "TeacherPolicy",
    "TeacherStudentEnv",
    "ToyStudent",
    "ToyTeacherEnv",
    "VectorToyStudent",
    "VectorToyTeacherEnv",
    "__version__",
    "make_task_space",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'teacher_student_env' has no attribute {name!r}")
