"""``teacher_student_env.testing.check_teacher``: it passes on well-behaved teachers (every
registered one, and the documented example) and fails, naming the check, on broken ones."""

from __future__ import annotations

import numpy as np
import pytest

import baselines
from teacher_student_env.teacher import Teacher
from teacher_student_env.testing import check_copy_guard, check_teacher
from teacher_student_env.toy import ToyStudent


class StepTeacher(Teacher):
    """The example of docs/teachers.md: widens a box from the low corner on successes."""

    name = "step"

    def __init__(self, task_space, *, seed=None, return_bounds=None, step: float = 0.1, **kw):
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **kw)
        if not 0 < step <= 1:
            raise ValueError(f"step must be in (0, 1]; got {step}")
        self.step = step
        self.level = 0.0

    def _sample(self):
        lo, hi = self.task_space.low, self.task_space.high
        return lo + self.rng.random(lo.shape) * (hi - lo) * max(self.level, self.step)

    def _update(self, task, r):
        self.level = min(1.0, self.level + self.step * (r > 0.5))

    def _get_state(self):
        return {"level": self.level}

    def _set_state(self, state):
        if set(state) != {"level"}:
            raise ValueError(f"StepTeacher's state holds exactly 'level'; got {sorted(state)}")
        self.level = float(state["level"])


class GlobalRandomTeacher(StepTeacher):
    """Draws from numpy's global generator: not reproducible from its seed."""

    def _sample(self):
        lo, hi = self.task_space.low, self.task_space.high
        return lo + np.random.random(lo.shape) * (hi - lo)


class ForgetfulTeacher(StepTeacher):
    """Leaves its level out of the state: a restored copy does not continue the run."""

    def _get_state(self):
        return {}

    def _set_state(self, state):
        pass


class UnguardedTeacher(StepTeacher):
    """Switches the process guard off: a copy in a worker would learn without a word."""

    def _check_process(self):
        pass


def test_the_documented_example_passes():
    check_teacher(StepTeacher)


@pytest.mark.parametrize(
    "cls, check",
    [
        (GlobalRandomTeacher, "check_reproducible"),
        (ForgetfulTeacher, "check_round_trip"),
        (UnguardedTeacher, "check_copy_guard"),
    ],
)
def test_broken_teachers_fail_naming_the_check(cls, check):
    with pytest.raises(AssertionError, match=check):
        check_teacher(cls)


def test_arguments_are_validated():
    with pytest.raises(ValueError, match="n_episodes"):
        check_teacher(StepTeacher, n_episodes=10)
    with pytest.raises(TypeError, match="make_teacher"):
        check_teacher("random")


class _Antagonist:
    """PAIRED's second student here: a deterministic return per task, one step an episode."""

    last_episode_length = 1

    def run_episode(self, task):
        return float(np.clip(np.sum(task), 0.0, 1.0))


def _with_toy_knowledge(name):
    def make(space, seed=None, **kw):
        t = baselines.make(name, space, seed=seed, knowledge=ToyStudent.teacher_defaults(space), **kw)
        if callable(getattr(t, "set_antagonist", None)):  # PAIRED plays each task twice
            t.set_antagonist(_Antagonist())
        return t

    return make


@pytest.mark.parametrize("name", baselines.names())
def test_every_registered_teacher_guards_its_copies(name):
    """Each registered teacher, copied into another process, refuses to sample or learn there
    until claimed (the contract tests of each teacher cover the other checks)."""
    check_copy_guard(_with_toy_knowledge(name), n=20)


@pytest.mark.parametrize("name", ["random", "alp-gmm", "covar-gmm", "riac"])
def test_check_teacher_passes_on_the_papers_teachers(name):
    check_teacher(_with_toy_knowledge(name), n_episodes=300)


def test_the_docs_example_and_its_check_run_as_written(tmp_path, monkeypatch):
    """docs/teachers.md: the own-teacher snippet, then the checker snippet on it."""
    import re
    import runpy
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "teachers.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    own = next(b for b in blocks if "class MyTeacher" in b)
    check = next(b for b in blocks if "check_teacher(MyTeacher)" in b)
    registry = baselines.TeacherRegistry()  # keep the process-wide table untouched
    monkeypatch.setattr(baselines, "register", registry.register)
    script = tmp_path / "mine.py"
    script.write_text(own + "\n" + check)
    runpy.run_path(str(script))
