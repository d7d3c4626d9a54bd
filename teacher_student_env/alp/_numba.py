"""Compiled nearest-neighbour search for :class:`~teacher_student_env.alp.vector.VectorNearestALP`.

Imported only for ``method="numba"`` (the optional ``fast`` extra: ``pip install
'teacher-student-env[fast]'``); without numba the numpy methods of ``alp.vector`` give the
same indices.

Each history ``b`` keeps its tasks row-contiguously (``hist[b, i]``, ``(B, capacity, d)``) and,
for ``d <= 3``, a uniform grid of ``G ** d`` cells over ``[-1, 1]^d`` as linked lists
(``head[b, cell]``: the newest task of the cell, ``link[b, i]``: the next older one), updated in
place at every insertion: no rebuilds, no buffer. A query measures the tasks of the ``3 ** d``
cells around its own; if the best squared distance is not safely below the distance from the
query to the outside of that block (the margin ``1e-12`` of the numpy grid), the history is
searched exhaustively in index order. The distance is ``sum_k (stored_k - query_k) ** 2``
summed in dimension order (float64, no fast-math: the same roundings as
:class:`~teacher_student_env.alp.NearestNeighbourALP`), and ties go to the earliest task. A task
that repeats an earlier one exactly is stored but kept out of the grid (it can never beat the
earlier copy).
"""

from __future__ import annotations

import numpy as np

try:
    import numba
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "alp_method='numba' needs numba: pip install 'teacher-student-env[fast]'"
    ) from exc

__all__ = ["CompiledNearest"]

_MARGIN = 1e-12


@numba.njit(cache=True, nogil=True)
def _exhaustive(hist, b, m, q):  # pragma: no cover - compiled
    d = hist.shape[2]
    best = np.inf
    best_j = -1
    for i in range(m):
        d2 = 0.0
        for k in range(d):
            t = hist[b, i, k] - q[k]
            d2 += t * t
        if d2 < best:  # strict: the earliest of equal distances stays
            best = d2
            best_j = i
    return best_j


@numba.njit(cache=True, nogil=True)
def _nearest_rows(hist, head, link, n, queries, G, use_grid, insert, out):  # pragma: no cover
    """For every row ``b``: ``out[b]`` = nearest stored task to ``queries[b]`` (-1 if none);
    with ``insert``, then store ``queries[b]`` as task ``n[b]`` and increment ``n[b]``."""
    B = queries.shape[0]
    d = queries.shape[1]
    scale = 0.5 * G
    lo = np.empty(d, np.int64)
    hi = np.empty(d, np.int64)
    idx = np.empty(d, np.int64)
    for b in range(B):
        m = n[b]
        q = queries[b]
        best_j = -1
        cell = 0
        if use_grid:
            bound = np.inf
            stride = 1
            for k in range(d):
                u = (q[k] + 1.0) * scale
                f = np.floor(u)
                c = np.int64(f)
                if c < 0:
                    c = 0
                elif c > G - 1:
                    c = G - 1
                frac = u - f
                # a task two or more cells below along k is (frac + 1) cells away, one two or
                # more cells above (2 - frac); none lies beyond the grid's faces
                if c >= 2 and frac + 1.0 < bound:
                    bound = frac + 1.0
                if c <= G - 3 and 2.0 - frac < bound:
                    bound = 2.0 - frac
                lo[k] = max(c - 1, 0)
                hi[k] = min(c + 1, G - 1)
                cell += c * stride
                stride *= G
            if m > 0:
                best = np.inf
                for k in range(d):
                    idx[k] = lo[k]
                while True:  # every cell of the block, dimension 0 fastest
                    flat = 0
                    stride = 1
                    for k in range(d):
                        flat += idx[k] * stride
                        stride *= G
                    i = head[b, flat]
                    while i >= 0:
                        d2 = 0.0
                        for k in range(d):
                            t = hist[b, i, k] - q[k]
                            d2 += t * t
                        if d2 < best or (d2 == best and i < best_j):
                            best = d2
                            best_j = i
                        i = link[b, i]
                    k = 0
                    while k < d:
                        idx[k] += 1
                        if idx[k] <= hi[k]:
                            break
                        idx[k] = lo[k]
                        k += 1
                    if k == d:
                        break
                bound = max(bound * (2.0 / G) - _MARGIN, 0.0)
                if not best < bound * bound:  # something outside the block may be as near
                    best_j = _exhaustive(hist, b, m, q)
        elif m > 0:
            best_j = _exhaustive(hist, b, m, q)
        out[b] = best_j
        if insert:
            for k in range(d):
                hist[b, m, k] = q[k]
            if use_grid:
                repeat = best_j >= 0
                if repeat:
                    for k in range(d):
                        if hist[b, best_j, k] != q[k]:
                            repeat = False
                if not repeat:
                    link[b, m] = head[b, cell]
                    head[b, cell] = m
            n[b] = m + 1


class CompiledNearest:
    """The compiled state and search of ``VectorNearestALP(method="numba")``.

    ``num_rows`` histories of up to ``capacity`` normalised tasks in ``[-1, 1]^dim``;
    ``grid_resolution`` ``G`` cells per dimension (``None``: no grid, exhaustive search).
    """

    def __init__(self, num_rows: int, dim: int, capacity: int, grid_resolution: int | None):
        self.use_grid = grid_resolution is not None
        self.G = int(grid_resolution) if self.use_grid else 1
        self.hist = np.zeros((num_rows, capacity, dim))
        self.n = np.zeros(num_rows, dtype=np.int64)
        cells = self.G**dim if self.use_grid else 1
        self.head = np.full((num_rows, cells), -1, dtype=np.int32)
        self.link = np.full((num_rows, capacity), -1, dtype=np.int32)
        self._out = np.empty(num_rows, dtype=np.int64)

    def reset(self, idx: np.ndarray) -> None:
        self.n[idx] = 0
        self.head[idx] = -1

    def search(self, norm: np.ndarray, insert: bool) -> np.ndarray:
        q = np.ascontiguousarray(norm, dtype=np.float64)
        _nearest_rows(self.hist, self.head, self.link, self.n, q, self.G, self.use_grid,
                      insert, self._out)
        return self._out.copy()
