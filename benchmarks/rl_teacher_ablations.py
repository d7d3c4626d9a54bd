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

and variants that keep the observation and change the policy or its share of search tasks
(the teacher's defaults are the shipped default's policy behind the map, with a search share
that follows the window: 50 % while under a quarter of the window's returns read as a cube
being learned, else 20 %, ``random_task_ratio="adaptive"``; since session 15 half of the search
tasks are drawn from the env's ``target_distribution``, ``target_search_share=0.5``). Every
variant below recorded before that searched uniformly and pins ``target_search_share=0``
(:data:`UNIFORM_SEARCH`), so its recorded rows stay reproducible; on the held-out layouts,
which tell teachers no target, all search is uniform anyway:

``rl-teacher-mastery-trained-checkpoint``
    the checkpoint trained on mapped returns over the profiles and calibrated students
    (``checkpoint="mastery"``), with the same adaptive share: what the calibrated training adds;
``rl-teacher-mastery-fixed-0.25``
    a fixed 25 % (the defaults of commit 27d5335, chosen on the validation pool): what the
    adaptive share adds;
``rl-teacher-mastery-ratio-0.5``
    a fixed 50 %, the share the checkpoints were trained with;
``rl-teacher-mastery-adaptive``
    the adaptive share named explicitly, searching uniformly (the defaults of sessions 12-14);
``rl-teacher-mastery-uniform-search``
    the current defaults with every search task uniform (``target_search_share=0``): what the
    target adds (the same teacher as ``-adaptive``);
``rl-teacher-mastery-target-search`` / ``rl-teacher-mastery-target-half-search``
    every / half of the search tasks from the target (the probe of session 15; the half is the
    defaults since);
``rl-teacher-mastery-no-policy``
    no policy: every task is a search task, a quarter of them from the target (about the share
    of target tasks the defaults play), the rest uniform: what the policy adds to the target;
``rl-teacher-mastery-floor-0.25`` / ``rl-teacher-mastery-floor-0.5``
    the adaptive share with a failure floor (``failure_quantile`` 0.25 / 0.5): below the
    success threshold the map starts at that quantile of the failed returns so far, so a
    failure that shows nothing learned reads 0 (candidates after the point-mass runs, whose
    failed returns are bimodal: about 0.5-0.9 and 3-3.8 discounted, threshold 4);
``rl-teacher-mastery-floor-0.5-linear``
    ``-floor-0.5`` without the clip (``clip_below_floor=False``): a failure below the floor
    reads negative, on the line through the floor and the threshold (session 14: the clip, not
    the floor, is what broke ``noisy``);
``rl-teacher-mastery-initial-floor``
    the adaptive share with a failure floor at the median of the student's *first*
    :attr:`InitialFloor.initial_failures` (100) failed returns, frozen after: what an untrained
    student gets reads 0 and stays the reference (a candidate of session 14, clipped as
    ``-floor-0.5``; it lost ``noisy`` as that one does, since the clip, not the floor's level,
    is what breaks it);
``rl-teacher-mastery-trained`` / ``rl-teacher-mastery-default-checkpoint``
    the trained checkpoint / the default's, both at a fixed 0.5: the teacher's first defaults
    and the earlier ablation (their rows in ``benchmarks/RESULTS.md`` stay reproducible).

They are benchmark instruments, not teachers to use (so not in ``baselines``). Use them with
``tse bench ... --import benchmarks/rl_teacher_ablations.py`` or by importing the module, e.g.
``python -m benchmarks.rl_teacher_transfer --teachers rl-teacher-mastery-no-budget,...`` (it imports this module for those names).
"""

from __future__ import annotations

import numpy as np

from baselines.registry import register
from baselines.rl_teacher import ADAPTIVE_SHARE, MasteryRLTeacher

__all__ = ["ABLATIONS", "POLICY_VARIANTS", "UNIFORM_SEARCH", "HiddenBudget", "HiddenReturns", "InitialFloor", "LastFour"]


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


class InitialFloor(MasteryRLTeacher):
    """The failure floor counted over the first :attr:`initial_failures` failed returns only
    (registered with ``failure_quantile=0.5``): later failures still read through it but no
    longer move it. The counts stay the state's ``failure_counts`` (so a restore continues
    exactly): counting stops once they hold ``initial_failures``."""

    name = "rl-teacher-mastery-initial-floor"
    initial_failures = 100

    def _count_failures(self, failed: np.ndarray) -> None:
        room = max(self.initial_failures - int(self._failure_counts.sum()), 0)
        super()._count_failures(failed[:room])


#: registry name -> class
ABLATIONS = {cls.name: cls for cls in (HiddenBudget, HiddenReturns, LastFour)}

for _name, _cls in ABLATIONS.items():
    register(_name, _cls, paper="issue 30 ablation (benchmarks/rl_teacher_ablations.py)",
             knowledge=("success_threshold", "target_distribution"), extra="torch", overwrite=True)
#: registry name -> keyword arguments of the policy variants
#: (the rows recorded under these names searched uniformly: each pins ``target_search_share=0``,
#: so the runs stay reproducible now that the teacher is told the env's target)
UNIFORM_SEARCH: dict[str, object] = {"target_search_share": 0.0}
POLICY_VARIANTS: dict[str, dict[str, object]] = {
    "rl-teacher-mastery-trained-checkpoint": {**UNIFORM_SEARCH, "checkpoint": "mastery"},
    "rl-teacher-mastery-fixed-0.25": {**UNIFORM_SEARCH, "random_task_ratio": 0.25},
    "rl-teacher-mastery-ratio-0.5": {**UNIFORM_SEARCH, "random_task_ratio": 0.5},
    "rl-teacher-mastery-adaptive": {**UNIFORM_SEARCH, "random_task_ratio": ADAPTIVE_SHARE},
    "rl-teacher-mastery-floor-0.25": {**UNIFORM_SEARCH, "random_task_ratio": ADAPTIVE_SHARE, "failure_quantile": 0.25},
    "rl-teacher-mastery-floor-0.5": {**UNIFORM_SEARCH, "random_task_ratio": ADAPTIVE_SHARE, "failure_quantile": 0.5},
    "rl-teacher-mastery-floor-0.5-linear": {**UNIFORM_SEARCH, "random_task_ratio": ADAPTIVE_SHARE, "failure_quantile": 0.5,
                                            "clip_below_floor": False},
    "rl-teacher-mastery-trained": {**UNIFORM_SEARCH, "checkpoint": "mastery", "random_task_ratio": 0.5},
    "rl-teacher-mastery-default-checkpoint": {**UNIFORM_SEARCH, "checkpoint": "default", "random_task_ratio": 0.5},
    # session 15: the search share and the target (the defaults: half of it from the target)
    "rl-teacher-mastery-uniform-search": dict(UNIFORM_SEARCH),
    "rl-teacher-mastery-target-search": {"target_search_share": 1.0},
    "rl-teacher-mastery-target-half-search": {"target_search_share": 0.5},
    "rl-teacher-mastery-no-policy": {"random_task_ratio": 1.0, "target_search_share": 0.25},
}
register(InitialFloor.name, InitialFloor, kwargs={**UNIFORM_SEARCH, "random_task_ratio": ADAPTIVE_SHARE,
                                                  "failure_quantile": 0.5},
         paper="issue 30 candidate (benchmarks/rl_teacher_ablations.py)",
         knowledge=("success_threshold", "target_distribution"), extra="torch", overwrite=True)
for _name, _kwargs in POLICY_VARIANTS.items():
    register(_name, MasteryRLTeacher, kwargs=_kwargs,
             paper="issue 30 ablation (benchmarks/rl_teacher_ablations.py)",
             knowledge=("success_threshold", "target_distribution"), extra="torch", overwrite=True)
