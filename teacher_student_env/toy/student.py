"""ToyStudent: one simulated student of the toy space (rules: :mod:`teacher_student_env.toy.rules`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from ..checks import check_int, check_seed
from ..serialization import rng_from_state, rng_state
from ..spaces import check_task, check_tasks
from .profiles import (
    SkillProfile,
    Structure,
    draw_structure,
    edge_index,
    hash_normal_keyed,
    noise_key,
    rotate_pairs,
    unrotate_pairs,
)
from .rules import (
    _INT64_SAFE,
    MASTERED_COUNT,
    MAX_COUNT,
    MAX_CUBES_PER_DIM,
    MAX_IRRELEVANT_DIMS,
    MAX_N_DIMS,
    STATE_FORMAT,
    UNLOCK_COUNT,
    _all_neighbour_codes,
    _class_or_instance_method,
    _mastered_threshold,
    _neighbour_codes,
    _toy_task_space,
    _unit_tasks,
)

__all__ = ["ToyStudent"]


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
        A :class:`~teacher_student_env.toy.profiles.SkillProfile`, a profile name
        (``"mirrored"``, ...; see :data:`~teacher_student_env.toy.profiles.PROFILES`) or its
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
        about -150..350), what the walkers declare: every teacher's ``return_bounds`` is the
        profile's ``return_range``, and the Oracle compares raw returns
        (``return_bounds=None``) with the profile's ``success_threshold`` (230 there)."""
        from ..knowledge import SFL_SMALL_BUDGET, merge_declared, toy_knowledge

        profile = getattr(who, "profile", None)
        rr = (0.0, 1.0) if profile is None else tuple(float(x) for x in profile.return_range)
        if rr == (0.0, 1.0):
            own = {"*": {"return_bounds": (0.0, 1.0)}, "oracle": {"success_threshold": 0.5}}
        else:
            own = {"*": {"return_bounds": rr},
                   "oracle": {"return_bounds": None, "success_threshold": float(profile.success_threshold)}}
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
        from ..distributions import GaussianMixture
        from ..knowledge import uniform_target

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
