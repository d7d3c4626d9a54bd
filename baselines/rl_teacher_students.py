"""Non-toy student families for training the RL teacher: calibrated models and your own.

:class:`StudentGroup` is the training group of :mod:`baselines.rl_teacher_training` for any
vectorised student that follows :class:`VectorStudent`: ``num_students`` rows split into
blocks of ``block_size`` students built together (one call of the family's factory: one
parameter draw, one seed) that share a teacher-episode budget. When a block's budget is used
up it is replaced by a fresh block from the factory, so each teacher episode is a new
student. The policy sees the same observation as on the toy (the last ``window`` tasks
normalised to [-1, 1], returns mapped from ``return_bounds`` onto [0, 1], the budget
fraction), and the teacher's reward is the change of the student's competence (``"competence"``:
percentage points of :meth:`VectorStudent.competence`, as the toy's change of % mastered) or
its mapped return (``"return"``).

The calibrated family draws each block's parameters around a base
(:func:`draw_calibrated_params`), so that a teacher trained on it meets students that learn
faster or slower, transfer further or less, and find other regions easy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from gymnasium import spaces

from teacher_student_env.calibrated import (
    POINT_MASS_GATE_FIT,
    CalibratedParams,
    VectorCalibratedStudent,
)
from teacher_student_env.loop import VectorCTSLoop
from teacher_student_env.serialization import rng_from_state, rng_state
from teacher_student_env.spaces import denormalise_task

__all__ = [
    "CalibratedBlock",
    "StudentGroup",
    "VectorStudent",
    "draw_calibrated_params",
    "make_calibrated_block",
    "policy_actions",
]


@runtime_checkable
class VectorStudent(Protocol):
    """What a user's vectorised student provides to train an RL teacher on it.

    ``task_space``: a bounded ``gymnasium.spaces.Box`` of shape ``(d,)``.
    ``num_students``: ``B``, the rows stepped together.
    ``run_episodes_batch(tasks)``: row ``b`` plays ``tasks[b]`` (``(B, d)`` float, inside the
    box) and learns; returns the ``(B,)`` raw episodic returns.
    ``return_bounds`` (attribute, or the family's ``return_bounds``): ``(lo, hi)`` of the raw
    returns, mapped onto [0, 1] for the policy.
    ``competence()`` (for the ``"competence"`` reward): ``(B,)`` in [0, 1], how much of the
    task space each row masters (the teacher is rewarded for raising it).
    ``state_dict()`` / ``load_state_dict(state)`` (for checkpoints and exact resume): plain
    data (dicts, lists, numbers, strings, numpy arrays).
    The factory is called as ``factory(num_students=B, seed=int, **params)`` and must give
    the same student for the same arguments.
    """

    task_space: spaces.Box
    num_students: int

    def run_episodes_batch(self, tasks: np.ndarray) -> np.ndarray: ...


def policy_actions(actions: np.ndarray, d: int, rng: np.random.Generator,
                   random_task_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """A training group's actions ``(B, d)`` in [-1, 1]^d from the policy's ``(B, d)``, or
    ``(B, d + 1)`` with its search switch (last entry > 0: a uniform task instead), with a
    ``random_task_ratio`` share of rows also replaced by uniform tasks (as RLTeacher does).
    Returns ``(actions, explored)``: ``explored`` marks the rows the ratio replaced (the PPO
    loss leaves them out; the switch's rows are the policy's choice and stay in)."""
    a = np.array(actions, dtype=np.float64)
    B = a.shape[0]
    if a.shape[1] == d + 1:
        search = a[:, d] > 0.0
        a = a[:, :d]
    else:
        search = np.zeros(B, dtype=bool)
    explored = np.zeros(B, dtype=bool)
    if random_task_ratio > 0.0:
        explored = rng.random(B) < random_task_ratio
        search = search | explored
    if search.any():
        a[search] = rng.uniform(-1.0, 1.0, (int(search.sum()), d))
    return a, explored


def _log_factor(rng: np.random.Generator, spread: float, factor: float) -> float:
    return math.exp(rng.uniform(-1.0, 1.0) * spread * math.log(factor))


def draw_calibrated_params(rng: np.random.Generator, base: CalibratedParams | None, n_dims: int,
                           spread: float = 1.0) -> CalibratedParams:
    """One calibrated student's parameters drawn around ``base`` (None: the point-mass fit).

    With ``spread = s``: learning rate and forgetting times a log-uniform factor within
    ``3**±s``; floor, transfer width and noise within ``2**±s`` (clipped to their bounds);
    offset ``+ U(-2s, 2s)``; every dimension's easiness and curvature ``+ N(0, (3s)^2)``
    (the base's values when it has ``n_dims`` of them, else zeros). The return range, unit
    and episode length stay the base's. ``s = 0`` gives the base itself (for ``n_dims``).
    """
    base = POINT_MASS_GATE_FIT if base is None else base
    ease = base.easiness if len(base.easiness) == n_dims else (0.0,) * n_dims
    curv = base.curvature if len(base.curvature) == n_dims else (0.0,) * n_dims
    if spread == 0.0:
        return CalibratedParams(**{**base.to_dict(), "easiness": ease, "curvature": curv})
    d = base.to_dict()
    d["learning_rate"] = min(1.0, base.learning_rate * _log_factor(rng, spread, 3.0))
    d["forgetting"] = min(1.0, base.forgetting * _log_factor(rng, spread, 3.0))
    d["floor"] = min(1.0, base.floor * _log_factor(rng, spread, 2.0))
    d["transfer_width"] = float(np.clip(base.transfer_width * _log_factor(rng, spread, 2.0), 1e-3, 10.0))
    d["noise"] = base.noise * _log_factor(rng, spread, 2.0)
    d["offset"] = float(np.clip(base.offset + rng.uniform(-2.0, 2.0) * spread, -50.0, 50.0))
    d["easiness"] = tuple(float(np.clip(e + rng.normal(0.0, 3.0 * spread), -100, 100)) for e in ease)
    d["curvature"] = tuple(float(np.clip(c + rng.normal(0.0, 3.0 * spread), -100, 100)) for c in curv)
    return CalibratedParams.from_dict(d)


class CalibratedBlock:
    """``num_students`` calibrated students of one parameter set, as a :class:`VectorStudent`
    on the unit box ``[0, 1]^d`` (``competence``: the mean competence over the anchors)."""

    def __init__(self, params: CalibratedParams, *, num_students: int, seed: int,
                 max_anchors: int = 256, success_threshold: float | None = None) -> None:
        d = len(params.easiness)
        self.task_space = spaces.Box(0.0, 1.0, shape=(d,), dtype=np.float64)
        self.student = VectorCalibratedStudent(self.task_space, params, num_students=num_students,
                                               seed=seed, max_anchors=max_anchors)
        self.num_students = int(num_students)
        self.params = self.student.params
        self.return_bounds = (self.params.return_low, self.params.return_high)
        self.success_threshold = success_threshold
        self._success_competence = None
        if success_threshold is not None:
            lo, hi = self.return_bounds
            self._success_competence = (float(success_threshold) - lo) / (hi - lo)

    def run_episodes_batch(self, tasks: np.ndarray) -> np.ndarray:
        return self.student.run_episodes_batch(tasks)

    def competence(self) -> np.ndarray:
        """``(B,)`` in [0, 1]: the mean competence over the anchors, or with a
        ``success_threshold`` the share of anchors whose expected return reaches it."""
        grid = self.student.competence_grid
        if self._success_competence is None:
            return grid.mean(axis=1)
        return (grid >= self._success_competence).mean(axis=1)

    def state_dict(self) -> dict[str, Any]:
        return self.student.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.student.load_state_dict(state)


def make_calibrated_block(*, num_students: int, seed: int, base: dict[str, Any] | None = None,
                          n_dims: int = 2, spread: float = 1.0,
                          success_threshold: float | None = None) -> CalibratedBlock:
    """The calibrated family's factory: parameters drawn with ``np.random.default_rng(seed)``
    around ``base`` (a :class:`CalibratedParams` dict; None or empty: the point-mass fit);
    ``success_threshold`` (raw return) makes ``competence()`` the share reaching it."""
    rng = np.random.default_rng(seed)
    params = draw_calibrated_params(rng, CalibratedParams.from_dict(base) if base else None,
                                    n_dims, spread)
    return CalibratedBlock(params, num_students=num_students, seed=int(rng.integers(2**62)),
                           success_threshold=success_threshold)


class StudentGroup:
    """``num_students`` rows of a vectorised-student family, in blocks (see the module docstring).

    Same interface as :class:`~baselines.rl_teacher_training.ToyTrainingGroup`: :meth:`obs`,
    :meth:`step` -> ``(reward, done)``, ``finished`` (``(episode reward, final competence
    %, budget)`` of finished teacher episodes), ``explored``, ``B``, ``d``, and
    :meth:`state_dict` / :meth:`load_state_dict` for exact resume.
    """

    def __init__(
        self,
        factory: Callable[..., Any],
        *,
        num_students: int,
        block_size: int,
        window: int,
        budget_range: tuple[int, int],
        reward: str,
        rng: np.random.Generator,
        return_bounds: tuple[float, float] | None = None,
        random_task_ratio: float = 0.0,
        stagger: bool = True,
        name: str = "student",
        success_threshold: float | None = None,
    ) -> None:
        if reward not in ("competence", "return"):
            raise ValueError(f'{name}: reward must be "competence" or "return"; got {reward!r}')
        self.B, self.block_size = int(num_students), int(block_size)
        if self.B % self.block_size:
            raise ValueError(f"{name}: block_size={block_size} must divide num_students={num_students}")
        self.n_blocks = self.B // self.block_size
        self.factory, self.name = factory, name
        self.window = int(window)
        self.budget_range = (int(budget_range[0]), int(budget_range[1]))
        self.reward, self.rng = reward, rng
        self.random_task_ratio = float(random_task_ratio)
        self._bounds_given = return_bounds
        self.seeds = np.zeros(self.n_blocks, dtype=np.int64)
        self.blocks: list[Any] = [None] * self.n_blocks
        for j in range(self.n_blocks):
            self._build(j, int(self.rng.integers(2**62)))
        first = self.blocks[0]
        self.task_space = first.task_space
        self.d = int(self.task_space.shape[0])
        lo, hi = self.return_bounds
        self.loop = VectorCTSLoop(self.B, self.task_space, capacity=self.budget_range[1],
                                  teacher_reward="return", history=self.window,
                                  return_bounds=(lo, hi))
        # return_map "mastery": the policy sees returns mapped so that the threshold reads 0.765
        self.success_threshold = None if success_threshold is None else float(success_threshold)
        if self.success_threshold is not None and not lo < self.success_threshold < hi:
            raise ValueError(f"{name}: success_threshold={self.success_threshold:g} must lie "
                             f"strictly inside the return bounds ({lo:g}, {hi:g})")
        self.explored = np.zeros(self.B, dtype=bool)
        self.episode_return = np.zeros(self.B)
        self.finished: list[tuple[float, float, int]] = []
        budgets = self._budgets(self.n_blocks)
        if stagger:
            budgets = np.maximum(1, (budgets * self.rng.uniform(0.1, 1.0, self.n_blocks)).astype(np.int64))
        self.loop.reset(None, np.repeat(budgets, self.block_size))
        self.competence = self._competence()

    # ------------------------------------------------------------------ blocks
    def _build(self, j: int, seed: int, state: dict[str, Any] | None = None) -> None:
        block = self.factory(num_students=self.block_size, seed=seed)
        if not hasattr(block, "run_episodes_batch") or not hasattr(block, "task_space"):
            raise TypeError(f"{self.name}: the factory's student must have task_space and "
                            "run_episodes_batch(tasks) (see baselines.rl_teacher_students.VectorStudent)")
        if getattr(block, "num_students", self.block_size) != self.block_size:
            raise ValueError(f"{self.name}: the factory built {block.num_students} students, "
                             f"not num_students={self.block_size}")
        if self.reward == "competence" and not callable(getattr(block, "competence", None)):
            raise TypeError(f'{self.name}: reward "competence" needs the student\'s competence() '
                            '-> (B,) in [0, 1]; give it one or use reward "return"')
        if j > 0 and block.task_space != self.blocks[0].task_space:
            raise ValueError(f"{self.name}: the factory built students on different task spaces")
        if state is not None:
            block.load_state_dict(state)
        self.blocks[j] = block
        self.seeds[j] = seed

    @property
    def return_bounds(self) -> tuple[float, float]:
        if self._bounds_given is not None:
            return self._bounds_given
        rb = getattr(self.blocks[0], "return_bounds", None)
        if rb is None:
            raise ValueError(f"{self.name}: give the family's return_bounds (lo, hi), or a "
                             "return_bounds attribute on the student")
        lo, hi = float(rb[0]), float(rb[1])
        if not hi > lo:
            raise ValueError(f"{self.name}: return_bounds must have hi > lo; got {rb!r}")
        return lo, hi

    def _budgets(self, n: int) -> np.ndarray:
        lo, hi = self.budget_range
        b = np.exp(self.rng.uniform(math.log(lo), math.log(hi), n)).astype(np.int64)
        return np.clip(b, lo, hi)

    def _competence(self) -> np.ndarray:
        if self.reward != "competence":
            return np.zeros(self.B)
        return 100.0 * np.concatenate([np.asarray(b.competence(), dtype=np.float64) for b in self.blocks])

    # ------------------------------------------------------------------ group interface
    def obs(self) -> dict[str, np.ndarray]:
        from baselines.rl_teacher import parse_observation

        t, r, v, b = parse_observation(self.loop.observation(), self.d, self.window)
        return {"tasks": t, "returns": r, "valid": v, "budget": b}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Play ``actions`` ``(B, d)`` (or ``(B, d + 1)`` with a search switch); returns
        ``(reward, done)``; finished blocks are replaced by fresh students."""
        a, self.explored = policy_actions(actions, self.d, self.rng, self.random_task_ratio)
        tasks = denormalise_task(np.clip(a, -1.0, 1.0), self.task_space)
        ret = np.concatenate([
            np.asarray(blk.run_episodes_batch(tasks[j * self.block_size:(j + 1) * self.block_size]),
                       dtype=np.float64).reshape(self.block_size)
            for j, blk in enumerate(self.blocks)])
        if not np.isfinite(ret).all():
            raise ValueError(f"{self.name}: the student returned non-finite returns")
        if self.success_threshold is not None:  # raw returns whose bounds scaling is the map
            from baselines.rl_teacher import mastery_returns

            lo, hi = self.return_bounds
            u = mastery_returns((ret - lo) / (hi - lo), (self.success_threshold - lo) / (hi - lo))
            ret = lo + (hi - lo) * u
        scaled = self.loop.record(tasks, ret)
        if self.reward == "competence":
            comp = self._competence()
            rew = comp - self.competence
            self.competence = comp
        else:
            rew = scaled
        self.episode_return += rew
        done = self.loop.exhausted.copy()
        if done.any():
            blocks = np.flatnonzero(done.reshape(self.n_blocks, self.block_size).all(axis=1))
            for i in np.flatnonzero(done):  # (self.competence: this step's, zeros for "return")
                self.finished.append((float(self.episode_return[i]), float(self.competence[i]),
                                      int(self.loop.max_episodes[i])))
            budgets = self._budgets(blocks.size)
            for j in blocks:
                self._build(int(j), int(self.rng.integers(2**62)))
            self.loop.reset(done, np.repeat(budgets, self.block_size))
            self.episode_return[done] = 0.0
            self.competence = self._competence()
        return rew, done

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        students = []
        for blk in self.blocks:
            if not callable(getattr(blk, "state_dict", None)) or not callable(getattr(blk, "load_state_dict", None)):
                raise TypeError(f"{self.name}: checkpoints need the student's state_dict() and "
                                "load_state_dict(state) (plain data); add them, or train without "
                                "checkpoints (save_every=0)")
            students.append(blk.state_dict())
        return {"group": "StudentGroup", "name": self.name, "rng": rng_state(self.rng),
                "seeds": self.seeds.copy(), "students": students, "loop": self.loop.state_dict(),
                "explored": self.explored.copy(), "episode_return": self.episode_return.copy(),
                "competence": self.competence.copy(),
                "finished": [list(f) for f in self.finished]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not isinstance(state, dict) or state.get("group") != "StudentGroup":
            raise ValueError(f"{self.name}: state must be a dict from StudentGroup.state_dict()")
        seeds = np.asarray(state["seeds"], dtype=np.int64)
        if seeds.shape != (self.n_blocks,) or len(state["students"]) != self.n_blocks:
            raise ValueError(f"{self.name}: state has {seeds.size} blocks; this group has {self.n_blocks}")
        self.loop.load_state_dict(state["loop"])
        for j in range(self.n_blocks):
            self._build(j, int(seeds[j]), state["students"][j])
        self.rng.bit_generator.state = rng_from_state(state["rng"]).bit_generator.state
        self.explored = np.asarray(state["explored"], dtype=bool).copy()
        self.episode_return = np.asarray(state["episode_return"], dtype=np.float64).copy()
        self.competence = np.asarray(state["competence"], dtype=np.float64).copy()
        self.finished = [(float(a), float(b), int(c)) for a, b, c in state["finished"]]
