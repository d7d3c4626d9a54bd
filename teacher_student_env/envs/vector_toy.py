"""Deprecated: the toy teacher envs moved to :mod:`teacher_student_env.toy.teacher_env` (issue 31).

This module re-exports them for one release and warns when imported.
"""

from __future__ import annotations

import warnings

from ..toy.teacher_env import *
from ..toy.teacher_env import __all__  # noqa: F401

warnings.warn("teacher_student_env.envs.vector_toy is deprecated: import teacher_student_env.toy "
              "(VectorToyTeacherEnv, ToyTeacherEnv) or teacher_student_env.toy.teacher_env",
              DeprecationWarning, stacklevel=2)
