"""The n-dimensional toy space of the paper's Appendix A: a simulated student without RL.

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

import math
import types
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from .checks import check_int, check_seed
from .serialization import rng_from_state, rng_state
from .spaces import check_task, check_tasks, make_task_space
from .toy_profiles import (
    SkillProfile,
    Structure,
    draw_structure,
    edge_index,
    hash_normal_keyed,
    noise_key,
    rotate_pairs,
    unrotate_pairs,
)

__all__ = ["MASTERED_COUNT", "MAX_COUNT", "UNLOCK_COUNT", "ToyStudent", "VectorToyStudent"]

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


class ToyStudent:
    """A simulated student on the n-D toy space (paper, Appendix A); see the module docstring.

    Implements the :class:`teacher_student_env.Student` protocol. The student is
    deterministic; ``seed`` only seeds its (unused) generator, kept for uniformity.

    Parameters
    ----------
    n_dims:
        Relevant dimensions, in [1, 20].
    cubes_per_dim:
        Bins per relevant dimension, in [1, 2**20].
    irrelevant_dims:
        Extra task dimensions that change nothing, in [0, 100000].
    seed:
        Non-negative int or None (0 is a seed like any other).
    profile:
        A :class:`~teacher_student_env.toy_profiles.SkillProfile`, a profile name
        (``"mirrored"``, ...; see :data:`~teacher_student_env.toy_profiles.PROFILES`) or its
        dict; None (default) is the paper's toy. The profile's random layout is drawn from
        ``seed`` (from fresh entropy when ``seed`` is None; the drawn layout seed is kept in
        :attr:`structure_seed` and in the state dict).
    """

    #: a cube counts as mastered when its reward exceeds this (more than 75 tasks drawn in
    #: it); per instance under a profile (its unlock count and return range)
    mastered_threshold: float = 0.765

    @_class_or_instance_method
    def teacher_defaults(who: Any, task_space: spaces.Box) -> dict[str, dict[str, Any]]:
        """Teacher knowledge, read by the run builder. Called on the class (or on a student
        without a profile's rescaling, ``return_range`` (0, 1)): rewards already lie in
        [0, 1]; the Oracle moves its window when the mean reward of a block exceeds 0.5; and
        the toy's expert knowledge (TeachMyAgent's *high* level, see
        :func:`teacher_student_env.knowledge.toy_knowledge`): ``success_threshold`` the
        mastery return (0.765 on the paper's toy; :attr:`mastered_threshold` of the instance
        under a profile), the origin-corner ``initial_distribution``, the uniform
        ``target_distribution``, ADR's ``failure_threshold`` the return of a locked cube (the low
        end of the return range: 0).

        Called on an instance whose profile maps returns to another range (``walker-scale``:
        about -150..350), what the walkers declare: every teacher's ``reward_bounds`` is the
        profile's ``return_range``, and the Oracle compares raw returns
        (``reward_bounds=None``) with the profile's ``success_threshold`` (230 there)."""
        from .knowledge import SFL_SMALL_BUDGET, merge_declared, toy_knowledge

        profile = getattr(who, "profile", None)
        rr = (0.0, 1.0) if profile is None else tuple(float(x) for x in profile.return_range)
        if rr == (0.0, 1.0):
            own = {"*": {"reward_bounds": (0.0, 1.0)}, "oracle": {"threshold": 0.5}}
        else:
            own = {"*": {"reward_bounds": rr},
                   "oracle": {"reward_bounds": None, "threshold": float(profile.success_threshold)}}
        # SFL's probing fitted to toy budgets (1,000-20,000 episodes)
        own["sfl"] = dict(SFL_SMALL_BUDGET)
        declared = merge_declared(own, toy_knowledge(task_space, float(who.mastered_threshold),
                                                     failure_threshold=rr[0]))
        easy = getattr(who, "easy_start_distribution", None)
        if callable(easy) and getattr(who, "_structure", None) is not None:
            # under a profile the easy tasks are where THIS student starts (mirrored corner,
            # random start cubes, permuted relevant columns), not the paper toy's origin
            declared["*"]["initial_distribution"] = easy().to_dict()
        return declared

    def easy_start_distribution(self) -> Any:
        """The expert's initial distribution for this student: one Gaussian per cube where
        learning starts (:class:`~teacher_student_env.distributions.GaussianMixture`, equal
        weights). Per relevant task column the mean is the space's low (high) end when the
        start cube touches it, else the cube's centre, with std 10% of the range (the paper
        toy's rule, whose origin cube gives the low corner); on the other columns the uniform
        distribution's mean and std. Follows the profile's mirrored axes, permuted columns,
        shuffled (rugged) cube order and uneven boundaries; on a rotated grid the mean is the
        task whose latent point is the start cube's centre."""
        from .distributions import GaussianMixture
        from .knowledge import uniform_target

        space = self.task_space
        target = uniform_target(space)
        centre = target.means[0]
        other_std = np.sqrt(np.diag(target.covariances[0]))
        st = self._structure
        k, n = self.cubes_per_dim, self.n_dims
        relevant = np.arange(n) if st is None else st.relevant
        starts = [0] if st is None else st.starts.tolist()
        inverse = None if st is None or st.relabel is None else np.argsort(st.relabel)
        means, stds = [], []
        for latent in starts:
            key = int(latent if inverse is None else inverse[latent])
            idx = []
            for _ in range(n):
                key, r = divmod(key, k)
                idx.append(r)
            cube = np.asarray(idx, dtype=np.int64)
            if st is not None and st.mirror.any():
                cube[st.mirror] = k - 1 - cube[st.mirror]
            mean, std = centre.copy(), other_std.copy()
            # the cube's centre in (rotated) grid coordinates, per relevant axis
            if st is not None and st.edges is not None:
                mid = [(np.r_[0.0, st.edges[i]][c] + np.r_[st.edges[i], 1.0][c]) / 2
                       for i, c in enumerate(cube.tolist())]
            else:
                mid = [(c + 0.5) / k for c in cube.tolist()]
            if st is not None and st.rot is not None:
                # rotated grid: the task whose latent point is the cube's centre
                unit = unrotate_pairs(np.asarray(mid), st.rot[0], st.rot[1])
                for col, x in zip(relevant.tolist(), unit.tolist()):
                    lo, hi = space.low[col], space.high[col]
                    mean[col] = lo + x * (hi - lo)
                    std[col] = 0.1 * (hi - lo)
                means.append(mean)
                stds.append(std)
                continue
            for col, c, x in zip(relevant.tolist(), cube.tolist(), mid):
                lo, hi = space.low[col], space.high[col]
                mean[col] = lo if c == 0 else hi if c == k - 1 else lo + x * (hi - lo)
                std[col] = 0.1 * (hi - lo)
            means.append(mean)
            stds.append(std)
        return GaussianMixture(space, means, stds=stds)

    def __init__(
        self,
        n_dims: int = 2,
        cubes_per_dim: int = 10,
        irrelevant_dims: int = 0,
        seed: int | None = None,
        profile: Any = None,
    ) -> None:
        self.n_dims = check_int("n_dims", n_dims, 1, MAX_N_DIMS)
        self.cubes_per_dim = check_int("cubes_per_dim", cubes_per_dim, 1, MAX_CUBES_PER_DIM)
        self.irrelevant_dims = check_int("irrelevant_dims", irrelevant_dims, 0, MAX_IRRELEVANT_DIMS)
        self.seed = check_seed(seed)
        self.profile = SkillProfile.coerce(profile)
        self.mastered_threshold = _mastered_threshold(self.profile)
        self.rng = np.random.default_rng(self.seed)
        self.structure_seed = (
            self.seed if self.seed is not None else int(self.rng.integers(0, 1 << 62))
        )
        self.task_space = _toy_task_space(self.n_dims, self.irrelevant_dims)
        #: Total number of cubes, ``cubes_per_dim ** n_dims`` (a Python int, may be huge).
        self.n_cubes: int = self.cubes_per_dim**self.n_dims
        k = self.cubes_per_dim
        self._strides = [k**i for i in range(self.n_dims)]
        self._small = self.n_cubes <= _INT64_SAFE
        if self._small:
            self._strides_np = np.asarray(self._strides, dtype=np.int64)
        else:
            # Group dimensions so that each group's flat index fits in int64; combine in Python.
            per_group = max(1, int(62 // math.log2(k)))
            self._groups = [
                (lo, min(lo + per_group, self.n_dims)) for lo in range(0, self.n_dims, per_group)
            ]
            self._group_base = k**per_group
            self._group_strides = [
                np.asarray([k**i for i in range(hi - lo)], dtype=np.int64) for lo, hi in self._groups
            ]
        self._codes: np.ndarray | None = None  # neighbour codes, built on the first unlock
        self._offsets: Any = None
        self._plain = self.profile.is_reference
        self._structure: Structure | None = None
        if not self._plain:
            self._structure = draw_structure(
                self.profile, self.structure_seed, self.n_dims, self.cubes_per_dim,
                self.task_space.shape[0],
            )
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all tasks: back to the initial state (the paper's toy: only the origin cube
        unlocked; a profile's start cubes and trivial cubes otherwise)."""
        self.n_episodes = 0
        self._init_state()

    def _init_state(self) -> None:
        self._counts: dict[int, int] = {}
        self._unlocked: set[int] = {0}
        self._n_mastered = 0
        st = self._structure
        if st is None:
            return
        self._unlocked = set(st.starts.tolist())
        mc = self.profile.max_count
        for key in st.trivial.tolist():
            self._counts[key] = mc
            self._unlocked.add(key)
            self._unlock_latent(key)
        self._n_mastered = len(st.trivial) if mc > self.profile.unlock_count else 0

    # ------------------------------------------------------------------ cubes
    def cube_index(self, tasks: Any) -> np.ndarray:
        """Cube indices of tasks (shape ``(n, d)`` or ``(d,)``): int64, ``(n, n_dims)`` or
        ``(n_dims,)``, each in ``[0, cubes_per_dim - 1]``."""
        arr = np.asarray(tasks, dtype=np.float64)
        if arr.ndim == 1:
            return self._index(check_task(arr, self.task_space)[None])[0]
        return self._index(check_tasks(arr, self.task_space))

    def _index(self, tasks: np.ndarray) -> np.ndarray:
        k = self.cubes_per_dim
        idx = np.floor(tasks[:, : self.n_dims] * k).astype(np.int64)
        np.minimum(idx, k - 1, out=idx)
        return idx

    def _keys(self, idx: np.ndarray) -> list[int]:
        """Flat cube keys (Python ints) of index rows ``(n, n_dims)``."""
        if self._small:
            return (idx @ self._strides_np).tolist()
        keys: list[int] | None = None
        base = self._group_base
        for (lo, hi), strides in zip(reversed(self._groups), reversed(self._group_strides)):
            part = (idx[:, lo:hi] @ strides).tolist()
            keys = part if keys is None else [a * base + b for a, b in zip(keys, part)]
        assert keys is not None
        return keys

    def _unlock_above(self, idx_row: np.ndarray, key: int) -> None:
        """Unlock the upper neighbours ``idx + e`` (inside the grid) of a cube."""
        if self._codes is None:
            self._codes = _neighbour_codes(self.n_dims)
            if self._small:
                self._offsets = self._codes.astype(np.int64) @ self._strides_np
            else:
                self._offsets = [
                    sum(s for s, bit in zip(self._strides, row) if bit) for row in self._codes
                ]
        at_top = idx_row == self.cubes_per_dim - 1
        if at_top.any():
            valid = ~self._codes[:, at_top].any(axis=1)
        else:
            valid = None
        if self._small:
            offs = self._offsets if valid is None else self._offsets[valid]
            self._unlocked.update((offs + key).tolist())
        else:
            flags = [True] * len(self._offsets) if valid is None else valid.tolist()
            self._unlocked.update(o + key for o, f in zip(self._offsets, flags) if f)

    # ------------------------------------------------------------------ episodes
    def run_episode(self, task: Any, *, learn: bool = True) -> float:
        """Play one task (shape ``(d,)``, inside [0, 1]^d) and learn; returns the reward in
        [0, 1] (see the module docstring for the rules; a profile's ``return_range``
        otherwise). ``learn=False``: the reward :meth:`evaluate` gives, nothing counted (an
        evaluation-only episode)."""
        if not learn:
            return float(self.evaluate(np.asarray(task, dtype=np.float64).reshape(1, -1))[0])
        if not self._plain:
            arr = check_task(task, self.task_space)
            return float(self._run_profiled(arr[None])[0])
        d = self.task_space.shape[0]
        if isinstance(task, np.ndarray) and task.shape == (d,) and task.dtype == np.float64:
            p = task.tolist()
            if not all(0.0 <= x <= 1.0 for x in p):  # NaN fails too
                p = check_task(task, self.task_space).tolist()
        else:
            p = check_task(task, self.task_space).tolist()
        k = self.cubes_per_dim
        cube = [min(int(x * k), k - 1) for x in p[: self.n_dims]]  # int() = floor for x >= 0
        key = sum(j * s for j, s in zip(cube, self._strides))
        self.n_episodes += 1
        if key not in self._unlocked:
            return 0.0
        c = self._counts.get(key, 0) + 1
        self._counts[key] = c
        if c == UNLOCK_COUNT:
            self._unlock_above(np.asarray(cube, dtype=np.int64), key)
        if c == MASTERED_COUNT + 1:
            self._n_mastered += 1
        return min(MAX_COUNT, c) / MAX_COUNT

    def run_episodes(self, tasks: Any) -> np.ndarray:
        """Play tasks ``(n, d)`` in order and learn; returns rewards ``(n,)``.

        Exactly the same rewards and final state as ``n`` calls of :meth:`run_episode`
        (tasks in the same cube and unlocks within the batch included). The whole batch is
        validated first: a rejected batch changes nothing.
        """
        arr = _unit_tasks(tasks, self.task_space, batched=True)
        n = arr.shape[0]
        if n == 0:
            return np.zeros(0)
        if not self._plain:
            return self._run_profiled(arr)
        idx = self._index(arr)
        keys = self._keys(idx)
        unlocked = self._unlocked
        counts = self._counts
        out = [0] * n
        n_mastered = self._n_mastered
        for i, key in enumerate(keys):
            if key in unlocked:
                c = counts.get(key, 0) + 1
                counts[key] = c
                out[i] = min(MAX_COUNT, c)
                if c == UNLOCK_COUNT:
                    self._unlock_above(idx[i], key)
                elif c == MASTERED_COUNT + 1:
                    n_mastered += 1
        self._n_mastered = n_mastered
        self.n_episodes += n
        return np.asarray(out, dtype=np.float64) / MAX_COUNT

    # ------------------------------------------------------------------ profiles
    def _latent_keys(self, tasks: np.ndarray) -> list[int]:
        """Latent cube keys of tasks ``(n, d)`` under the profile's layout."""
        st = self._structure
        if st is None:
            return self._keys(self._index(tasks))
        k = self.cubes_per_dim
        x = tasks[:, st.relevant]
        off = None
        if st.rot is not None:
            x, off = rotate_pairs(x, st.rot[0], st.rot[1])
            np.clip(x, 0.0, 1.0, out=x)
        if st.edges is not None:
            idx = edge_index(x, st.edges)
        else:
            idx = np.floor(x * k).astype(np.int64)
            np.minimum(idx, k - 1, out=idx)
        if st.mirror.any():
            idx[:, st.mirror] = k - 1 - idx[:, st.mirror]
        keys = self._keys(idx)
        if st.relabel is not None:
            keys = st.relabel[np.asarray(keys, dtype=np.int64)].tolist()
        if off is not None and off.any():  # off the rotated grid: key -1, never unlocked
            keys = [-1 if o else key for key, o in zip(keys, off.tolist())]
        return keys

    def _unlock_latent(self, key: int) -> None:
        """Unlock the latent neighbours of cube ``key`` that the profile allows."""
        st = self._structure
        assert st is not None
        k, n = self.cubes_per_dim, self.n_dims
        idx = []
        rest = key
        for _ in range(n):
            rest, r = divmod(rest, k)
            idx.append(r)
        idx_a = np.asarray(idx, dtype=np.int64)
        if self.profile.spread == "upper":
            codes = _neighbour_codes(n).astype(np.int64)
        else:
            codes = _all_neighbour_codes(n)
        nb = idx_a[None, :] + codes
        ok = ((nb >= 0) & (nb < k)).all(axis=1)
        keys = self._keys(nb[ok]) if ok.any() else []
        if st.feasible is not None:
            keys = [x for x in keys if st.feasible[x]]
        self._unlocked.update(keys)

    def _run_profiled(self, tasks: np.ndarray) -> np.ndarray:
        """:meth:`run_episodes` under a profile (the same rules on latent cubes, then the
        forgetting resets, the noise and the return range)."""
        prof = self.profile
        st = self._structure
        assert st is not None
        keys = self._latent_keys(tasks)
        u, mc = prof.unlock_count, prof.max_count
        every = prof.forget_every
        out = [0] * len(keys)
        e0 = self.n_episodes
        for i, key in enumerate(keys):
            if key in self._unlocked:
                c = self._counts.get(key, 0) + 1
                self._counts[key] = c
                out[i] = min(c, mc)
                if c == u:
                    self._unlock_latent(key)
                if c == u + 1:
                    self._n_mastered += 1
            if every and (e0 + i + 1) % every == 0:
                self._init_state()
        self.n_episodes = e0 + len(keys)
        return self._finish_returns(np.asarray(out, dtype=np.float64), e0)

    def _finish_returns(self, counts: np.ndarray, e0: int) -> np.ndarray:
        """Counts ``(n,)`` of episodes ``e0 + 1 ...`` to raw returns (noise, range)."""
        prof = self.profile
        r = counts / prof.max_count
        if prof.noise:
            ep = np.arange(e0 + 1, e0 + 1 + r.shape[0], dtype=np.uint64)
            key = np.full(r.shape[0], noise_key(self._structure.noise_seed))  # type: ignore[union-attr]
            r = r + prof.noise * hash_normal_keyed(key, ep)
        lo, hi = prof.return_range
        if (lo, hi) != (0.0, 1.0):
            r = lo + (hi - lo) * r
        return r

    def evaluate(self, tasks: Any) -> np.ndarray:
        """Rewards ``(n,)`` that tasks ``(n, d)`` would get now, each against the current
        state, without learning (nothing is counted or unlocked; no noise)."""
        arr = check_tasks(tasks, self.task_space)
        if arr.shape[0] == 0:
            return np.zeros(0)
        keys = self._latent_keys(arr)
        mc = self.profile.max_count
        out = [
            min(self._counts.get(k, 0) + 1, mc) if k in self._unlocked else 0 for k in keys
        ]
        r = np.asarray(out, dtype=np.float64) / mc
        lo, hi = self.profile.return_range
        return r if (lo, hi) == (0.0, 1.0) else lo + (hi - lo) * r

    def is_unlocked(self, tasks: Any) -> np.ndarray:
        """Whether the cube of each task ``(n, d)`` is unlocked now: bool ``(n,)``."""
        arr = check_tasks(tasks, self.task_space)
        return np.asarray([k in self._unlocked for k in self._latent_keys(arr)], dtype=bool)

    def counts(self, tasks: Any) -> np.ndarray:
        """Number of tasks counted so far in the cube of each task ``(n, d)``: int64 ``(n,)``."""
        arr = check_tasks(tasks, self.task_space)
        keys = self._latent_keys(arr)
        return np.asarray([self._counts.get(k, 0) for k in keys], dtype=np.int64)

    # ------------------------------------------------------------------ metrics
    def percent_unlocked(self) -> float:
        """Percentage (0-100) of all cubes where a task would now get a reward > 0."""
        return 100.0 * (len(self._unlocked) / self.n_cubes)

    def percent_mastered(self) -> float:
        """Percentage (0-100) of all cubes holding more than 75 counted tasks (more than the
        profile's ``unlock_count``)."""
        return 100.0 * (self._n_mastered / self.n_cubes)

    def mastered_cubes(self) -> list[int]:
        """Flat indices (latent grid, ``sum_i idx_i * cubes_per_dim ** i``) of the cubes holding
        more than the profile's ``unlock_count`` counted tasks, sorted: the per-cube outcome that
        :meth:`percent_mastered` summarises (``len(...) == n_mastered``)."""
        return sorted(int(k) for k, c in self._counts.items() if c > self.profile.unlock_count)

    @property
    def n_unlocked(self) -> int:
        """Number of unlocked cubes (the origin included)."""
        return len(self._unlocked)

    @property
    def n_mastered(self) -> int:
        """Number of cubes holding more than 75 counted tasks."""
        return self._n_mastered

    # ------------------------------------------------------------------ state dict
    def _unflatten(self, keys: Sequence[int]) -> np.ndarray:
        k = self.cubes_per_dim
        out = np.empty((len(keys), self.n_dims), dtype=np.int64)
        for r, key in enumerate(keys):
            for i in range(self.n_dims):
                key, out[r, i] = divmod(key, k)
        return out

    def state_dict(self) -> dict[str, Any]:
        """Plain data: the configuration, the counted cubes (indices ``(m, n_dims)`` and counts
        ``(m,)``, sorted by flat key) and the unlocked cubes (indices ``(u, n_dims)``)."""
        count_keys = sorted(self._counts)
        unlocked_keys = sorted(self._unlocked)
        return {
            "format": STATE_FORMAT,
            "student": "ToyStudent",
            "n_dims": self.n_dims,
            "cubes_per_dim": self.cubes_per_dim,
            "irrelevant_dims": self.irrelevant_dims,
            "seed": self.seed,
            "rng": rng_state(self.rng),
            "n_episodes": int(self.n_episodes),
            "profile": self.profile.to_dict(),
            "structure_seed": int(self.structure_seed),
            "count_cubes": self._unflatten(count_keys),
            "counts": np.asarray([self._counts[k] for k in count_keys], dtype=np.int64),
            "unlocked_cubes": self._unflatten(unlocked_keys),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output of a ToyStudent with the same configuration.

        Raises ValueError (and changes nothing) for another configuration or a corrupt state.
        """
        if not isinstance(state, dict):
            raise TypeError(f"state must be a dict from state_dict(); got {type(state).__name__}")
        need = {"format", "student", "n_dims", "cubes_per_dim", "irrelevant_dims", "rng",
                "count_cubes", "counts", "unlocked_cubes"}
        missing = need - set(state)
        if missing:
            raise ValueError(f"inconsistent state dict: missing keys {sorted(missing)}")
        if state["student"] != "ToyStudent" or state["format"] != STATE_FORMAT:
            raise ValueError(
                f"state dict is for {state['student']!r} format {state['format']!r}, "
                f"not ToyStudent format {STATE_FORMAT}"
            )
        cfg = (state["n_dims"], state["cubes_per_dim"], state["irrelevant_dims"])
        if cfg != (self.n_dims, self.cubes_per_dim, self.irrelevant_dims):
            raise ValueError(
                f"state dict configuration (n_dims, cubes_per_dim, irrelevant_dims)={cfg} differs "
                f"from this student's {(self.n_dims, self.cubes_per_dim, self.irrelevant_dims)}"
            )
        cc = np.asarray(state["count_cubes"], dtype=np.int64).reshape(-1, self.n_dims)
        counts = np.asarray(state["counts"], dtype=np.int64).reshape(-1)
        uc = np.asarray(state["unlocked_cubes"], dtype=np.int64).reshape(-1, self.n_dims)
        k = self.cubes_per_dim
        if cc.shape[0] != counts.shape[0]:
            raise ValueError("inconsistent state dict: count_cubes and counts differ in length")
        for name, a in (("count_cubes", cc), ("unlocked_cubes", uc)):
            if a.size and (a.min() < 0 or a.max() >= k):
                raise ValueError(f"inconsistent state dict: {name} outside [0, {k - 1}]")
        if counts.size and counts.min() < 1:
            raise ValueError("inconsistent state dict: counts must be >= 1")
        n_episodes = state.get("n_episodes", 0)
        if (isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer))
                or n_episodes < 0):
            raise ValueError(
                f"inconsistent state dict: n_episodes must be an int >= 0; got {n_episodes!r}")
        rng = rng_from_state(state["rng"])
        profile = SkillProfile.coerce(state.get("profile"))
        structure_seed = int(state.get("structure_seed", self.structure_seed))
        structure = None
        if not profile.is_reference:
            structure = draw_structure(profile, structure_seed, self.n_dims, k,
                                       self.task_space.shape[0])
        starts = {0} if structure is None else set(structure.starts.tolist())
        count_keys = self._keys(cc) if cc.shape[0] else []
        unlocked = set(self._keys(uc)) if uc.shape[0] else set()
        if not starts <= unlocked or not set(count_keys) <= unlocked:
            raise ValueError(
                "inconsistent state dict: counted cubes must be unlocked, start cubes too"
            )
        self.profile, self.structure_seed, self._structure = profile, structure_seed, structure
        self.mastered_threshold = _mastered_threshold(profile)
        self._plain = profile.is_reference
        self._counts = dict(zip(count_keys, counts.tolist()))
        self._unlocked = unlocked
        self._n_mastered = int(np.count_nonzero(counts > profile.unlock_count))
        self.n_episodes = int(n_episodes)
        self.rng = rng

    def __repr__(self) -> str:
        prof = "" if self._plain else f", profile={self.profile.name!r}"
        return (
            f"ToyStudent(n_dims={self.n_dims}, cubes_per_dim={self.cubes_per_dim}, "
            f"irrelevant_dims={self.irrelevant_dims}{prof})"
        )


#: VectorToyStudent keeps dense per-student arrays while num_students * max cubes stays below.
DENSE_LIMIT = 1 << 24


class VectorToyStudent:
    """``num_students`` independent toy students stepped together in numpy.

    Row ``b`` behaves exactly like a :class:`ToyStudent` with ``cubes_per_dim[b]`` given the
    same tasks. Student ``b`` plays ``tasks[b]`` in :meth:`run_episodes_batch`. While
    ``num_students * max_b cubes_per_dim[b] ** n_dims <= 2**24`` the state is two dense arrays
    (counts int32 and unlocked bool, shape ``(num_students, max cubes)``) and a step is a few
    vectorised operations (under 0.1 ms for 1024 students on the 2-D toy space); otherwise it
    holds one sparse :class:`ToyStudent` per row and loops (same results, slower).

    Parameters
    ----------
    num_students:
        Number of students ``B``, in [1, 2**20].
    n_dims, irrelevant_dims:
        As for :class:`ToyStudent` (shared by all rows: one task space).
    cubes_per_dim:
        An int for all rows, or an int array of shape ``(B,)`` (one per student).
    seed:
        Non-negative int or None; seeds the generator that draws the rows' layout seeds.
    profiles:
        None (every row the paper's toy), one profile (name, dict or
        :class:`~teacher_student_env.toy_profiles.SkillProfile`) for all rows, or a sequence
        of ``B``. Row ``b`` then behaves exactly like
        ``ToyStudent(n_dims, cubes_per_dim[b], irrelevant_dims, seed=structure_seeds[b],
        profile=profiles[b])`` (:meth:`student` builds that twin).
    structure_seeds:
        ``(B,)`` non-negative ints: each row's layout seed (default: drawn from ``seed``).
    """

    def __init__(
        self,
        num_students: int,
        n_dims: int = 2,
        cubes_per_dim: int | Sequence[int] | np.ndarray = 10,
        irrelevant_dims: int = 0,
        seed: int | None = None,
        profiles: Any = None,
        structure_seeds: Any = None,
    ) -> None:
        self.num_students = check_int("num_students", num_students, 1, 1 << 20)
        self.n_dims = check_int("n_dims", n_dims, 1, MAX_N_DIMS)
        self.irrelevant_dims = check_int("irrelevant_dims", irrelevant_dims, 0, MAX_IRRELEVANT_DIMS)
        self.seed = check_seed(seed)
        self.rng = np.random.default_rng(self.seed)
        self.task_space = _toy_task_space(self.n_dims, self.irrelevant_dims)
        self._codes_T_cache: np.ndarray | None = None
        self._rows = np.arange(self.num_students)
        ks = self._check_cubes(cubes_per_dim, self.num_students)
        self._profiles = self._check_profiles(profiles, self.num_students)
        self._seeds = self._check_seeds(structure_seeds, self.num_students)
        self._configure(ks)

    def _check_profiles(self, profiles: Any, n: int) -> list[SkillProfile]:
        if profiles is None or isinstance(profiles, (str, dict, SkillProfile)):
            return [SkillProfile.coerce(profiles)] * n
        out = [SkillProfile.coerce(p) for p in profiles]
        if len(out) != n:
            raise ValueError(f"profiles must be one profile or a sequence of {n}; got {len(out)}")
        return out

    def _check_seeds(self, seeds: Any, n: int) -> np.ndarray:
        if seeds is None:
            return self.rng.integers(0, 1 << 62, n)
        arr = np.asarray(seeds)
        if arr.shape != (n,) or arr.dtype.kind not in "iu" or (arr.size and arr.min() < 0):
            raise ValueError(f"structure_seeds must be {n} non-negative ints; got {seeds!r}")
        return arr.astype(np.int64)

    # ------------------------------------------------------------------ layout
    def _check_cubes(self, cubes_per_dim: Any, n: int) -> np.ndarray:
        if isinstance(cubes_per_dim, (int, np.integer)) and not isinstance(cubes_per_dim, bool):
            check_int("cubes_per_dim", cubes_per_dim, 1, MAX_CUBES_PER_DIM)
            return np.full(n, int(cubes_per_dim), dtype=np.int64)
        arr = np.asarray(cubes_per_dim)
        if arr.shape != (n,) or arr.dtype.kind not in "iu":
            raise ValueError(
                f"cubes_per_dim must be an int or an int array of shape ({n},); "
                f"got {cubes_per_dim!r}"
            )
        if arr.min() < 1 or arr.max() > MAX_CUBES_PER_DIM:
            raise ValueError(f"cubes_per_dim must be in [1, {MAX_CUBES_PER_DIM}]; got {arr}")
        return arr.astype(np.int64)

    def _configure(self, ks: np.ndarray) -> None:
        """Fresh students with cubes_per_dim ``ks`` (B,), choosing the storage mode."""
        self.cubes_per_dim = ks.copy()
        max_k = int(ks.max())
        width = max_k**self.n_dims
        self._dense = self.num_students * width <= DENSE_LIMIT
        self.n_episodes = np.zeros(self.num_students, dtype=np.int64)
        self._profiled = any(not p.is_reference for p in self._profiles)
        if self._dense:
            self._width = width
            self._counts = np.zeros((self.num_students, width), dtype=np.int32)
            self._unlocked = np.zeros((self.num_students, width), dtype=bool)
            self._unlocked[:, 0] = True
            self._n_unlocked = np.ones(self.num_students, dtype=np.int64)
            self._n_mastered = np.zeros(self.num_students, dtype=np.int64)
            self._set_geometry()
            self._students: list[ToyStudent] | None = None
            if self._profiled:
                self._setup_profiles(self._rows)
        else:
            self._students = [self._make_row(b, int(k)) for b, k in enumerate(ks.tolist())]

    def _make_row(self, b: int, k: int) -> ToyStudent:
        return ToyStudent(self.n_dims, k, self.irrelevant_dims, seed=int(self._seeds[b]),
                          profile=self._profiles[b])

    # ------------------------------------------------------------------ profiles (dense)
    def _setup_profiles(self, rows: np.ndarray) -> None:
        """Per-row profile arrays for ``rows`` (allocated on first use), then their initial
        state. Rows with the reference profile get the identity layout."""
        B, n, W = self.num_students, self.n_dims, self._width
        d = self.task_space.shape[0]
        if not hasattr(self, "_u") or self._rel.shape != (B, n) or self._relabel_w != W:
            self._rel = np.broadcast_to(np.arange(n, dtype=np.int64), (B, n)).copy()
            self._mirror = np.zeros((B, n), dtype=bool)
            self._relabel_w = W
            self._relabel = np.broadcast_to(np.arange(W, dtype=np.int64), (B, W)).copy()
            self._feasible = np.ones((B, W), dtype=bool)
            self._u = np.full(B, UNLOCK_COUNT, dtype=np.int64)
            self._mc = np.full(B, MAX_COUNT, dtype=np.int64)
            self._noise = np.zeros(B)
            self._noise_key = np.zeros(B, dtype=np.uint64)
            self._every = np.zeros(B, dtype=np.int64)
            self._lo = np.zeros(B)
            self._span = np.ones(B)
            self._spread_all = np.zeros(B, dtype=bool)
            self._rotated = np.zeros(B, dtype=bool)
            self._rot_a = np.ones(B)
            self._rot_b = np.zeros(B)
            self._uneven = np.zeros(B, dtype=bool)
            self._edges = np.full((B, n, max(int(self.cubes_per_dim.max()) - 1, 0)), np.inf)
            self._starts: list[np.ndarray] = [np.zeros(1, dtype=np.int64)] * B
            self._trivial: list[np.ndarray] = [np.zeros(0, dtype=np.int64)] * B
            init, rows = rows, self._rows  # tables for all rows, initial state for `rows`
        else:
            init = rows
        for b in rows.tolist():
            prof, k = self._profiles[b], int(self.cubes_per_dim[b])
            nk = k**n
            if prof.is_reference:
                st = None
            else:
                st = draw_structure(prof, int(self._seeds[b]), n, k, d)
            self._rel[b] = np.arange(n) if st is None else st.relevant
            self._mirror[b] = False if st is None else st.mirror
            self._relabel[b] = np.arange(W)
            if st is not None and st.relabel is not None:
                self._relabel[b, :nk] = st.relabel
            self._feasible[b] = True
            if st is not None and st.feasible is not None:
                self._feasible[b, :nk] = st.feasible
            self._u[b], self._mc[b] = prof.unlock_count, prof.max_count
            self._noise[b] = prof.noise
            self._noise_key[b] = 0 if st is None else noise_key(st.noise_seed)
            self._every[b] = prof.forget_every
            lo, hi = prof.return_range
            self._lo[b], self._span[b] = lo, hi - lo
            self._spread_all[b] = prof.spread == "all"
            rot = None if st is None else st.rot
            self._rotated[b] = rot is not None
            self._rot_a[b], self._rot_b[b] = (1.0, 0.0) if rot is None else rot
            edges = None if st is None else st.edges
            self._uneven[b] = edges is not None
            if self._edges.shape[2] < k - 1:  # a reset to more cubes than at allocation
                pad = ((0, 0), (0, 0), (0, k - 1 - self._edges.shape[2]))
                self._edges = np.pad(self._edges, pad, constant_values=np.inf)
            self._edges[b] = np.inf
            if edges is not None:
                self._edges[b, :, : k - 1] = edges
            self._starts[b] = np.zeros(1, dtype=np.int64) if st is None else st.starts
            self._trivial[b] = np.zeros(0, dtype=np.int64) if st is None else st.trivial
        self._any_permuted = bool((self._rel != np.arange(n)).any())
        self._any_mirror = bool(self._mirror.any())
        self._any_relabel = any(p.rugged for p in self._profiles)
        self._any_rot = bool(self._rotated.any())
        self._any_edges = bool(self._uneven.any())
        self._noisy = np.flatnonzero(self._noise)
        self._any_every = bool(self._every.any())
        self._sync_forget()
        self._any_range = bool((self._lo != 0).any() or (self._span != 1).any())
        self._init_rows(init)

    def _sync_forget(self) -> None:
        """Episode number of each row's next forgetting reset (int64 max: never)."""
        every = np.maximum(self._every, 1)
        nxt = (self.n_episodes // every + 1) * every
        self._next_forget = np.where(self._every > 0, nxt, np.iinfo(np.int64).max)

    def _init_rows(self, rows: np.ndarray) -> None:
        """Rows back to their profile's initial state (counts and unlocked cubes)."""
        if rows.size == 0:
            return
        self._counts[rows] = 0
        self._unlocked[rows] = False
        for b in rows.tolist():
            self._unlocked[b, self._starts[b]] = True
            triv = self._trivial[b]
            if triv.size:
                self._counts[b, triv] = self._mc[b]
                self._unlocked[b, triv] = True
        self._n_unlocked[rows] = self._unlocked[rows].sum(axis=1)
        self._n_mastered[rows] = 0
        for b in rows.tolist():
            triv = self._trivial[b]
            if triv.size:
                self._unlock_profiled(np.full(triv.size, b), triv)
                self._n_mastered[b] = triv.size if self._mc[b] > self._u[b] else 0

    def _unlock_profiled(self, b: np.ndarray, latent: np.ndarray) -> None:
        """Unlock the latent neighbours (upper or all, per row) of cubes ``latent`` (m,) of
        rows ``b`` (m,), where the row's layout allows."""
        n = self.n_dims
        k = self.cubes_per_dim[b][:, None]
        idx = (latent[:, None] // k ** np.arange(n, dtype=np.int64)) % k  # (m, n)
        for spread_all, codes in ((False, _neighbour_codes(n).astype(np.int64)),
                                  (True, _all_neighbour_codes(n))):
            sel = np.flatnonzero(self._spread_all[b] == spread_all)
            if sel.size == 0:
                continue
            nb = idx[sel, None, :] + codes[None, :, :]  # (s, c, n)
            ok = ((nb >= 0) & (nb < k[sel, :, None])).all(axis=2)
            tgt = (nb * self._strides[b[sel]][:, None, :]).sum(axis=2)
            rr = np.broadcast_to(b[sel][:, None], tgt.shape)[ok]
            tt = tgt[ok]
            keep = self._feasible[rr, tt]
            rr, tt = rr[keep], tt[keep]
            newly = ~self._unlocked[rr, tt]
            self._unlocked[rr, tt] = True
            # the same cube may be unlocked twice in one call: count it once
            if newly.any():
                u = np.unique(rr[newly] * self._width + tt[newly])
                self._n_unlocked += np.bincount(u // self._width, minlength=self.num_students)

    def _step_profiled(self, arr: np.ndarray) -> np.ndarray:
        """:meth:`run_episodes_batch` for dense rows with profiles (see ToyStudent)."""
        n = self.n_dims
        x = arr[self._rows[:, None], self._rel] if self._any_permuted else arr[:, :n]
        if self._any_rot:
            xr, off = rotate_pairs(x, self._rot_a, self._rot_b)
            np.clip(xr, 0.0, 1.0, out=xr)
            x = np.where(self._rotated[:, None], xr, x)
            off &= self._rotated
        idx = (x * self._k_col).astype(np.int64)
        np.minimum(idx, self._kmax_col, out=idx)
        if self._any_edges:
            idx = np.where(self._uneven[:, None], edge_index(x, self._edges), idx)
        if self._any_mirror:
            idx = np.where(self._mirror, self._kmax_col - idx, idx)
        strides = self._strides
        flat = idx[:, 0] * strides[:, 0]
        for i in range(1, n):
            flat += idx[:, i] * strides[:, i]
        if self._any_relabel:
            flat = self._relabel.reshape(-1).take(flat + self._row_offsets)
        g = flat + self._row_offsets
        counts = self._counts.reshape(-1)
        u = self._unlocked.reshape(-1).take(g)
        if self._any_rot:
            u &= ~off  # off the rotated grid: nothing counted, the floor return
        c = counts.take(g)
        c += u
        counts[g] = c
        ev = c == self._u
        ev &= u
        if ev.any():
            rows = np.flatnonzero(ev)
            self._unlock_profiled(rows, flat[rows])
        m = c == self._u + 1
        m &= u
        self._n_mastered += m
        np.minimum(c, self._mc, out=c)
        c *= u
        r = c / self._mc
        self.n_episodes += 1
        if self._noisy.size:
            nz = self._noisy
            r[nz] += self._noise[nz] * hash_normal_keyed(self._noise_key[nz], self.n_episodes[nz])
        if self._any_range:
            r = self._lo + self._span * r
        if self._any_every:
            due = self.n_episodes >= self._next_forget
            if due.any():
                hit = np.flatnonzero(due)
                self._init_rows(hit)
                self._next_forget[hit] += self._every[hit]
        return r

    def _set_geometry(self) -> None:
        ks = self.cubes_per_dim
        self._k_col = ks[:, None].astype(np.float64)
        self._kmax_col = (ks - 1)[:, None]
        self._strides = ks[:, None] ** np.arange(self.n_dims, dtype=np.int64)[None, :]
        self._totals = (ks**self.n_dims).astype(np.float64)
        self._row_offsets = np.arange(self.num_students, dtype=np.int64) * self._width

    @property
    def dense(self) -> bool:
        """True while the state is held in dense numpy arrays."""
        return self._dense

    @property
    def n_cubes(self) -> np.ndarray:
        """Total cubes per student, ``cubes_per_dim ** n_dims``: int64 ``(B,)`` (object dtype
        when some count exceeds int64)."""
        return np.asarray([int(k) ** self.n_dims for k in self.cubes_per_dim.tolist()],
                          dtype=object if not self._dense else np.int64)

    def _index(self, tasks: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Flat cube index per task; ``tasks`` (B, d) or (B, m, d)."""
        k_col, kmax, strides = self._k_col, self._kmax_col, self._strides
        if rows is not None:
            k_col, kmax, strides = k_col[rows], kmax[rows], strides[rows]
        if tasks.ndim == 3:
            idx = np.floor(tasks[:, :, : self.n_dims] * k_col[:, :, None]).astype(np.int64)
            np.minimum(idx, kmax[:, :, None], out=idx)
            return (idx * strides[:, None, :]).sum(axis=2)
        idx = np.floor(tasks[:, : self.n_dims] * k_col).astype(np.int64)
        np.minimum(idx, kmax, out=idx)
        return idx, (idx * strides).sum(axis=1)  # type: ignore[return-value]

    # ------------------------------------------------------------------ episodes
    def _check_batch(self, tasks: Any, validate: bool) -> np.ndarray:
        if validate:
            arr = _unit_tasks(tasks, self.task_space, batched=True)
        else:
            arr = np.asarray(tasks, dtype=np.float64)
        if arr.shape != (self.num_students, self.task_space.shape[0]):
            raise ValueError(
                f"tasks must have shape ({self.num_students}, {self.task_space.shape[0]}), one "
                f"task per student; got shape {arr.shape}"
            )
        return arr

    def run_episodes_batch(self, tasks: Any, *, validate: bool = True) -> np.ndarray:
        """Student ``b`` plays ``tasks[b]`` (shape ``(B, d)``) and learns; returns ``(B,)``
        rewards in [0, 1].

        ``validate=False`` skips the bounds check (for callers whose tasks are already inside
        [0, 1]^d, e.g. denormalised actions); out-of-range tasks then give undefined results.
        """
        arr = self._check_batch(tasks, validate)
        if not self._dense:
            assert self._students is not None
            self.n_episodes += 1
            return np.asarray([s.run_episode(t) for s, t in zip(self._students, arr)])
        if self._profiled:
            return self._step_profiled(arr)
        self.n_episodes += 1
        n = self.n_dims
        idx = (arr[:, :n] * self._k_col).astype(np.int64)  # truncation = floor for p >= 0
        np.minimum(idx, self._kmax_col, out=idx)
        strides = self._strides
        flat = idx[:, 0] * strides[:, 0]
        for i in range(1, n):
            flat += idx[:, i] * strides[:, i]
        g = flat + self._row_offsets  # index into the raveled (B * W) arrays
        counts = self._counts.reshape(-1)
        u = self._unlocked.reshape(-1).take(g)
        c = counts.take(g)
        c += u
        counts[g] = c
        ev = c == UNLOCK_COUNT
        ev &= u
        if ev.any():
            self._unlock_above(np.flatnonzero(ev), idx[ev], flat[ev])
        m = c == MASTERED_COUNT + 1
        m &= u
        self._n_mastered += m
        np.minimum(c, MAX_COUNT, out=c)
        c *= u
        return c / MAX_COUNT

    @property
    def _codes_T(self) -> np.ndarray:
        """Neighbour codes ``(n_dims, 2**n_dims - 1)`` int64, built on the first unlock."""
        if self._codes_T_cache is None:
            self._codes_T_cache = _neighbour_codes(self.n_dims).T.astype(np.int64)
        return self._codes_T_cache

    def _unlock_above(self, b: np.ndarray, idx: np.ndarray, flat: np.ndarray) -> None:
        at_top = (idx == self._kmax_col[b]).astype(np.int64)  # (m, n)
        valid = (at_top @ self._codes_T) == 0  # (m, 2**n - 1)
        targets = flat[:, None] + self._strides[b] @ self._codes_T
        rr = np.broadcast_to(b[:, None], targets.shape)[valid]
        tt = targets[valid]
        newly = ~self._unlocked[rr, tt]
        self._unlocked[rr, tt] = True
        self._n_unlocked += np.bincount(rr[newly], minlength=self.num_students)

    def evaluate(self, tasks: Any) -> np.ndarray:
        """Rewards without learning. ``tasks`` of shape ``(B, d)`` (student ``b`` scores
        ``tasks[b]``) gives ``(B,)``; ``(B, m, d)`` gives ``(B, m)``."""
        arr = np.asarray(tasks, dtype=np.float64)
        B, d = self.num_students, self.task_space.shape[0]
        if arr.ndim == 3 and arr.shape[0] == B and arr.shape[2] == d:
            flat_tasks = check_tasks(arr.reshape(-1, d), self.task_space)
            arr3 = flat_tasks.reshape(arr.shape)
        else:
            arr3 = self._check_batch(arr, True)[:, None, :]
        if not self._dense:
            assert self._students is not None
            out = np.stack([s.evaluate(t) for s, t in zip(self._students, arr3)])
        elif self._profiled:
            flat, on = self._latent3(arr3)
            rows = self._rows[:, None]
            mc = self._mc[:, None]
            c = np.minimum(self._counts[rows, flat] + 1, mc) * (self._unlocked[rows, flat] & on)
            out = self._lo[:, None] + self._span[:, None] * (c / mc)
        else:
            flat = self._index(arr3)
            rows = self._rows[:, None]
            c = np.minimum(self._counts[rows, flat] + 1, MAX_COUNT) * self._unlocked[rows, flat]
            out = c / MAX_COUNT
        return out if arr.ndim == 3 else out[:, 0]

    def _latent3(self, tasks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Latent flat cube of tasks ``(B, m, d)`` under each row's layout, ``(B, m)``, and
        whether each task is on the grid (False off a rotated grid), bool ``(B, m)``."""
        n = self.n_dims
        rel = np.broadcast_to(self._rel[:, None, :], tasks.shape[:2] + (n,))
        x = np.take_along_axis(tasks, rel, axis=2)
        on = np.ones(x.shape[:2], dtype=bool)
        if self._any_rot:
            xr, off = rotate_pairs(x, self._rot_a[:, None], self._rot_b[:, None])
            np.clip(xr, 0.0, 1.0, out=xr)
            x = np.where(self._rotated[:, None, None], xr, x)
            on = ~(off & self._rotated[:, None])
        idx = np.floor(x * self._k_col[:, :, None]).astype(np.int64)
        np.minimum(idx, self._kmax_col[:, :, None], out=idx)
        if self._any_edges:
            ie = edge_index(x, self._edges[:, None, :, :])
            idx = np.where(self._uneven[:, None, None], ie, idx)
        idx = np.where(self._mirror[:, None, :], self._kmax_col[:, :, None] - idx, idx)
        flat = (idx * self._strides[:, None, :]).sum(axis=2)
        return np.take_along_axis(self._relabel, flat, axis=1), on

    # ------------------------------------------------------------------ metrics
    def percent_unlocked(self) -> np.ndarray:
        """Per student, the percentage (0-100) of its cubes where a task gets reward > 0: (B,)."""
        if not self._dense:
            assert self._students is not None
            return np.asarray([s.percent_unlocked() for s in self._students])
        return 100.0 * (self._n_unlocked / self._totals)

    def percent_mastered(self) -> np.ndarray:
        """Per student, the percentage (0-100) of its cubes with more than 75 tasks: (B,)."""
        if not self._dense:
            assert self._students is not None
            return np.asarray([s.percent_mastered() for s in self._students])
        return 100.0 * (self._n_mastered / self._totals)

    # ------------------------------------------------------------------ resets
    def _selection(self, which: Any) -> np.ndarray:
        arr = np.asarray(which)
        if arr.dtype == bool:
            if arr.shape != (self.num_students,):
                raise ValueError(
                    f"mask_or_indices as a mask must have shape ({self.num_students},); "
                    f"got {arr.shape}"
                )
            return np.flatnonzero(arr)
        if arr.dtype.kind not in "iu" or arr.ndim > 1:
            raise ValueError("mask_or_indices must be a bool mask (B,) or an int index array")
        sel = arr.reshape(-1).astype(np.int64)
        if sel.size and (sel.min() < 0 or sel.max() >= self.num_students):
            raise ValueError(
                f"mask_or_indices holds indices outside [0, {self.num_students - 1}]: {sel}"
            )
        return sel

    def reset_students(
        self,
        mask_or_indices: Any,
        cubes_per_dim: Any = None,
        *,
        profiles: Any = None,
        structure_seeds: Any = None,
    ) -> None:
        """Reset the selected students to fresh (their profile's initial state).

        ``mask_or_indices``: bool mask ``(B,)`` or int indices. ``cubes_per_dim``: None (keep),
        an int for all selected, or an int array with one entry per selected student or of
        shape ``(B,)`` (then the selected entries are used). ``profiles`` (one profile, or one
        per selected student) and ``structure_seeds`` (one int per selected student) replace
        the selected rows' profiles and layout seeds; None keeps them.
        """
        sel = self._selection(mask_or_indices)
        if sel.size == 0:
            return
        if profiles is not None:
            new_p = self._check_profiles(profiles, sel.size)
            for b, p in zip(sel.tolist(), new_p):
                self._profiles[b] = p
        if structure_seeds is not None:
            self._seeds[sel] = self._check_seeds(structure_seeds, sel.size)
        was_profiled = self._profiled
        self._profiled = any(not p.is_reference for p in self._profiles)
        new_k = self.cubes_per_dim.copy()
        if cubes_per_dim is not None:
            if isinstance(cubes_per_dim, (int, np.integer)) and not isinstance(cubes_per_dim, bool):
                new_k[sel] = self._check_cubes(cubes_per_dim, sel.size)
            else:
                arr = np.asarray(cubes_per_dim)
                if arr.shape == (self.num_students,):
                    new_k[sel] = self._check_cubes(arr, self.num_students)[sel]
                else:
                    new_k[sel] = self._check_cubes(arr, sel.size)
        if self._dense:
            width = int(new_k.max()) ** self.n_dims
            if width > self._width:
                if self.num_students * width > DENSE_LIMIT:
                    self._to_students()
                else:
                    pad = ((0, 0), (0, width - self._width))
                    self._counts = np.pad(self._counts, pad)
                    self._unlocked = np.pad(self._unlocked, pad)
                    self._width = width
        self.cubes_per_dim = new_k
        self.n_episodes[sel] = 0
        if self._dense:
            self._set_geometry()
            if self._profiled or was_profiled:
                self._setup_profiles(sel)
            else:
                self._counts[sel] = 0
                self._unlocked[sel] = False
                self._unlocked[sel, 0] = True
                self._n_unlocked[sel] = 1
                self._n_mastered[sel] = 0
        else:
            assert self._students is not None
            for b in sel.tolist():
                self._students[b] = self._make_row(b, int(new_k[b]))

    def _to_students(self) -> None:
        """Switch from dense arrays to one ToyStudent per row (same state)."""
        self._students = [self.student(b) for b in range(self.num_students)]
        self._dense = False
        del self._counts, self._unlocked

    # ------------------------------------------------------------------ conversion
    def student(self, b: int) -> ToyStudent:
        """A :class:`ToyStudent` holding a copy of row ``b``'s state."""
        b = check_int("b", b, 0, self.num_students - 1)
        k = int(self.cubes_per_dim[b])
        toy = self._make_row(b, k)
        if not self._dense:
            assert self._students is not None
            toy.load_state_dict(self._students[b].state_dict())
            return toy
        state = toy.state_dict()
        nz = np.flatnonzero(self._counts[b])
        un = np.flatnonzero(self._unlocked[b])
        state["count_cubes"] = self._unravel(nz, k)
        state["counts"] = self._counts[b, nz].astype(np.int64)
        state["unlocked_cubes"] = self._unravel(un, k)
        state["n_episodes"] = int(self.n_episodes[b])
        toy.load_state_dict(state)
        return toy

    def _unravel(self, flat: np.ndarray, k: int) -> np.ndarray:
        return (flat[:, None] // (k ** np.arange(self.n_dims, dtype=np.int64))) % k

    def _set_row(self, b: int, toy_state: dict[str, Any]) -> None:
        k = int(self.cubes_per_dim[b])
        strides = k ** np.arange(self.n_dims, dtype=np.int64)
        cc = np.asarray(toy_state["count_cubes"], dtype=np.int64).reshape(-1, self.n_dims)
        uc = np.asarray(toy_state["unlocked_cubes"], dtype=np.int64).reshape(-1, self.n_dims)
        counts = np.asarray(toy_state["counts"], dtype=np.int64)
        self._counts[b] = 0
        self._unlocked[b] = False
        self._counts[b, cc @ strides] = counts
        self._unlocked[b, uc @ strides] = True
        self._n_unlocked[b] = uc.shape[0]
        self._n_mastered[b] = int(np.count_nonzero(counts > self._profiles[b].unlock_count))
        self.n_episodes[b] = int(toy_state.get("n_episodes", 0))

    # ------------------------------------------------------------------ state dict
    def state_dict(self) -> dict[str, Any]:
        """Plain data: configuration, ``cubes_per_dim`` ``(B,)`` and either the dense arrays
        (``counts`` int32 and ``unlocked`` bool, ``(B, W)``) or one ToyStudent state per row."""
        state: dict[str, Any] = {
            "format": STATE_FORMAT,
            "student": "VectorToyStudent",
            "num_students": self.num_students,
            "n_dims": self.n_dims,
            "irrelevant_dims": self.irrelevant_dims,
            "cubes_per_dim": self.cubes_per_dim.copy(),
            "seed": self.seed,
            "rng": rng_state(self.rng),
            "profiles": [p.to_dict() for p in self._profiles],
            "structure_seeds": self._seeds.copy(),
            "n_episodes": self.n_episodes.copy(),
        }
        if self._dense:
            state["counts"] = self._counts.copy()
            state["unlocked"] = self._unlocked.copy()
        else:
            assert self._students is not None
            state["students"] = [s.state_dict() for s in self._students]
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output of a VectorToyStudent with the same
        ``num_students``, ``n_dims`` and ``irrelevant_dims``; ValueError otherwise (this
        object is then unchanged)."""
        if not isinstance(state, dict) or state.get("student") != "VectorToyStudent":
            raise ValueError("state must be a dict from VectorToyStudent.state_dict()")
        cfg = (state.get("num_students"), state.get("n_dims"), state.get("irrelevant_dims"))
        mine = (self.num_students, self.n_dims, self.irrelevant_dims)
        if cfg != mine:
            raise ValueError(
                f"state dict configuration (num_students, n_dims, irrelevant_dims)={cfg} "
                f"differs from this student's {mine}"
            )
        ks = self._check_cubes(np.asarray(state["cubes_per_dim"]), self.num_students)
        rng = rng_from_state(state["rng"])
        profiles = [SkillProfile.coerce(p) for p in state.get("profiles", [None] * len(ks))]
        seeds = state.get("structure_seeds")
        seeds = self._seeds if seeds is None else np.asarray(seeds, dtype=np.int64)
        new = VectorToyStudent(self.num_students, self.n_dims, ks, self.irrelevant_dims,
                               profiles=profiles, structure_seeds=seeds)
        if "students" in state:
            toys = state["students"]
            if len(toys) != self.num_students:
                raise ValueError("inconsistent state dict: one student state per row expected")
            if not new._dense:
                for b, st in enumerate(toys):
                    new._students[b].load_state_dict(st)  # type: ignore[index]
            else:
                for b, st in enumerate(toys):
                    new._make_row(b, int(ks[b])).load_state_dict(st)  # validates
                    new._set_row(b, st)
                if new._profiled:
                    new._sync_forget()
        else:
            counts = np.asarray(state["counts"])
            unlocked = np.asarray(state["unlocked"], dtype=bool)
            if counts.ndim != 2 or counts.shape != unlocked.shape or counts.shape[0] != self.num_students:
                raise ValueError("inconsistent state dict: counts and unlocked must be (B, W)")
            need = int(ks.max()) ** self.n_dims
            if counts.shape[1] < need or counts.min() < 0:
                raise ValueError("inconsistent state dict: counts too narrow or negative")
            starts = [np.zeros(1, dtype=np.int64)] * len(ks)
            if new._profiled:
                starts = new._starts
            if not all(unlocked[b, starts[b]].all() for b in range(len(ks))):
                raise ValueError("inconsistent state dict: the start cubes must be unlocked")
            if new._dense:
                new._counts[:] = counts[:, : new._width]
                new._unlocked[:] = unlocked[:, : new._width]
                new._n_unlocked = unlocked.sum(axis=1).astype(np.int64)
                u = np.asarray([p.unlock_count for p in profiles], dtype=np.int64)
                new._n_mastered = (counts > u[:, None]).sum(axis=1).astype(np.int64)
                new.n_episodes = np.asarray(
                    state.get("n_episodes", np.zeros(len(ks))), dtype=np.int64
                ).copy()
                if new._profiled:
                    new._sync_forget()
            else:  # pragma: no cover - a dense state always fits a dense layout
                raise ValueError("inconsistent state dict: dense arrays for a sparse layout")
        new.rng = rng
        new.seed = state.get("seed", self.seed)
        self.__dict__.update(new.__dict__)

    def __repr__(self) -> str:
        ks = np.unique(self.cubes_per_dim).tolist()
        return (
            f"VectorToyStudent(num_students={self.num_students}, n_dims={self.n_dims}, "
            f"cubes_per_dim={ks[0] if len(ks) == 1 else ks}, irrelevant_dims={self.irrelevant_dims})"
        )
