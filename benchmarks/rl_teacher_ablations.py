"""Observation ablations of ``rl-teacher-mastery`` (issue 30, item 6), as registered teachers.

Importing this module registers three variants of :class:`baselines.rl_teacher.MasteryRLTeacher`
that hide one part of what the policy observes, with the same checkpoint and arguments:

``rl-teacher-mastery-no-budget``
    the budget fraction always reads 0 (the start of the curriculum);
``rl-teacher-mastery-no-returns``
    every return of the window reads the window's mean return (the level stays, which task
    gave which return is gone);
``rl-teacher-mastery-last-4``
    only the newest 4 of the 16 (task, return) pairs are shown;

and one that keeps the observation and changes the policy:

``rl-teacher-mastery-default-checkpoint``
    the shipped default's policy (trained on the toy profiles only, without the mapped
    returns and without calibrated students) behind the same threshold map: what the
    calibrated training adds.

They are benchmark instruments, not teachers to use (so not in ``baselines``). Use them with
``tse bench ... --import benchmarks/rl_teacher_ablations.py`` or by importing the module, e.g.
``python -m benchmarks.rl_teacher_transfer --teachers rl-teacher-mastery-no-budget,...`` (it imports this module for those names).
"""

from __future__ import annotations

import numpy as np

from baselines.registry import register
from baselines.rl_teacher import MasteryRLTeacher

__all__ = ["ABLATIONS", "HiddenBudget", "HiddenReturns", "LastFour"]  # and the checkpoint variant


class HiddenBudget(MasteryRLTeacher):
    """The budget fraction always 0."""

    name = "rl-teacher-mastery-no-budget"

    def observation(self) -> np.ndarray:
        out = super().observation()
        out[self.task_space.shape[0] + 1] = 0.0
        return out


class HiddenReturns(MasteryRLTeacher):
    """Every window return replaced by the window's mean (valid entries)."""

    name = "rl-teacher-mastery-no-returns"

    def observation(self) -> np.ndarray:
        out = super().observation()
        d, h = self.task_space.shape[0], self.window
        rows = out[d + 2:].reshape(h, d + 2)
        valid = rows[:, d + 1] > 0
        if valid.any():
            mean = rows[valid, d].mean()
            rows[valid, d] = mean
            out[d] = mean
        return out


class LastFour(MasteryRLTeacher):
    """Only the newest 4 window entries valid (the older ones zeroed, as before 4 updates)."""

    name = "rl-teacher-mastery-last-4"
    shown = 4

    def observation(self) -> np.ndarray:
        out = super().observation()
        d, h = self.task_space.shape[0], self.window
        rows = out[d + 2:].reshape(h, d + 2)
        rows[: h - self.shown] = 0.0
        return out


#: registry name -> class
ABLATIONS = {cls.name: cls for cls in (HiddenBudget, HiddenReturns, LastFour)}

for _name, _cls in ABLATIONS.items():
    register(_name, _cls, paper="issue 30 ablation (benchmarks/rl_teacher_ablations.py)",
             knowledge=("success_threshold",), extra="torch", overwrite=True)
register("rl-teacher-mastery-default-checkpoint", MasteryRLTeacher, kwargs={"checkpoint": "default"},
         paper="issue 30 ablation (benchmarks/rl_teacher_ablations.py)",
         knowledge=("success_threshold",), extra="torch", overwrite=True)
