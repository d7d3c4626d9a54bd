"""What callbacks see: :class:`RunContext` (the run's objects and counters, ``emit``) and
:class:`EpisodeRecord` (one training episode)."""

from __future__ import annotations

import inspect
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import check_real, check_reals
from ..evaluation import TestSet
from ..serialization import to_plain
from .builder import Run
from .files import episode_steps
from .spec import RunSpec

__all__ = ["EVENTS", "EpisodeRecord", "RunContext"]

EVENTS = ("on_run_start", "on_episode_end", "on_evaluation_start", "on_evaluation",
          "on_checkpoint", "on_run_end")


@dataclass(frozen=True)
class EpisodeRecord:
    """One training episode: ``task`` (float64, shape ``(d,)``), its ``episodic_return``
    (raw), ``length`` (steps counted), the counters after it (``episode``, ``step``), its
    ``duration`` (s) and ``time`` (s since the run started, resumes included), and whether
    the teacher marked it for evaluation only (``eval_only``: played without learning)."""

    episode: int
    step: int
    task: np.ndarray
    episodic_return: float
    length: int
    duration: float
    time: float
    eval_only: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The ``episodes.jsonl`` line."""
        return {"episode": self.episode, "step": self.step, "task": [float(v) for v in self.task],
                "return": self.episodic_return, "length": self.length, "duration": self.duration,
                "time": self.time, "eval_only": self.eval_only}


def play_without_learning(student: Any, task: np.ndarray) -> tuple[float, int]:
    """An evaluation-only episode (the teacher's ``last_task_eval_only``): ``(return, steps)``.

    ``student.run_episode(task, learn=False)`` when the student takes ``learn`` (the torchrl
    and SAC students: an exploring episode that stores nothing and takes no gradient step; the
    toy student), with its ``last_episode_length`` as the steps; otherwise one
    ``student.evaluate`` episode, counted as one step (its length is not reported). The steps
    count towards the run's budget: evaluation costs environment steps, as in the original.
    """
    try:
        accepts = "learn" in inspect.signature(student.run_episode).parameters
    except (TypeError, ValueError):
        accepts = False
    who = type(student).__name__
    if accepts:
        return (check_real(f"{who}.run_episode's return", student.run_episode(task, learn=False)),
                episode_steps(student))
    warnings.warn(
        f"{type(student).__name__}.run_episode takes no learn=...: evaluation-only tasks are "
        "played with student.evaluate and each counts as ONE step of the budget; add a "
        "learn keyword to run_episode for exact step counts", RuntimeWarning, stacklevel=2)
    return float(check_reals(f"{who}.evaluate's returns", student.evaluate(task[None, :]), 1)[0]), 1


class RunContext:
    """What callbacks see: the run's objects, counters and :meth:`emit`."""

    def __init__(self, run: Run, out_dir: Path, run_id: str, callbacks: list[Any]) -> None:
        self.run = run
        self.spec: RunSpec = run.spec
        self.teacher = run.teacher
        self.student = run.student
        self.test_set: TestSet | None = run.test_set
        self.threshold = float(run.threshold)
        self.out_dir = out_dir
        self.run_id = run_id
        self.callbacks = callbacks
        self.total_steps = run.spec.total_steps
        self.steps = 0
        self.episodes = 0
        self.training_episodes = 0  # episodes the student learned from (not eval-only)
        self.last_evaluation: dict[str, Any] | None = None
        self._elapsed0 = 0.0
        self._t0 = time.perf_counter()

    def elapsed(self) -> float:
        """Seconds of training so far, earlier sessions of a resumed run included."""
        return self._elapsed0 + (time.perf_counter() - self._t0)

    def emit(self, event: str, *args: Any) -> None:
        """Call ``event`` on every callback (``on_run_end`` in reverse order)."""
        if event not in EVENTS:
            raise ValueError(f"unknown event {event!r}; events: {list(EVENTS)}")
        cbs = reversed(self.callbacks) if event == "on_run_end" else self.callbacks
        for cb in list(cbs):
            getattr(cb, event)(self, *args)

    def callback_states(self) -> dict[str, Any]:
        """``{name: state}`` of every callback whose ``state_dict()`` is not None."""
        out = {}
        for cb in self.callbacks:
            state = cb.state_dict()
            if state is not None:
                out[cb.name] = to_plain(state)
        return out

    def restore(self, loop_state: dict[str, Any]) -> None:
        """Counters and callback states from a checkpoint's loop state; a callback whose
        state does not load gives a ValueError naming it (``callbacks.<name>: ...``)."""
        self.steps = int(loop_state["steps"])
        self.episodes = int(loop_state["episodes"])
        # older checkpoints lack the count: assume training happened (no false warning)
        self.training_episodes = int(loop_state.get("training_episodes", self.episodes))
        self._elapsed0 = float(loop_state.get("elapsed", 0.0))
        self._t0 = time.perf_counter()
        states = loop_state.get("callbacks", {})
        for cb in self.callbacks:
            if cb.name in states:
                try:
                    cb.load_state_dict(states[cb.name])
                except (KeyError, IndexError, TypeError, ValueError, OverflowError) as exc:
                    what = f"the field {exc} is missing" if isinstance(exc, KeyError) else str(exc)
                    raise ValueError(f"state.callbacks.{cb.name}: {what}") from None

    def play_episode(self) -> EpisodeRecord:
        """One turn of the loop: the teacher picks, the student plays, the teacher learns."""
        t_ep = time.perf_counter()
        task = self.teacher.sample_task()
        eval_only = bool(getattr(self.teacher, "last_task_eval_only", False))
        if eval_only:
            ret, length = play_without_learning(self.student, task)
        else:
            # no coercion: "1.5", True, np.bool_ are refused, naming the student
            ret = check_real(f"{type(self.student).__name__}.run_episode's return",
                             self.student.run_episode(task))
            length = episode_steps(self.student)
        self.teacher.update(task, ret)
        self.steps += length
        self.episodes += 1
        self.training_episodes += not eval_only
        return EpisodeRecord(self.episodes, self.steps, np.asarray(task, dtype=np.float64), ret,
                             length, time.perf_counter() - t_ep, self.elapsed(), eval_only)
