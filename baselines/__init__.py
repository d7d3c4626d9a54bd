"""The paper's baseline teachers and the teacher registry.

==============  ======================================  =========================
name            class                                   paper
==============  ======================================  =========================
``random``      :class:`baselines.RandomTeacher`        Sec. 4.2 "Random"
``oracle``      :class:`baselines.OracleTeacher`        Sec. 4.2, App. B, Alg. 2
``riac``        :class:`baselines.RIAC`                 Sec. 4.1, App. B
``covar-gmm``   :class:`baselines.CovarGMM`             Sec. 4.1, App. B
``alp-gmm``     :class:`baselines.ALPGMM`               Sec. 4.1, Alg. 1
``adr``         :class:`baselines.ADR`                  TeachMyAgent (OpenAI 2019)
``spdl``        :class:`baselines.SPDL`                 Klink et al. (self-paced)
``target``      :class:`baselines.TargetTeacher`        the target distribution ("Default")
``currot``      :class:`baselines.CURROT`               Klink et al. 2022 (optimal transport)
``robust-plr``  :class:`baselines.RobustPLR`            Jiang et al. 2021 (robust level replay)
``plr``         spec over :class:`baselines.RobustPLR`  Jiang et al. 2021 (level replay)
``accel``       :class:`baselines.ACCEL`                Parker-Holder et al. 2022
``sfl``         :class:`baselines.SFL`                  Rutherford et al. 2024
``cell-lp``     :class:`baselines.CellLP`               a reference LP bandit over cells
==============  ======================================  =========================

TeachMyAgent's neural teachers (torch; ``baselines.GoalGAN``, ``baselines.SetterSolver``,
registered as ``goal-gan`` and ``setter-solver``) are imported only when used.

``baselines.make(name, task_space, seed=0, **hyperparameters)`` builds any of them, or a teacher
registered with ``baselines.register(name, cls)``. The teacher classes are imported lazily on
first attribute access, so ``import baselines`` is cheap. See ``docs/teachers.md``.
"""

from __future__ import annotations

from typing import Any

from .registry import TeacherRegistry, default_registry, make, names, register, teacher_class

__all__ = [
    "ACCEL",
    "ADR",
    "ALPGMM",
    "CURROT",
    "RIAC",
    "SFL",
    "SPDL",
    "CellLP",
    "CovarGMM",
    "OracleTeacher",
    "RandomTeacher",
    "RobustPLR",
    "TargetTeacher",
    "TeacherRegistry",
    "default_registry",
    "make",
    "names",
    "register",
    "teacher_class",
]

_LAZY = {
    "RandomTeacher": "baselines.random_teacher",
    "OracleTeacher": "baselines.oracle",
    "RIAC": "baselines.riac",
    "CovarGMM": "baselines.covar_gmm",
    "ALPGMM": "baselines.alp_gmm",
    "CellLP": "baselines.cell_lp",
    "ADR": "baselines.adr",
    "SPDL": "baselines.spdl",
    "TargetTeacher": "baselines.target_teacher",
    "CURROT": "baselines.currot",
    "RobustPLR": "baselines.plr",
    "ACCEL": "baselines.plr",
    "SFL": "baselines.sfl",
    "GoalGAN": "baselines.goal_gan",  # torch
    "SetterSolver": "baselines.setter_solver",  # torch
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'baselines' has no attribute {name!r}")
