"""Checks every teacher must pass (used by tests/teachers/).

They are the public :mod:`teacher_student_env.testing` checks (users run them on their own
teachers with ``check_teacher``); this module keeps the names the teacher tests import.
"""

from __future__ import annotations

from teacher_student_env.testing import ProbeStudent as FakeStudent
from teacher_student_env.testing import (
    check_bad_inputs,
    check_batched,
    check_bounds,
    check_copy_guard,
    check_reproducible,
    check_round_trip,
    check_teacher,
)
from teacher_student_env.testing import probe_space as space2d
from teacher_student_env.testing import run_episodes as run

__all__ = [
    "FakeStudent",
    "check_bad_inputs",
    "check_batched",
    "check_bounds",
    "check_copy_guard",
    "check_reproducible",
    "check_round_trip",
    "check_teacher",
    "run",
    "space2d",
]
