"""The paper's baseline teachers, the other teachers of the benchmark, and the teacher registry.

``baselines.make(name, task_space, seed=0, **hyperparameters)`` builds any registered teacher
(``baselines.names()`` lists them; ``baselines.spec(name)`` says what each one is:
its entry point, keyword defaults, source, knowledge and extra). The table of the built-in
ones, generated from their specs, is in the README and ``docs/teachers.md``
(``print(baselines.teacher_table())``). Your own teacher joins them with
``baselines.register(name, MyTeacher)``.

Every teacher class is importable from here (``baselines.ALPGMM``, ``baselines.RobustPLR``,
``baselines.RLTeacher``, ...); they are imported lazily on first attribute access, so
``import baselines`` is cheap and the torch-based ones (GoalGAN, Setter-Solver, the RL
teacher) cost nothing until used. See ``docs/teachers.md``.
"""

from __future__ import annotations

from typing import Any

from .registry import (
    BUILTIN_TEACHERS,
    TeacherRegistry,
    TeacherSpec,
    default_registry,
    make,
    names,
    register,
    spec,
    teacher_class,
    teacher_table,
)

#: class name -> module, for lazy attribute access: every built-in spec's entry point, and the
#: deprecated subclasses that specs replaced (kept for one release; they warn when built)
_CLASSES: dict[str, str] = {
    **{s.class_name: s.module for s in BUILTIN_TEACHERS},
    "ACCEL": "baselines.plr",
}

#: (the classes that need an extra, torch, stay out of ``from baselines import *``; a test
#: checks that this list holds every other class of :data:`_CLASSES`)
__all__ = [
    "ACCEL", "ACL", "ADR", "ALPGMM", "BUILTIN_TEACHERS", "CURROT", "PAIRED", "RIAC", "SFL",
    "SPDL", "VDS", "CellLP", "CovarGMM", "OracleTeacher", "RandomTeacher", "RobustPLR",
    "TargetTeacher", "TeacherRegistry", "TeacherSpec", "default_registry", "make", "names",
    "register", "spec", "teacher_class", "teacher_table",
]


def __getattr__(name: str) -> Any:
    if name in _CLASSES:
        import importlib

        return getattr(importlib.import_module(_CLASSES[name]), name)
    raise AttributeError(f"module 'baselines' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_CLASSES))
