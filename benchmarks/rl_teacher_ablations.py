"""Observation ablations of ``rl-teacher-mastery`` (issue 30, item 6), as registered teachers.

Importing this module registers variants of :class:`baselines.rl_teacher.MasteryRLTeacher`
that hide one part of what the policy observes, with the same checkpoint and arguments:

``rl-teacher-mastery-no-budget``
    the budget fraction always reads 0 (the start of the curriculum);
``rl-teacher-mastery-no-returns``
    every return of the window reads the window's mean return (the level stays, which task
    gave which return is gone);
``rl-teacher-mastery-last-4``
    only the newest 4 of the 16 (task, return) pairs are shown;

one that makes the share of uniform tasks follow the window:

``rl-teacher-mastery-adaptive``
    0.5 while under a quarter of the window's returns read as a cube being learned, else 0.2
    (a candidate default, :class:`AdaptiveShare`);

and four that keep the observation and change the policy or its share of uniform tasks
(the teacher's defaults are the shipped default's policy behind the map, 25 % uniform tasks):

``rl-teacher-mastery-trained-checkpoint``
    the checkpoint trained on mapped returns over the profiles and calibrated students
    (``checkpoint="mastery"``), at the same 25 %: what the calibrated training adds;
``rl-teacher-mastery-ratio-0.5``
    the defaults with the share the checkpoints were trained with, 0.5;
``rl-teacher-mastery-trained`` / ``rl-teacher-mastery-default-checkpoint``
    the trained checkpoint / the default's, both at 0.5: the teacher's earlier defaults and
    the earlier ablation (their rows in ``benchmarks/RESULTS.md`` stay reproducible).

They are benchmark instruments, not teachers to use (so not in ``baselines``). Use them with
``tse bench ... --import benchmarks/rl_teacher_ablations.py`` or by importing the module, e.g.
``python -m benchmarks.rl_teacher_transfer --teachers rl-teacher-mastery-no-budget,...`` (it imports this module for those names).
"""

from __future__ import annotations

import numpy as np

from baselines.registry import register
from baselines.rl_teacher import MASTERY_LEVEL, MasteryRLTeacher

__all__ = ["ABLATIONS", "POLICY_VARIANTS", "AdaptiveShare", "HiddenBudget", "HiddenReturns", "LastFour"]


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


class AdaptiveShare(MasteryRLTeacher):
    """A share of uniform tasks that follows the window: ``search_share`` (0.5) while fewer than
    ``learning_fraction`` (a quarter) of the window's returns read as a cube being learned (in
    (0, 0.765) after the map), else ``exploit_share`` (0.2). A candidate for the teacher's
    default (issue 30: the fixed 0.25 loses rugged and disguised to Random), not yet validated
    on the pool nor recorded on the point mass."""

    name = "rl-teacher-mastery-adaptive"
    search_share, exploit_share, learning_fraction = 0.5, 0.2, 0.25

    def _uniform_share(self) -> float:
        r = self._hist_returns
        learning = float(((r > 0.0) & (r < MASTERY_LEVEL)).mean()) if r.size else 0.0
        return self.search_share if learning < self.learning_fraction else self.exploit_share


#: registry name -> class
ABLATIONS = {cls.name: cls for cls in (HiddenBudget, HiddenReturns, LastFour, AdaptiveShare)}

for _name, _cls in ABLATIONS.items():
    register(_name, _cls, paper="issue 30 ablation (benchmarks/rl_teacher_ablations.py)",
             knowledge=("success_threshold",), extra="torch", overwrite=True)
#: registry name -> keyword arguments of the policy variants
POLICY_VARIANTS: dict[str, dict[str, object]] = {
    "rl-teacher-mastery-trained-checkpoint": {"checkpoint": "mastery"},
    "rl-teacher-mastery-ratio-0.5": {"random_task_ratio": 0.5},
    "rl-teacher-mastery-trained": {"checkpoint": "mastery", "random_task_ratio": 0.5},
    "rl-teacher-mastery-default-checkpoint": {"checkpoint": "default", "random_task_ratio": 0.5},
}
for _name, _kwargs in POLICY_VARIANTS.items():
    register(_name, MasteryRLTeacher, kwargs=_kwargs,
             paper="issue 30 ablation (benchmarks/rl_teacher_ablations.py)",
             knowledge=("success_threshold",), extra="torch", overwrite=True)
