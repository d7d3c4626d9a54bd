"""Helpers of tests/run/test_run.py and tests/commands/test_cli.py: a scripted student and a small teacher.

Run as a script (``python tests/_run_helpers.py OUT_DIR TOTAL_STEPS``) it trains the scripted
pair slowly, so that a test can kill it with SIGKILL mid-run.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np

from teacher_student_env import Teacher, make_task_space
from teacher_student_env.serialization import rng_from_state, rng_state

SPACE = make_task_space([0.0, 0.0], [1.0, 1.0], names=["difficulty", "noise"])


class ScriptedStudent:
    """Return ``300 * skill * (1 - task[0])`` plus noise; skill grows by 0.01 per episode.

    Episodes count ``length`` steps. ``evaluate`` is noise-free and leaves the state alone.
    """

    def __init__(self, seed: int = 0, length: int = 7, sleep: float = 0.0) -> None:
        self.task_space = SPACE
        self.rng = np.random.default_rng(seed)
        self.skill = 0.0
        self.length = length
        self.sleep = sleep
        self.last_episode_length = 0
        self.n_eval_calls = 0

    def run_episode(self, task: Any) -> float:
        if self.sleep:
            time.sleep(self.sleep)
        r = 300.0 * self.skill * (1.0 - float(task[0])) + float(self.rng.normal())
        self.skill = min(1.0, self.skill + 0.01)
        self.last_episode_length = self.length
        return r

    def evaluate(self, tasks: Any) -> np.ndarray:
        self.n_eval_calls += 1
        return 300.0 * self.skill * (1.0 - np.asarray(tasks)[:, 0])

    def state_dict(self) -> dict[str, Any]:
        return {"skill": self.skill, "rng": rng_state(self.rng),
                "last": getattr(self, "last_episode_length", 0), "weights": np.arange(3.0) * self.skill}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or "skill" not in state:
            raise ValueError("not a ScriptedStudent state")
        self.skill = float(state["skill"])
        self.rng = rng_from_state(state["rng"])
        self.last_episode_length = int(state["last"])


class MeanTeacher(Teacher):
    """Uniform tasks; keeps the running sum of (scaled) returns as learned state."""

    name = "mean-teacher"

    def __init__(self, task_space, *, seed=None, return_bounds=None):
        super().__init__(task_space, seed=seed, return_bounds=return_bounds)
        self.total = 0.0

    def _sample(self) -> np.ndarray:
        return self.rng.uniform(self.task_space.low, self.task_space.high)

    def _update(self, task, r) -> None:
        self.total += r

    def _get_state(self) -> dict[str, Any]:
        return {"total": self.total}

    def _set_state(self, state: dict[str, Any]) -> None:
        self.total = float(state["total"])


def scripted(total_steps: int, sleep: float = 0.0, **kw: Any):
    """The scripted pair as a Run: evaluations every 70 steps on a 3x3 grid, checkpoints
    every 35."""
    from teacher_student_env.evaluation import TestSet
    from teacher_student_env.run import Run

    kw = {"eval_every": 70, "checkpoint_every": 35, "test_set": TestSet.grid(SPACE, per_dim=3),
          "seed": 0, **kw}
    return Run.from_objects(MeanTeacher(SPACE, seed=1), ScriptedStudent(seed=2, sleep=sleep),
                            total_steps=total_steps, **kw)


def slow_run(out_dir: str, total_steps: int, resume: bool = False, sleep: float = 0.0) -> None:
    from teacher_student_env.run import train

    train(scripted(total_steps, sleep=sleep), out_dir, resume=resume, progress=False)


if __name__ == "__main__":
    slow_run(sys.argv[1], int(sys.argv[2]), sleep=float(sys.argv[3]))
