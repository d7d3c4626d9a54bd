"""The paper's evaluation protocol: a fixed test set of tasks and the % of them mastered.

A :class:`TestSet` is a fixed array of tasks in a task space, drawn uniformly
(:meth:`TestSet.uniform`, the paper's 50 tasks for Stump Tracks), laid on a grid
(:meth:`TestSet.grid`) or drawn from a task distribution (:meth:`TestSet.from_distribution`),
saved and loaded as plain JSON. :func:`evaluate` plays each task once
with the student's deterministic policy and no learning (the student's ``evaluate``) and
reports each return and the share above the mastery threshold (230 for the walkers).

Target-distribution evaluation (the curriculum literature's protocol since SPDL, e.g. the
point mass with a gate): a test set drawn from the target distribution
(:meth:`TestSet.from_distribution`, 100 episodes) and ``evaluate(..., gamma=0.95)``, which for
a student with ``evaluate_episodes(tasks, gamma=...)`` (:class:`PPOStudent`) also records the
discounted return of each episode and whether it succeeded
(:attr:`Evaluation.mean_discounted_return`, :attr:`Evaluation.success_rate`).
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from .checks import check_float, check_int, check_real, check_real_array, check_reals, check_seed
from .serialization import load_json, save_json
from .spaces import as_task_space, check_tasks, task_space_from_dict, task_space_to_dict

__all__ = ["DEFAULT_THRESHOLD", "Evaluation", "TestSet", "evaluate"]

#: Return above which a walker task counts as mastered (the paper's 230).
DEFAULT_THRESHOLD = 230.0

_FORMAT = "teacher_student_env.TestSet"


@dataclass(frozen=True, eq=False)
class TestSet:
    """A fixed set of tasks (float64, shape ``(n, d)``) inside ``task_space``.

    Build with :meth:`uniform` or :meth:`grid` (or directly from an array of tasks, which are
    validated against the space). ``kind`` and ``params`` record how it was made.
    """

    __test__ = False  # not a pytest test class despite the name

    task_space: spaces.Box
    tasks: np.ndarray
    kind: str = "custom"
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        space = as_task_space(self.task_space)
        tasks = check_tasks(self.tasks, space, "tasks")
        if tasks.shape[0] == 0:
            raise ValueError("a test set needs at least one task")
        tasks.setflags(write=False)
        object.__setattr__(self, "task_space", space)
        object.__setattr__(self, "tasks", tasks)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def uniform(cls, task_space: spaces.Box, n: int = 50, *, seed: int | None = None) -> TestSet:
        """``n`` tasks drawn uniformly in the task space from ``np.random.default_rng(seed)``."""
        n = check_int("n", n, 1)
        seed = check_seed(seed)
        space = as_task_space(task_space)
        rng = np.random.default_rng(seed)
        tasks = rng.uniform(space.low, space.high, size=(int(n), space.shape[0]))
        return cls(space, tasks, "uniform", {"n": int(n), "seed": None if seed is None else int(seed)})

    @classmethod
    def grid(cls, task_space: spaces.Box, per_dim: int = 10) -> TestSet:
        """A regular grid of ``per_dim ** d`` tasks: per dimension ``per_dim`` evenly spaced
        values from ``low`` to ``high`` inclusive (the centre when ``per_dim == 1``). Rows are
        in C order (the last dimension varies fastest)."""
        per_dim = check_int("per_dim", per_dim, 1)
        space = as_task_space(task_space)
        d = space.shape[0]
        if per_dim**d > 10_000_000:
            raise ValueError(f"per_dim={per_dim} in {d} dimensions makes {per_dim**d} tasks (max 1e7)")
        if per_dim == 1:
            axes = [np.array([(lo + hi) / 2.0]) for lo, hi in zip(space.low, space.high)]
        else:
            axes = [np.linspace(lo, hi, int(per_dim)) for lo, hi in zip(space.low, space.high)]
        tasks = np.array(list(itertools.product(*axes)), dtype=np.float64).reshape(-1, d)
        return cls(space, tasks, "grid", {"per_dim": int(per_dim)})

    @classmethod
    def from_distribution(
        cls, task_space: spaces.Box, distribution: Any, n: int = 50, *, seed: int | None = None
    ) -> TestSet:
        """``n`` tasks drawn from a task distribution (a
        :class:`~teacher_student_env.distributions.TaskDistribution` or its dict, e.g. a
        target distribution) with ``np.random.default_rng(seed)``; the distribution's dict is
        kept in ``params`` so the test set says where it came from."""
        from .distributions import as_distribution

        n = check_int("n", n, 1)
        seed = check_seed(seed)
        space = as_task_space(task_space)
        dist = as_distribution(distribution, space, "distribution")
        tasks = dist.sample(int(n), np.random.default_rng(seed))
        params = {"n": int(n), "seed": None if seed is None else int(seed),
                  "distribution": dist.to_dict()}
        return cls(space, tasks, "distribution", params)

    # ------------------------------------------------------------------ plain data
    def __len__(self) -> int:
        return int(self.tasks.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """Plain data: ``{"format", "task_space", "kind", "params", "tasks"}``."""
        return {
            "format": _FORMAT,
            "task_space": task_space_to_dict(self.task_space),
            "kind": self.kind,
            "params": dict(self.params),
            "tasks": self.tasks.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TestSet:
        """Inverse of :meth:`to_dict`; ValueError if ``data`` is not a test set."""
        if not isinstance(data, dict) or data.get("format") != _FORMAT:
            raise ValueError("not a TestSet dict (missing or wrong 'format')")
        try:
            space = task_space_from_dict(data["task_space"])
            # the tasks are checked as they are: ["0.5"] is corrupt, not parsed
            return cls(space, check_real_array("TestSet tasks", data["tasks"]), str(data["kind"]),
                       dict(data.get("params") or {}))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"corrupt TestSet dict: {exc!r}") from None

    def save(self, path: str | os.PathLike) -> None:
        """Write the test set as JSON (atomically)."""
        save_json(path, self.to_dict())

    @classmethod
    def load(cls, path: str | os.PathLike) -> TestSet:
        """Read a test set written by :meth:`save`; ValueError naming the file if it is not one."""
        data = load_json(path)
        try:
            return cls.from_dict(data)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TestSet):
            return NotImplemented
        return (
            task_space_to_dict(self.task_space) == task_space_to_dict(other.task_space)
            and np.array_equal(self.tasks, other.tasks)
        )

    def __repr__(self) -> str:
        return f"TestSet(kind={self.kind!r}, n={len(self)}, d={self.task_space.shape[0]}, params={self.params})"


@dataclass(frozen=True)
class Evaluation:
    """The result of :func:`evaluate`.

    Attributes
    ----------
    tasks:
        The test set's tasks, shape ``(n, d)``.
    returns:
        Each task's episodic return, shape ``(n,)``.
    threshold:
        A task is mastered when its return is strictly above this: its discounted return
        where the evaluation has them (a target-distribution evaluation with ``gamma``, as on
        the point mass, whose threshold is a discounted return), else its episodic return.
    """

    tasks: np.ndarray
    returns: np.ndarray
    threshold: float
    #: per-episode discounted returns (``gamma``), when the student reports them
    discounted_returns: np.ndarray | None = None
    #: per-episode success flags (the env's ``info["success"]`` at the last step), when reported
    successes: np.ndarray | None = None
    gamma: float | None = None

    @property
    def mean_discounted_return(self) -> float | None:
        """Mean discounted return over the test set (None when not reported)."""
        return None if self.discounted_returns is None else float(np.mean(self.discounted_returns))

    @property
    def success_rate(self) -> float | None:
        """Share of episodes that succeeded, in [0, 1] (None when not reported)."""
        return None if self.successes is None else float(np.mean(self.successes))

    @property
    def mastered(self) -> np.ndarray:
        """Boolean mask of the mastered tasks, shape ``(n,)`` (discounted returns above the
        threshold where reported, else returns)."""
        scores = self.returns if self.discounted_returns is None else self.discounted_returns
        return scores > self.threshold

    @property
    def percent_mastered(self) -> float:
        """Share of the test set mastered, in percent (0 to 100)."""
        return float(100.0 * np.mean(self.mastered))

    @property
    def mean_return(self) -> float:
        """Mean episodic return over the test set."""
        return float(np.mean(self.returns))

    def to_dict(self) -> dict[str, Any]:
        """Plain data for logs: returns, threshold, percent_mastered, mean_return."""
        out: dict[str, Any] = {
            "returns": [float(r) for r in self.returns],
            "threshold": float(self.threshold),
            "percent_mastered": self.percent_mastered,
            "mean_return": self.mean_return,
        }
        if self.discounted_returns is not None:
            out["gamma"] = self.gamma
            out["discounted_returns"] = [float(r) for r in self.discounted_returns]
            out["mean_discounted_return"] = self.mean_discounted_return
        if self.successes is not None:
            out["success_rate"] = self.success_rate
            out["successes"] = [bool(x) for x in self.successes]
        return out


def _check_flags(name: str, values: Any, n: int) -> np.ndarray:
    """``n`` success flags as a bool array: bools only (``np.asarray(["False"], bool)`` would
    be True); TypeError for numbers, strings or objects, ValueError for another shape."""
    arr = np.asarray(values)
    if arr.dtype.kind != "b":
        raise TypeError(f"{name} must be bools; got dtype {arr.dtype}: {values!r:.200}")
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},); got shape {arr.shape}")
    return arr.astype(bool)


def evaluate(student: Any, test_set: TestSet, threshold: float = DEFAULT_THRESHOLD,
             gamma: float | None = None) -> Evaluation:
    """Play every task of ``test_set`` once with ``student.evaluate`` (deterministic policy,
    no learning; the student's state is unchanged by the protocol) and score the returns.

    With ``gamma`` (in [0, 1]), a student that has ``evaluate_episodes(tasks, gamma=gamma)``
    (returning ``{"returns", "discounted_returns", "success"}``) is evaluated through it, and
    the evaluation also holds the discounted returns and the success flags; a student
    without it raises ValueError (a discounted score cannot be made from its returns).

    Raises ValueError when the test set does not fit the student's task space or the
    student returns the wrong number of (finite) returns.
    """
    if not isinstance(test_set, TestSet):
        raise TypeError(f"test_set must be a TestSet; got {type(test_set).__name__}")
    thr = check_real("threshold", threshold)  # TypeError for "1.5" or True, never parsed
    space = getattr(student, "task_space", None)
    tasks = test_set.tasks
    if space is not None:
        tasks = check_tasks(tasks, as_task_space(space), "test_set.tasks")
    disc = succ = None
    who = type(student).__name__
    n = tasks.shape[0]
    if gamma is not None:
        gamma = check_float("gamma", gamma, 0.0, 1.0)
        fn = getattr(student, "evaluate_episodes", None)
        if fn is None:
            raise ValueError(f"{type(student).__name__} has no evaluate_episodes(tasks, gamma=...): "
                             "discounted evaluation needs it (or evaluate without gamma)")
        out = fn(tasks.copy(), gamma=gamma)
        if not isinstance(out, dict) or not {"returns", "discounted_returns", "success"} <= set(out):
            raise TypeError(f"{who}.evaluate_episodes must return a dict with 'returns', "
                            f"'discounted_returns' and 'success'; got {out!r:.200}")
        returns = check_reals(f"{who}.evaluate_episodes' returns", out["returns"], n)
        disc = check_reals(f"{who}.evaluate_episodes' discounted_returns",
                           out["discounted_returns"], n)
        succ = _check_flags(f"{who}.evaluate_episodes' success", out["success"], n)
    else:  # no coercion: strings and bools are refused, naming the student
        returns = check_reals(f"{who}.evaluate's returns", student.evaluate(tasks.copy()), n)
    return Evaluation(tasks=test_set.tasks, returns=returns, threshold=thr, discounted_returns=disc,
                      successes=succ, gamma=gamma)
