"""Deprecated: the skill profiles moved to :mod:`teacher_student_env.toy.profiles` (issue 31).

This module re-exports them for one release and warns when imported.
"""

from __future__ import annotations

import warnings

from .toy.profiles import *
from .toy.profiles import __all__  # noqa: F401

warnings.warn("teacher_student_env.toy_profiles is deprecated: import teacher_student_env.toy.profiles "
              "(or teacher_student_env.toy)", DeprecationWarning, stacklevel=2)
