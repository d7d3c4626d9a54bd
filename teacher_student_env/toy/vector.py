"""VectorToyStudent: many toy students stepped together in numpy (rules:
:mod:`teacher_student_env.toy.rules`; each row behaves exactly as a :class:`ToyStudent`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..checks import check_int, check_seed
from ..serialization import rng_from_state, rng_state
from ..spaces import check_tasks
from .profiles import (
    SkillProfile,
    draw_structure,
    edge_index,
    hash_normal_keyed,
    noise_key,
    rotate_pairs,
)
from .rules import (
    MASTERED_COUNT,
    MAX_COUNT,
    MAX_CUBES_PER_DIM,
    MAX_IRRELEVANT_DIMS,
    MAX_N_DIMS,
    STATE_FORMAT,
    UNLOCK_COUNT,
    _all_neighbour_codes,
    _neighbour_codes,
    _toy_task_space,
    _unit_tasks,
)
from .student import ToyStudent

__all__ = ["DENSE_LIMIT", "VectorToyStudent"]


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
        :class:`~teacher_student_env.toy.profiles.SkillProfile`) for all rows, or a sequence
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
