"""Robust Prioritized Level Replay (Jiang et al., NeurIPS 2021, "Replay-Guided Adversarial
Environment Design") and ACCEL (Parker-Holder et al., ICML 2022, "Evolving Curricula with
Regret-Based Environment Design") for bounded Box task spaces.

Every task is either **new** (drawn uniformly from the task space, dcd's domain-randomisation
generator, or from ``new_level_distribution``; with ACCEL also a *mutant* of a replayed task)
or **replayed** from a buffer of scored tasks. Robust PLR trains the student on replayed tasks
only: a new task is played for evaluation only
(:attr:`~teacher_student_env.Teacher.last_task_eval_only` is True), its return scores it, and
it enters the buffer when the buffer has room or when its score is at least the score of the
buffer entry with the lowest replay weight (dcd's ``replay_support`` priority). A replayed
task's new score replaces its old one (``level_replay_alpha = 1``). The original PLR (the
registry's ``"plr"``, :data:`PLR_DEFAULTS`, ``train_on_new=True``) trains on new tasks too.

**Replay decision.** Once the buffer is at least ``rho`` full, a task is replayed with
probability ``min(fill, replay_prob)`` (dcd's default ``proportionate`` schedule) or
``replay_prob`` (``replay_schedule="fixed"``: the original PLR and currot), else new.

**Replay distribution.** ``P = (1 - staleness_coef) P_score + staleness_coef P_stale`` over the
filled entries, with ``P_score(i) ~ rank(i) ** (-1 / temperature)`` (rank 1 = the highest
score; ties broken by buffer order) and ``P_stale(i) ~ staleness(i)`` (dcd's ``power``
transform, temperature 1): the number of replays since entry ``i`` was last replayed (every
replay adds 1 to all entries and sets the replayed one to 0), so an old task comes back.

**Scores** (``score``; :attr:`RobustPLR.score_source` says what the last one used).

* ``"positive_value_loss"`` (default, dcd's): the mean over the episode's steps of
  ``max(0, A_t)``, with ``A_t`` the GAE (``gae_lambda``, 0.9 as dcd's bipedal walker; the
  student's gamma) of the student's per-step rewards and critic values
  (``student.last_episode_values()``, connected by the run builder with
  :meth:`RobustPLR.set_episode_values_fn`; SACStudent, PPOStudent, TorchRLStudent): every
  number in the student's own discounted unit, as in dcd. A student with only
  ``value(tasks)`` gives the initial-state form ``max(0, R - V(s_0))``, allowed only when ``R``
  and ``V`` have one declared unit (:meth:`RobustPLR.compared_units`).
* ``"max_mc"``: ``mean_t max(0, R_max - V(s_t))`` with ``R_max`` the highest discounted return
  seen on the task (currot's form; initial-state form ``max(0, R_max - V(s_0))``).
* ``"learning_progress"``: ``|R - R_prev|``, the CTS paper's absolute learning progress, where
  ``R_prev`` is the previous return of the same buffer entry for a replayed task and the
  return of the nearest buffer entry (Euclidean, first on ties) for a new one (0 while the
  buffer is empty). It needs no critic, and it is not a PLR score: results that use it say so.

A value-based score without the student's values raises a ValueError at the first update
(no silent fallback).

**ACCEL** (``mutation=True``; registered as ``"accel"`` with its own defaults): replayed tasks
are taken in batches of ``edit_batch_size`` (16) and the ``n_edit_levels`` (4) of highest
score in each are mutated (dcd's ``base_levels="easy"``), each with probability
``editor_prob``: ``num_edits`` edits, each on a dimension drawn uniformly, of a direction in
{-1, 0, +1} times ``edit_step`` of that dimension's range (``edit_mode="dcd"``, dcd's
``mutate_level``; ``"gaussian"``: a step of std ``mutation_std`` times the range), clipped to
the bounds. The mutants are evaluated (evaluation only) and enter the buffer like new tasks.
ACCEL's new tasks come from the env's easy distribution where the env declares one (the
walkers' ``teacher_defaults`` ``"accel"``), else uniform.

Facts from facebookresearch/dcd: ``level_replay/level_sampler.py`` (replay decision, rank and
staleness transforms, buffer insertion), ``arguments.py`` (temperature 0.1, alpha 1, the
``proportionate`` schedule, staleness transform ``power``), and the continuous-parameter
(BipedalWalker) configs ``train_scripts/grid_configs/bipedal/bipedal_robust_plr.json``
(``level_replay_prob=0.5``, ``level_replay_rho=0.5``, buffer 1000, ``staleness_coef=0.5``,
``positive_value_loss``, rank) and ``bipedal_accel.json`` (``level_replay_prob=0.9``,
``level_editor_prob=1.0``, ``num_edits=3``); the step size from
``envs/bipedalwalker/adversarial.py`` (``PARAM_MUTATIONS``: steps of 4% of a parameter's
range, e.g. 0.2 of stump heights in [0, 5]).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from gymnasium import spaces

from teacher_student_env.checks import check_choice, check_float, check_int, check_vector
from teacher_student_env.distributions import as_distribution
from teacher_student_env.teacher import Teacher
from teacher_student_env.units import check_unit

from ._pending import PendingTasks
from ._value_fn import ValueFnMixin, discounted_return, positive_value_loss

__all__ = ["ACCEL", "ACCEL_DEFAULTS", "PLR_DEFAULTS", "SCORES", "RobustPLR"]

#: the scores: dcd's two (they need the student's values) and the return-based one
SCORES = ("positive_value_loss", "max_mc", "learning_progress")


class RobustPLR(ValueFnMixin, Teacher):
    """Robust PLR on a Box task space (source: facebookresearch/dcd level_replay/level_sampler.py;
    defaults from train_scripts/grid_configs/bipedal/bipedal_robust_plr.json and arguments.py).

    Parameters
    ----------
    task_space: bounded 1-D Box, shape ``(d,)``.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)`` return scaling (the initial-state and
        ``learning_progress`` scores use the scaled returns and values; the per-step scores are
        in the student's own units, as dcd's).
    new_level_distribution: optional task distribution (or its dict) new tasks are drawn
        from; None: uniform over the task space (dcd's domain-randomisation generator). ACCEL
        takes the env's easy distribution here (``teacher_defaults`` ``"accel"``).
    buffer_size: replay buffer capacity, >= 1 (1000).
    replay_prob: the largest replay probability, in [0, 1] (0.5).
    rho: buffer fill fraction before any replay, in [0, 1] (0.5).
    temperature: rank-prioritisation temperature (PLR's beta), > 0 (0.1).
    staleness_coef: weight of the staleness distribution, in [0, 1] (0.5).
    score: ``"positive_value_loss"`` (dcd's), ``"max_mc"`` (both need the student's values) or
        ``"learning_progress"`` (``|R - R_prev|``, no critic needed; not a PLR score).
    gae_lambda: GAE lambda of the per-step scores, in [0, 1] (0.9: dcd's bipedal walker).
    train_on_new: train the student on new tasks too (False: Robust PLR, new tasks are
        evaluation-only; True: the original PLR).
    replay_schedule: ``"proportionate"`` (dcd: replay with probability ``min(fill,
        replay_prob)``) or ``"fixed"`` (the original PLR and currot: ``replay_prob``).
    mutation: ACCEL's mutation of replayed tasks (False).
    editor_prob: probability in [0, 1] that a chosen replayed task is mutated (1.0).
    num_edits: edits per mutation, >= 1 (3).
    edit_mode: ``"dcd"`` (each edit: a dimension drawn uniformly, a direction in {-1, 0, +1},
        a step of ``edit_step`` times its range; dcd's ``mutate_level``) or ``"gaussian"``
        (a step of std ``mutation_std`` times the range).
    edit_step: the dcd step as a fraction of each dimension's range, > 0, a number or one
        per dimension (0.04: dcd's ``PARAM_MUTATIONS``, 0.2 of stump heights in [0, 5]).
    mutation_std: std of a Gaussian edit as a fraction of the range, > 0 (0.04).
    edit_batch_size, n_edit_levels: the replayed tasks are taken in batches of
        ``edit_batch_size`` (16, dcd's parallel envs) and the ``n_edit_levels`` (4) of highest
        score in each are mutated (dcd's ``base_levels="easy"``: 4 of 16); 1 and 1 mutate
        every replayed task.
    """

    name = "robust-plr"
    #: states written by the deprecated ACCEL subclass load here (the same algorithm)
    state_aliases = ("ACCEL",)

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        seed: int | None = None,
        return_bounds: tuple[float, float] | None = None,
        new_level_distribution: Any = None,
        buffer_size: int = 1000,
        replay_prob: float = 0.5,
        rho: float = 0.5,
        temperature: float = 0.1,
        staleness_coef: float = 0.5,
        score: str = "positive_value_loss",
        gae_lambda: float = 0.9,
        train_on_new: bool = False,
        replay_schedule: str = "proportionate",
        mutation: bool = False,
        editor_prob: float = 1.0,
        num_edits: int = 3,
        edit_mode: str = "dcd",
        edit_step: Any = 0.04,
        mutation_std: float = 0.04,
        edit_batch_size: int = 16,
        n_edit_levels: int = 4,
        **hyperparameters: Any,
    ) -> None:
        super().__init__(task_space, seed=seed, return_bounds=return_bounds, **hyperparameters)
        d = self.task_space.shape[0]
        self.buffer_size = check_int("buffer_size", buffer_size, 1)
        self.replay_prob = check_float("replay_prob", replay_prob, 0.0, 1.0)
        self.rho = check_float("rho", rho, 0.0, 1.0)
        self.temperature = check_float("temperature", temperature, 0.0, lo_open=True)
        self.staleness_coef = check_float("staleness_coef", staleness_coef, 0.0, 1.0)
        self.score = check_choice("score", score, SCORES)
        self.gae_lambda = check_float("gae_lambda", gae_lambda, 0.0, 1.0)
        for name, flag in (("train_on_new", train_on_new), ("mutation", mutation)):
            if not isinstance(flag, (bool, np.bool_)):
                raise TypeError(f"{name} must be a bool; got {type(flag).__name__}")
        self.train_on_new = bool(train_on_new)
        self.replay_schedule = check_choice("replay_schedule", replay_schedule, ("proportionate", "fixed"))
        self.mutation = bool(mutation)
        self.editor_prob = check_float("editor_prob", editor_prob, 0.0, 1.0)
        self.num_edits = check_int("num_edits", num_edits, 1)
        self.edit_mode = check_choice("edit_mode", edit_mode, ("dcd", "gaussian"))
        if np.ndim(edit_step) == 0:
            self.edit_step = check_float("edit_step", edit_step, 0.0, lo_open=True)
            self._edit_step = np.full(d, self.edit_step)
        else:
            steps = check_vector("edit_step", edit_step, d)
            if min(steps) <= 0:
                raise ValueError(f"edit_step must be > 0 in every dimension; got {list(steps)}")
            self.edit_step = list(steps)
            self._edit_step = np.asarray(steps)
        self.mutation_std = check_float("mutation_std", mutation_std, 0.0, lo_open=True)
        self.edit_batch_size = check_int("edit_batch_size", edit_batch_size, 1)
        self.n_edit_levels = check_int("n_edit_levels", n_edit_levels, 1, self.edit_batch_size)
        if new_level_distribution is None:
            self.new_level_distribution = None
            self._init = None
        else:
            self._init = as_distribution(new_level_distribution, self.task_space, "new_level_distribution")
            self.new_level_distribution = self._init.to_dict()
        self._span = self.task_space.high - self.task_space.low
        n = self.buffer_size
        self._tasks = np.zeros((n, d))
        self._scores = np.zeros(n)
        self._staleness = np.zeros(n)
        self._last_return = np.zeros(n)
        self._max_return = np.zeros(n)
        self._size = 0
        self._tol = 1e-9 * np.maximum(self._span, 1e-12)
        self._pending = PendingTasks(tol=self._tol)
        self._mutants: list[list[float]] = []  # ACCEL: mutants waiting to be evaluated
        self._edit_batch: list[list[float]] = []  # ACCEL: replayed [task..., score] of this batch
        self._n_replays = 0
        self._n_new = 0
        self._n_inserted = 0
        self._n_mutants = 0
        self._score_source = "none"
        self.value_fn = None  # see ValueFnMixin
        self.episode_values_fn: Any = None
        self.episode_values_unit: str | None = None

    @property
    def score_source(self) -> str:
        """What the last score used: ``"episode_values"`` (the student's per-step values),
        ``"value_fn"`` (its value at the initial state), ``"returns"`` (``learning_progress``)
        or ``"none"`` (none yet)."""
        return self._score_source

    # ------------------------------------------------------------------ units and values
    def set_episode_values_fn(self, fn: Any, unit: str | None = None) -> None:
        """Use ``fn() -> EpisodeValues`` (``student.last_episode_values``: the rewards and the
        critic's values along the episode just played) for the per-step scores; ``unit``: the
        values' unit (``student.value_unit``), checked against each episode's gamma."""
        if fn is not None and not callable(fn):
            raise ValueError(f"episode_values_fn must be callable or None; got {type(fn).__name__}")
        self.episode_values_fn = fn
        self.episode_values_unit = None if fn is None or unit is None else check_unit("unit", unit)
        self.check_units()

    @property
    def needs_values(self) -> bool:
        """Whether the score needs the student's values (every score but learning progress)."""
        return self.score != "learning_progress"

    def compared_units(self) -> dict[str, str]:
        """The units of the numbers the score compares: ``R`` with ``R_prev``
        (``learning_progress``), the rewards with the values along the episode (the
        per-step scores, one unit by construction: the student's gamma), or ``R`` with
        ``V(s_0)`` (the initial-state score, without per-step values)."""
        if self.score == "learning_progress":
            return {"returns (R, R_prev)": self.returns_unit}
        if self.episode_values_fn is not None:
            unit = self.episode_values_unit
            return {} if unit is None else {"per-step rewards and values (GAE)": unit}
        if self.value_fn is not None:
            return {"returns (R)": self.returns_unit, "values (V(s_0))": self._declared_value_unit()}
        return {}

    def _episode(self, task: np.ndarray) -> Any:
        if self.episode_values_fn is None:
            return None
        ep = self.episode_values_fn()
        if ep is None:
            raise ValueError(
                f"{type(self).__name__}: the student reports no per-step values for this episode "
                "(none played yet, or a batched run_episodes): score each task right after its "
                "run_episode")
        if ep.task.shape != task.shape or np.any(np.abs(ep.task - task) > 1e-6 * np.maximum(self._span, 1e-12)):
            raise ValueError(
                f"{type(self).__name__}: the student's last episode was played on {ep.task.tolist()}, "
                f"not on the task being scored {task.tolist()}: per-step scores need update() "
                "right after each run_episode (batched episodes give no per-step values)")
        if self.episode_values_unit is not None and ep.unit != self.episode_values_unit:
            raise ValueError(f"{type(self).__name__}: the episode's values are {ep.unit}, the "
                             f"declared unit is {self.episode_values_unit}")
        return ep

    # ------------------------------------------------------------------ sampling
    def replay_weights(self) -> np.ndarray:
        """The replay distribution over the filled buffer entries, shape ``(size,)``."""
        m = self._size
        if m == 0:
            return np.zeros(0)
        order = np.argsort(-self._scores[:m], kind="stable")
        ranks = np.empty(m)
        ranks[order] = np.arange(1, m + 1)
        w = ranks ** (-1.0 / self.temperature)
        w /= w.sum()
        if self.staleness_coef > 0:
            s = self._staleness[:m]
            z = s.sum()
            stale = s / z if z > 0 else np.full(m, 1.0 / m)
            w = (1.0 - self.staleness_coef) * w + self.staleness_coef * stale
        return w

    def _new_task(self) -> np.ndarray:
        if self._init is not None:
            return self._init.sample(1, self.rng)[0]
        return self.task_space.low + self.rng.random(self._span.shape[0]) * self._span

    def _sample(self) -> np.ndarray:
        if self._mutants:
            task = np.asarray(self._mutants.pop(0))
            self._pending.push(task, ["new", -1])
            self._last_eval_only = True
            return task
        fill = self._size / self.buffer_size
        p = min(fill, self.replay_prob) if self.replay_schedule == "proportionate" else self.replay_prob
        replay = fill >= self.rho and self._size > 0 and self.rng.random() < p
        if replay:
            w = self.replay_weights()
            i = int(min(np.searchsorted(np.cumsum(w), self.rng.random() * w.sum(), side="right"),
                        self._size - 1))
            if self.staleness_coef > 0:
                self._staleness[: self._size] += 1.0
                self._staleness[i] = 0.0
            self._n_replays += 1
            task = self._tasks[i].copy()
            self._pending.push(task, ["replay", i])
            self._last_eval_only = False
            return task
        task = self._new_task()
        self._n_new += 1
        self._pending.push(task, ["new", -1])
        self._last_eval_only = not self.train_on_new
        return task

    # ------------------------------------------------------------------ learning
    def _score_of(self, task: np.ndarray, r: float, idx: int) -> tuple[float, float]:
        """The task's score and the return to keep for it (in the score's unit)."""
        if self.score == "learning_progress":
            self._score_source = "returns"
            if idx >= 0:
                return abs(r - self._last_return[idx]), r
            if self._size == 0:
                return 0.0, r
            diff = self._tasks[: self._size] - task
            j = int(np.argmin(np.einsum("ij,ij->i", diff, diff)))
            return abs(r - self._last_return[j]), r
        ep = self._episode(task)
        if ep is not None:
            self._score_source = "episode_values"
            ret = discounted_return(ep)
            if self.score == "max_mc":
                best = max(ret, self._max_return[idx]) if idx >= 0 else ret
                return float(np.mean(np.maximum(best - ep.values, 0.0))), ret
            return positive_value_loss(ep, self.gae_lambda), ret
        if self.value_fn is None:
            raise ValueError(
                f"{type(self).__name__}(score={self.score!r}) needs the student's values: connect "
                "them (set_episode_values_fn(student.last_episode_values, unit=...) or "
                "set_value_fn(student.value, unit=...); the run builder does it when the student "
                "has a critic), or pass score='learning_progress' (|R - R_prev|, no critic)")
        self.check_units()
        self._score_source = "value_fn"
        v = float(self._scaled_values(task[None, :])[0])
        if self.score == "max_mc":
            best = max(r, self._max_return[idx]) if idx >= 0 else r
            return max(0.0, best - v), r
        return max(0.0, r - v), r

    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        found = self._pending.pop(task)
        tag, proposed = (None, task) if found is None else found
        idx = int(tag[1]) if tag is not None and tag[0] == "replay" else -1
        if idx >= self._size or (idx >= 0 and not np.array_equal(self._tasks[idx], proposed)):
            idx = -1  # the entry was replaced since the task was handed out
        score, r = self._score_of(task, float(episodic_return), idx)
        if idx >= 0:
            task = proposed  # the buffer's own task (the view may have rounded it)
            self._scores[idx] = score
            self._last_return[idx] = r
            self._max_return[idx] = max(self._max_return[idx], r)
            if self.mutation:
                self._edit_batch.append([*task.tolist(), float(score)])
                if len(self._edit_batch) >= self.edit_batch_size:
                    self._edit_parents()
            return
        self._insert(task, score, r)

    def _edit_parents(self) -> None:
        """Mutate the ``n_edit_levels`` highest-scoring tasks of the full replay batch."""
        batch = np.asarray(self._edit_batch, dtype=np.float64)
        self._edit_batch = []
        order = np.argsort(-batch[:, -1], kind="stable")[: self.n_edit_levels]
        for k in order.tolist():
            if self.rng.random() < self.editor_prob:
                self._mutants.append(self._mutate(batch[k, :-1]).tolist())

    def _insert(self, task: np.ndarray, score: float, r: float) -> None:
        if self._size < self.buffer_size:
            i = self._size
            self._size += 1
        else:
            i = int(np.argmin(self.replay_weights()))
            if self._scores[i] > score:
                return
        self._tasks[i] = task
        self._scores[i] = score
        self._staleness[i] = 0.0
        self._last_return[i] = r
        self._max_return[i] = r
        self._n_inserted += 1

    def _mutate(self, task: np.ndarray) -> np.ndarray:
        out = task.copy()
        d = out.shape[0]
        dims = self.rng.integers(d, size=self.num_edits)
        if self.edit_mode == "dcd":
            steps = (self.rng.integers(0, 3, size=self.num_edits) - 1).astype(np.float64)
            scale = self._edit_step
        else:
            steps = self.rng.normal(0.0, 1.0, size=self.num_edits)
            scale = np.full(d, self.mutation_std)
        for j, z in zip(dims.tolist(), steps.tolist()):
            out[j] += z * scale[j] * self._span[j]
        self._n_mutants += 1
        return np.clip(out, self.task_space.low, self.task_space.high)

    # ------------------------------------------------------------------ introspection
    def buffer(self) -> tuple[np.ndarray, np.ndarray]:
        """The buffer's tasks ``(size, d)`` and scores ``(size,)`` (copies)."""
        return self._tasks[: self._size].copy(), self._scores[: self._size].copy()

    def snapshot(self) -> dict[str, Any]:
        """``{"kind", "tasks" (size, d), "scores" (size,), "weights" (size,), "n_replays",
        "n_new", "n_mutants", "score_source"}``."""
        return {
            "kind": self.name,
            "tasks": self._tasks[: self._size].copy(),
            "scores": self._scores[: self._size].copy(),
            "weights": self.replay_weights(),
            "n_replays": int(self._n_replays),
            "n_new": int(self._n_new),
            "n_mutants": int(self._n_mutants),
            "score_source": self._score_source,
        }

    # ------------------------------------------------------------------ state
    _STATE_KEYS = frozenset({"tasks", "scores", "staleness", "last_return", "max_return",
                             "pending", "mutants", "edit_batch", "counters", "score_source",
                             "last_eval_only"})

    def _get_state(self) -> dict[str, Any]:
        m = self._size
        return {
            "tasks": self._tasks[:m].copy(),
            "scores": self._scores[:m].copy(),
            "staleness": self._staleness[:m].copy(),
            "last_return": self._last_return[:m].copy(),
            "max_return": self._max_return[:m].copy(),
            "pending": self._pending.to_plain(),
            "mutants": [list(t) for t in self._mutants],
            "edit_batch": [list(t) for t in self._edit_batch],
            "counters": [int(self._n_replays), int(self._n_new), int(self._n_inserted),
                         int(self._n_mutants)],
            "score_source": self._score_source,
            "last_eval_only": bool(self._last_eval_only),
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - self._STATE_KEYS
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self.task_space.shape[0]
        tasks = np.asarray(state["tasks"], dtype=np.float64).reshape(-1, d) if len(
            state["tasks"]) else np.zeros((0, d))
        m = tasks.shape[0]
        if m > self.buffer_size:
            raise ValueError(f"buffer of {m} tasks exceeds buffer_size={self.buffer_size}")
        cols = {}
        for key in ("scores", "staleness", "last_return", "max_return"):
            a = np.asarray(state[key], dtype=np.float64).reshape(-1)
            if a.shape != (m,):
                raise ValueError(f"{key} must hold {m} numbers; got {a.shape[0]}")
            cols[key] = a
        if np.any(tasks < self.task_space.low) or np.any(tasks > self.task_space.high):
            raise ValueError("buffer tasks outside the task space")
        pending = PendingTasks(tol=self._tol)
        pending.from_plain(state["pending"], d)
        mutants = [list(map(float, t)) for t in state["mutants"]]
        if any(len(t) != d for t in mutants):
            raise ValueError(f"mutants must have {d} numbers each")
        edit_batch = [list(map(float, t)) for t in state["edit_batch"]]
        if any(len(t) != d + 1 for t in edit_batch) or len(edit_batch) >= self.edit_batch_size:
            raise ValueError(f"edit_batch must hold < {self.edit_batch_size} rows of {d + 1} numbers")
        counters = [int(c) for c in state["counters"]]
        if len(counters) != 4 or min(counters) < 0:
            raise ValueError("counters must be 4 ints >= 0")
        source = check_choice("score_source", state["score_source"],
                              ("none", "value_fn", "returns", "episode_values"))
        n = self.buffer_size
        for key, arr in (("_tasks", np.zeros((n, d))), ("_scores", np.zeros(n)),
                         ("_staleness", np.zeros(n)), ("_last_return", np.zeros(n)),
                         ("_max_return", np.zeros(n))):
            setattr(self, key, arr)
        self._tasks[:m] = tasks
        self._scores[:m] = cols["scores"]
        self._staleness[:m] = cols["staleness"]
        self._last_return[:m] = cols["last_return"]
        self._max_return[:m] = cols["max_return"]
        self._size = m
        self._pending = pending
        self._mutants = mutants
        self._edit_batch = edit_batch
        self._n_replays, self._n_new, self._n_inserted, self._n_mutants = counters
        self._score_source = source
        self._last_eval_only = bool(state["last_eval_only"])


#: The registry's ``"accel"``: ACCEL (Parker-Holder et al., ICML 2022) as keyword defaults over
#: :class:`RobustPLR`: Robust PLR with mutation of replayed tasks (source: facebookresearch/dcd
#: envs/runners/adversarial_runner.py and level_replay/level_sampler.py; defaults from
#: train_scripts/grid_configs/bipedal/bipedal_accel.json: ``replay_prob=0.9``,
#: ``editor_prob=1.0``, ``num_edits=3``; dcd's edits, ``edit_mode="dcd"``). New tasks come from
#: ``new_level_distribution``, the env's easy distribution where it declares one (dcd's
#: ``BipedalWalker-Adversarial-Easy`` generator), else uniform.
#: (``editor_prob``, ``num_edits`` and ``edit_mode`` are already Robust PLR's defaults.)
ACCEL_DEFAULTS: dict[str, Any] = {"mutation": True, "replay_prob": 0.9}


class ACCEL(RobustPLR):
    """Deprecated: ``baselines.make("accel", space)`` builds ACCEL, a spec over
    :class:`RobustPLR` with :data:`ACCEL_DEFAULTS`. This subclass (same defaults, same
    results) is kept for one release and warns when built."""

    name = "accel"

    def __init__(self, task_space: spaces.Box, **hyperparameters: Any) -> None:
        warnings.warn("baselines.ACCEL is deprecated: use baselines.make('accel', task_space, ...), "
                      "a spec over RobustPLR", DeprecationWarning, stacklevel=2)
        super().__init__(task_space, **{**ACCEL_DEFAULTS, **hyperparameters})


#: The registry's ``"plr"``: the original Prioritized Level Replay (Jiang, Grefenstette and
#: Rocktaschel, ICML 2021) as keyword defaults over :class:`RobustPLR`: new tasks are trained
#: on, a replay with fixed probability, currot's point-mass settings (``PLR_REPLAY_RATE=0.85``,
#: ``PLR_BUFFER_SIZE=100``, ``PLR_BETA=0.45``, ``PLR_RHO=0.15``: beta is the temperature,
#: rho the staleness weight; currot replays as soon as the buffer holds a task).
PLR_DEFAULTS: dict[str, Any] = {"train_on_new": True, "replay_schedule": "fixed",
                                "replay_prob": 0.85, "buffer_size": 100, "temperature": 0.45,
                                "staleness_coef": 0.15, "rho": 0.0}
