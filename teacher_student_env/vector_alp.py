"""Deprecated: :class:`VectorNearestALP` moved to :mod:`teacher_student_env.alp.vector` (issue 31).

This module re-exports it for one release and warns when imported.
"""

from __future__ import annotations

import warnings

from .alp.vector import *
from .alp.vector import __all__  # noqa: F401

warnings.warn("teacher_student_env.vector_alp is deprecated: import teacher_student_env.alp "
              "(VectorNearestALP) or teacher_student_env.alp.vector", DeprecationWarning, stacklevel=2)
