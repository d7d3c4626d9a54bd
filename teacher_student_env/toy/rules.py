"""The toy space's rules (the paper's Appendix A), shared by :class:`~teacher_student_env.toy.ToyStudent`
and :class:`~teacher_student_env.toy.VectorToyStudent`: the counts, bounds and helpers below.

The n-dimensional toy space of the paper's Appendix A: a simulated student without RL.

The task space is ``[0, 1]^(n_dims + irrelevant_dims)``. The first ``n_dims`` dimensions are
cut into ``cubes_per_dim`` equal bins each, giving ``cubes_per_dim ** n_dims`` hypercubes; the
``irrelevant_dims`` extra dimensions change nothing. A task maps to a reward that depends only
on the history of earlier tasks:

* **Cube of a task** ``p``: ``idx_i = min(floor(p_i * cubes_per_dim), cubes_per_dim - 1)`` for
  each relevant dimension ``i`` (left-closed bins, the right edge 1.0 belongs to the last bin;
  correct for every cube count, unlike the original code's ``np.arange`` bin edges, which
  crashed for counts such as 6 and 9).
* **Unlocked cubes**: the cube at the origin ``(0, ..., 0)`` starts unlocked. A cube ``c``
  becomes unlocked as soon as one of its *lower neighbours* ``c - e`` (``e`` in
  ``{0, 1}^n_dims`` minus the zero vector, staying inside the grid) holds at least
  :data:`UNLOCK_COUNT` = 75 counted tasks (``>= 75``, the original implementation's test
  ``cube_competence[prev] >= 3 * 100 / 4``). Unlocks are immediate: the task after the 75th
  task of a cube already sees its neighbours unlocked, also inside one batch.
* **Reward**: a task in an unlocked cube is counted there and gets
  ``min(1 + n_before, 100) / 100`` where ``n_before`` is the number of tasks counted in that
  cube before it (so the first task gets 0.01, the 100th and later 1.0): the paper's 1..100
  on the [0, 1] scale of the original implementation. A task in a locked cube gets 0.0 and is
  not counted.

Metrics (percentages of *all* ``cubes_per_dim ** n_dims`` cubes, in [0, 100]):

* :meth:`ToyStudent.percent_mastered`: cubes with **more than 75** counted tasks (``> 75``,
  the original ``get_score``; what the paper plots).
* :meth:`ToyStudent.percent_unlocked`: cubes where a task would get a reward > 0 now, i.e.
  the origin cube and every unlocked cube, visited or not. It starts at ``100 / n_cubes``.

Storage is sparse: a dict of counts for the cubes that were counted and a set of unlocked
cubes, keyed by the flat cube index ``sum_i idx_i * cubes_per_dim ** i`` as a Python int
(exact for any size; no ``cubes_per_dim ** n_dims`` array is ever allocated). Unlocking is
eager: when a cube reaches 75 tasks its up to ``2 ** n_dims - 1`` upper neighbours are added
to the unlocked set, which costs ``O(2 ** n_dims)`` once per cube and nothing per episode.
:class:`VectorToyStudent` steps many independent toy students in numpy (dense per-student
arrays when they fit, ToyStudents otherwise).
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np
from gymnasium import spaces

from ..spaces import check_task, check_tasks, make_task_space
from .profiles import (
    SkillProfile,
)

__all__ = ["MASTERED_COUNT", "MAX_COUNT", "UNLOCK_COUNT"]

#: A cube unlocks its upper neighbours once it holds this many counted tasks (``>=``).
UNLOCK_COUNT = 75
#: A cube is "mastered" when it holds more than this many counted tasks (``>``).
MASTERED_COUNT = 75
#: The reward count saturates here: reward = min(1 + n_before, MAX_COUNT) / MAX_COUNT.
MAX_COUNT = 100

MAX_N_DIMS = 20
MAX_CUBES_PER_DIM = 1 << 20
MAX_IRRELEVANT_DIMS = 100_000
_INT64_SAFE = 1 << 62
STATE_FORMAT = 1


def _toy_task_space(n_dims: int, irrelevant_dims: int) -> spaces.Box:
    d = n_dims + irrelevant_dims
    names = [f"x{i}" for i in range(n_dims)] + [f"irrelevant{i}" for i in range(irrelevant_dims)]
    return make_task_space(np.zeros(d), np.ones(d), names)


def _unit_tasks(tasks: Any, space: spaces.Box, batched: bool) -> np.ndarray:
    """Validate tasks for the unit box: a fast path for finite values inside [0, 1] of the right
    shape (the common case, returned as is), else :func:`check_tasks` / :func:`check_task`
    (which raise the library's ValueError, or clip the 1e-12 tolerance)."""
    arr = np.asarray(tasks) if not isinstance(tasks, np.ndarray) else tasks
    if arr.dtype.kind not in "iuf":  # strings, bools, objects: TypeError from the checks below
        return check_tasks(tasks, space) if batched else check_task(tasks, space)
    d = space.shape[0]
    ok_shape = (arr.ndim == 2 and arr.shape[1] == d) if batched else arr.shape == (d,)
    if ok_shape and arr.dtype == np.float64 and arr.size and arr.min() >= 0.0 and arr.max() <= 1.0:
        return arr  # NaN fails the comparisons above and takes the checked path
    return check_tasks(tasks, space) if batched else check_task(tasks, space)


def _mastered_threshold(profile: SkillProfile) -> float:
    """The return above which :meth:`ToyStudent.evaluate` says a cube is mastered (more than
    ``unlock_count`` tasks): midway between the rewards of the last unmastered and the first
    mastered count (0.765 for the paper's toy), on the profile's return range."""
    lo, hi = profile.return_range
    return lo + (hi - lo) * (profile.unlock_count + 1.5) / profile.max_count


def _all_neighbour_codes(n_dims: int) -> np.ndarray:
    """All nonzero ``e`` in ``{-1, 0, 1}^n_dims``: int64 ``(3**n_dims - 1, n_dims)``."""
    grid = np.stack(np.meshgrid(*([np.arange(-1, 2)] * n_dims), indexing="ij"), -1)
    codes = grid.reshape(-1, n_dims).astype(np.int64)
    return codes[np.any(codes != 0, axis=1)]


def _neighbour_codes(n_dims: int) -> np.ndarray:
    """All nonzero ``e`` in ``{0, 1}^n_dims`` as a bool array ``(2**n_dims - 1, n_dims)``."""
    codes = np.arange(1, 1 << n_dims, dtype=np.int64)
    return ((codes[:, None] >> np.arange(n_dims, dtype=np.int64)) & 1).astype(bool)


class _class_or_instance_method:
    """A method bound to the instance when called on one, to the class otherwise (so
    ``ToyStudent.teacher_defaults(space)`` keeps working as a classmethod, and
    ``student.teacher_defaults(space)`` sees the student's profile)."""

    def __init__(self, fn: Any) -> None:
        self.__func__ = fn
        self.__doc__ = fn.__doc__
        self.__name__ = fn.__name__

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        return types.MethodType(self.__func__, owner if obj is None else obj)
