"""SFL: Sampling For Learnability (Rutherford et al., 2024, "No Regrets: Investigating and
Improving Regret Approximations for Curriculum Discovery"), for bounded Box task spaces.

The teacher alternates two phases.

* **Probing.** It draws ``n_candidates`` tasks (uniform over the task space) and proposes each
  of them ``n_rollouts`` times (round-robin: every candidate once, then again, ...). These
  are the original's learnability rollouts: played for **evaluation only**
  (:attr:`~teacher_student_env.Teacher.last_task_eval_only` is True; ``train_on_rollouts=
  True`` lets the student learn on them). In this framework the rollouts *are* episodes of
  the loop: the teacher sees each return through :meth:`update`, counts a success when the
  raw return is at least ``success_threshold``, and estimates each candidate's success rate
  ``p`` from its returns. The candidates with the highest learnability ``p (1 - p)`` (the
  ``n_to_save`` best, ties broken by candidate order) replace the buffer.
* **Training.** The next ``update_interval`` tasks train the student: with probability
  ``buffer_ratio`` a task drawn uniformly from the buffer, otherwise a uniform random task (the
  original fills half of its environments from the buffer and half with new random levels).
  Then the next probing round starts.

A probing round ends at the first :meth:`sample_task` after all its rollouts were handed out;
a rollout whose return has not come back by then counts as not played. Returns of tasks the
teacher did not propose in the current round are ignored.

Facts from amacrutherford/sampling-for-learnability: ``sfl/train/jaxnav_sfl.py`` and
``minigrid_sfl.py`` (``get_learnability_set``: success rate per level from a rollout of
``ROLLOUT_STEPS`` steps with resets on the same level, learnability ``p (1 - p)``, the top
``NUM_TO_SAVE`` kept, the training batch split into ``NUM_ENVS_FROM_SAMPLED`` and
``NUM_ENVS_TO_GENERATE``), ``sfl/train/config/jaxnav-sfl.yaml`` (``BATCH_SIZE=1000`` x
``NUM_BATCHES=5`` = 5000 candidates, ``NUM_TO_SAVE=100``, 128 + 128 environments:
``buffer_ratio=0.5``). The number of episodes per candidate there follows from the rollout
length (1000 steps); here it is ``n_rollouts`` (10, our choice). ``update_interval`` counts
the training episodes between rounds: 65,000 by default (our choice), 1.3 times a round's
5000 x 10 rollouts, the original's ratio of training steps between two rounds
(``EVAL_FREQ=50`` updates of 256 environments x 512 steps, ``ippo-jaxnav.yaml``) to probing
steps (5000 levels x 1000 steps).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_float, check_int
from teacher_student_env.teacher import Teacher

from ._pending import PendingTasks

__all__ = ["SFL"]


class SFL(Teacher):
    """Sampling For Learnability (source: amacrutherford/sampling-for-learnability
    sfl/train/jaxnav_sfl.py; defaults from sfl/train/config/jaxnav-sfl.yaml).

    Parameters
    ----------
    task_space: bounded 1-D Box, shape ``(d,)``.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)`` return scaling; ``success_threshold`` is raw and is
        scaled the same way before comparing.
    success_threshold: raw return at or above which an episode is a success. Required.
    n_candidates: candidate tasks per probing round, >= 1 (5000).
    n_rollouts: episodes per candidate, >= 1 (10).
    n_to_save: buffer size, the most learnable candidates kept, in [1, n_candidates] (100).
    buffer_ratio: probability in [0, 1] that a training task comes from the buffer (0.5).
    update_interval: training episodes between probing rounds, >= 1 (65,000).
    train_on_rollouts: let the student learn on the probing rollouts (False).
    """

    name = "sfl"

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        success_threshold: float | None = None,
        n_candidates: int = 5000,
        n_rollouts: int = 10,
        n_to_save: int = 100,
        buffer_ratio: float = 0.5,
        update_interval: int = 65000,
        train_on_rollouts: bool = False,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        if success_threshold is None:
            raise ValueError("SFL needs success_threshold: the raw return at or above which an "
                             "episode counts as a success (its success rates define learnability)")
        self.success_threshold = check_float("success_threshold", success_threshold)
        self.n_candidates = check_int("n_candidates", n_candidates, 1)
        self.n_rollouts = check_int("n_rollouts", n_rollouts, 1)
        self.n_to_save = check_int("n_to_save", n_to_save, 1, self.n_candidates)
        self.buffer_ratio = check_float("buffer_ratio", buffer_ratio, 0.0, 1.0)
        self.update_interval = check_int("update_interval", update_interval, 1)
        if not isinstance(train_on_rollouts, (bool, np.bool_)):
            raise TypeError(f"train_on_rollouts must be a bool; got {type(train_on_rollouts).__name__}")
        self.train_on_rollouts = bool(train_on_rollouts)
        self._thr = float(self.scale_return(self.success_threshold))
        d = self.task_space.shape[0]
        self._span = self.task_space.high - self.task_space.low
        self._candidates = np.zeros((0, d))
        self._successes = np.zeros(0)
        self._played = np.zeros(0)
        self._issued = 0  # rollouts of this round handed out
        self._buffer = np.zeros((0, d))
        self._learnability = np.zeros(0)
        self._train_left = 0
        self._round = 0
        self._pending = PendingTasks(tol=1e-9 * np.maximum(self._span, 1e-12))

    # ------------------------------------------------------------------ phases
    def _start_round(self) -> None:
        d = self._span.shape[0]
        self._candidates = self.task_space.low + self.rng.random((self.n_candidates, d)) * self._span
        self._successes = np.zeros(self.n_candidates)
        self._played = np.zeros(self.n_candidates)
        self._issued = 0
        self._round += 1

    def _finish_round(self) -> None:
        p = np.divide(self._successes, self._played, out=np.zeros_like(self._successes),
                      where=self._played > 0)
        learn = p * (1.0 - p)
        order = np.argsort(-learn, kind="stable")[: self.n_to_save]
        self._buffer = self._candidates[order].copy()
        self._learnability = learn[order].copy()
        self._candidates = np.zeros((0, self._span.shape[0]))
        self._successes = np.zeros(0)
        self._played = np.zeros(0)
        self._train_left = self.update_interval
        self._pending = PendingTasks(tol=1e-9 * np.maximum(self._span, 1e-12))

    @property
    def probing(self) -> bool:
        """Whether the next tasks are probing rollouts (else training tasks)."""
        return self._train_left == 0

    def learnability(self) -> tuple[np.ndarray, np.ndarray]:
        """The buffer: tasks ``(k, d)`` and their learnability ``p (1 - p)`` ``(k,)``."""
        return self._buffer.copy(), self._learnability.copy()

    # ------------------------------------------------------------------ sampling
    def _sample(self) -> np.ndarray:
        if self._train_left == 0 and self._candidates.shape[0] == 0:
            self._start_round()
        if self._train_left == 0 and self._issued >= self.n_candidates * self.n_rollouts:
            self._finish_round()
        if self._train_left > 0:
            self._train_left -= 1
            self._last_eval_only = False
            if self._buffer.shape[0] and self.rng.random() < self.buffer_ratio:
                return self._buffer[int(self.rng.integers(self._buffer.shape[0]))].copy()
            return self.task_space.low + self.rng.random(self._span.shape[0]) * self._span
        i = self._issued % self.n_candidates
        self._issued += 1
        task = self._candidates[i].copy()
        self._pending.push(task, [self._round, i])
        self._last_eval_only = not self.train_on_rollouts
        return task

    # ------------------------------------------------------------------ learning
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        found = self._pending.pop(task)
        if found is None:
            return
        rnd, i = int(found[0][0]), int(found[0][1])
        if rnd != self._round or self._candidates.shape[0] == 0:
            return
        self._played[i] += 1.0
        if episodic_return >= self._thr:
            self._successes[i] += 1.0

    # ------------------------------------------------------------------ introspection
    def snapshot(self) -> dict[str, Any]:
        """``{"kind", "buffer" (k, d), "learnability" (k,), "probing", "round"}``."""
        return {"kind": self.name, "buffer": self._buffer.copy(),
                "learnability": self._learnability.copy(), "probing": bool(self.probing),
                "round": int(self._round)}

    # ------------------------------------------------------------------ state
    _STATE_KEYS = frozenset({"candidates", "successes", "played", "issued", "buffer",
                             "learnability", "train_left", "round", "pending", "last_eval_only"})

    def _get_state(self) -> dict[str, Any]:
        return {
            "candidates": self._candidates.copy(),
            "successes": self._successes.copy(),
            "played": self._played.copy(),
            "issued": int(self._issued),
            "buffer": self._buffer.copy(),
            "learnability": self._learnability.copy(),
            "train_left": int(self._train_left),
            "round": int(self._round),
            "pending": self._pending.to_plain(),
            "last_eval_only": bool(self._last_eval_only),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - self._STATE_KEYS
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self._span.shape[0]

        def rows(key: str, max_rows: int) -> np.ndarray:
            a = np.asarray(state[key], dtype=np.float64)
            a = a.reshape(-1, d) if a.size else np.zeros((0, d))
            if a.shape[0] > max_rows:
                raise ValueError(f"{key} holds {a.shape[0]} tasks, more than {max_rows}")
            if np.any(a < self.task_space.low) or np.any(a > self.task_space.high):
                raise ValueError(f"{key}: tasks outside the task space")
            return a

        cand = rows("candidates", self.n_candidates)
        buf = rows("buffer", self.n_to_save)
        m = cand.shape[0]
        if m not in (0, self.n_candidates):
            raise ValueError(f"candidates must hold 0 or {self.n_candidates} tasks; got {m}")
        succ = np.asarray(state["successes"], dtype=np.float64).reshape(-1)
        played = np.asarray(state["played"], dtype=np.float64).reshape(-1)
        learn = np.asarray(state["learnability"], dtype=np.float64).reshape(-1)
        if succ.shape != (m,) or played.shape != (m,) or np.any(succ > played):
            raise ValueError(f"successes and played must hold {m} counts, successes <= played")
        if learn.shape != (buf.shape[0],):
            raise ValueError(f"learnability must hold {buf.shape[0]} numbers")
        issued, train_left, rnd = (int(state[k]) for k in ("issued", "train_left", "round"))
        if min(issued, train_left, rnd) < 0 or train_left > self.update_interval:
            raise ValueError("issued, train_left and round must be ints >= 0 "
                             "(train_left <= update_interval)")
        pending = PendingTasks(tol=1e-9 * np.maximum(self._span, 1e-12))
        pending.from_plain(state["pending"], d)
        self._candidates, self._successes, self._played = cand, succ, played
        self._buffer, self._learnability = buf, learn
        self._issued, self._train_left, self._round = issued, train_left, rnd
        self._pending = pending
        self._last_eval_only = bool(state["last_eval_only"])
