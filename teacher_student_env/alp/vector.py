"""Exact nearest-neighbour ALP for ``B`` independent histories at once (numpy).

:class:`VectorNearestALP` answers, for each of ``B`` histories, "which earlier task is nearest
to this new one" with exactly the answer of
:class:`~teacher_student_env.alp.nearest.NearestNeighbourALP` (the same squared-distance formula,
``sum_k (stored_k - query_k) ** 2`` in dimension order, and the same tie rule: the earliest
task among equal distances), and then stores the new task.

Three methods give the same indices:

``"brute"``
    every stored task of every history, ``O(B n d)`` a step (the method of the first
    vectorised loop; kept as the reference and for ``d > 3``).
``"grid"`` (default for ``d <= 3`` and capacities from 512)
    each history keeps a uniform grid of ``G ** d`` cells over the normalised task box
    ``[-1, 1]^d`` (``G`` chosen from the capacity so that a cell holds a few tasks at the end
    of a budget) as a compressed cell list (tasks sorted by cell, one start offset per cell),
    rebuilt for all histories every ``rebuild_every`` insertions; the tasks inserted since the
    last rebuild (at most ``rebuild_every``) are searched exhaustively. A query measures the
    tasks of its own cell and of the ``3 ** d - 1`` cells around it; when the best distance is
    not safely below the distance from the query to the outside of that block of cells (a
    margin of ``1e-12`` absorbs the rounding of cell edges), that history alone is searched
    exhaustively. Ties are resolved over the exact squared distances of all candidates, so
    the answer is the brute-force answer.
``"numba"`` (default for every ``d`` when numba is installed: the ``fast`` extra)
    the same grid idea compiled (:mod:`teacher_student_env.alp._numba`): per-history
    cell lists updated in place at each insertion (no rebuilds, no buffer), exhaustive search
    where the block of cells around the query cannot certify the nearest task; for ``d > 3``
    a compiled exhaustive search.
"""

from __future__ import annotations

import warnings

import numpy as np

__all__ = ["VectorNearestALP"]

_MARGIN = 1e-12


def numba_available() -> bool:
    """Whether the compiled method (``method="numba"``) can be used (numba imports).

    A numba that is installed but fails to import is reported with a warning (the numpy
    methods, with the same values, are used instead)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    except Exception as exc:  # noqa: BLE001 - a broken install: say so, then use numpy
        warnings.warn(f"numba is installed but does not import ({exc!r}); the ALP nearest "
                      "neighbour uses the numpy grid instead (same values, slower)",
                      RuntimeWarning, stacklevel=2)
        return False
    return True


class VectorNearestALP:
    """Nearest earlier task for ``B`` histories of normalised tasks in ``[-1, 1]^d``.

    Parameters
    ----------
    num_rows:
        ``B`` (>= 1).
    dim:
        ``d`` (>= 1).
    capacity:
        Tasks a history can hold (>= 1).
    method:
        ``"numba"``, ``"grid"``, ``"brute"`` or ``"auto"`` (``"numba"`` when numba can be
        imported; otherwise the grid for ``d <= 3`` and a capacity of at least
        :attr:`GRID_MIN_CAPACITY`, else brute). Speed only: all give the same indices.
    rebuild_every:
        Insertions between grid rebuilds (speed only).
    """

    GRID_MAX_DIM = 3
    #: ``method="auto"`` uses the grid from this capacity on (below it, exhaustive search over
    #: at most that many tasks is as fast; measured crossover 400-500 at B = 1024)
    GRID_MIN_CAPACITY = 512
    #: Grid resolution: about this many tasks per cell once a history is full.
    CELL_LOAD = 2.0

    def __init__(
        self,
        num_rows: int,
        dim: int,
        capacity: int,
        *,
        method: str = "auto",
        rebuild_every: int = 64,
    ) -> None:
        if method not in ("auto", "numba", "grid", "brute"):
            raise ValueError(
                f"method must be 'auto', 'numba', 'grid' or 'brute'; got {method!r}")
        if num_rows < 1 or dim < 1 or capacity < 1 or rebuild_every < 1:
            raise ValueError("num_rows, dim, capacity and rebuild_every must be >= 1")
        self.B, self.d, self.capacity = int(num_rows), int(dim), int(capacity)
        if method == "auto":
            if numba_available():
                method = "numba"
            else:
                grid = self.d <= self.GRID_MAX_DIM and self.capacity >= self.GRID_MIN_CAPACITY
                method = "grid" if grid else "brute"
        self.method = method
        if method == "numba":
            from ._numba import CompiledNearest

            res = self._grid_resolution() if self.d <= self.GRID_MAX_DIM else None
            self._compiled = CompiledNearest(self.B, self.d, self.capacity, res)
            self.n = self._compiled.n  # (B,) tasks stored per history, updated in place
            return
        self.rebuild_every = int(rebuild_every)
        self._rows = np.arange(self.B)
        self.n = np.zeros(self.B, dtype=np.int64)
        # History per dimension; unused slots hold +inf (never nearest, no mask needed).
        self._width = self.capacity
        self._hist = np.full((self.d, self.B, self.capacity), np.inf)
        if method == "grid":
            self._init_grid()

    def _grid_resolution(self) -> int:
        """Cells per dimension: about :attr:`CELL_LOAD` tasks per cell in a full history."""
        g = round((self.capacity / self.CELL_LOAD) ** (1.0 / self.d))
        return max(1, min(g, 64))

    def _init_grid(self) -> None:
        d, B = self.d, self.B
        self.G = G = self._grid_resolution()
        self.n_cells = nc = G**d
        self._cell_strides = G ** np.arange(d, dtype=np.int64)
        # sort key of each stored task, (cell << shift) | index, int64 max where unused
        self._shift = max(1, int(self.capacity - 1).bit_length())
        key_t = np.int32 if (nc + 1) << self._shift < (1 << 31) else np.int64
        self._key = np.full((B, self.capacity), np.iinfo(key_t).max, dtype=key_t)
        # global slot (b * capacity + i) of the indexed tasks, sorted by (cell, i) in each row,
        # and their coordinates in that order (row b's part begins at b * capacity)
        self._order = np.zeros(B * self.capacity, dtype=np.int64)
        self._sorted = np.zeros((B * self.capacity, d))
        # per row: the start of each cell in _order, then the end of the last cell
        self._cstart = np.zeros((B, nc + 1), dtype=np.int64)
        self._cstart += (self._rows * self.capacity)[:, None]
        self._ccount = np.zeros((B, nc), dtype=np.int64)  # tasks per cell (all inserted)
        self.n_indexed = np.zeros(B, dtype=np.int64)
        # A block of 3^d cells is 3^(d-1) runs of 3 cells consecutive along dimension 0,
        # hence consecutive in _order: run r of cell c covers _cstart[lo[c, r]:hi[c, r]]
        # (lo = hi = nc, an empty run, where it lies outside the grid).
        coords = (np.arange(nc)[:, None] // self._cell_strides[None, :]) % G  # (nc, d)
        if d > 1:
            offs = np.stack(np.meshgrid(*([np.arange(-1, 2)] * (d - 1)), indexing="ij"), -1)
            offs = offs.reshape(-1, d - 1)  # (3^(d-1), d-1)
        else:
            offs = np.zeros((1, 0), dtype=np.int64)
        rest = coords[:, None, 1:] + offs[None, :, :]
        inside = ((rest >= 0) & (rest < G)).all(axis=2)
        base = (rest * self._cell_strides[None, None, 1:]).sum(axis=2)
        first = np.maximum(coords[:, 0] - 1, 0)[:, None] + base
        last = np.minimum(coords[:, 0] + 1, G - 1)[:, None] + base
        self._run_lo = np.where(inside, first, nc)
        self._run_len = np.where(inside, last + 1, nc) - self._run_lo  # in cstart entries
        # the tasks inserted since the last rebuild, contiguous (+inf where unused)
        self._buf = np.full((d, B, self.rebuild_every), np.inf)
        self._row_base = self._rows * self.capacity
        self._buf_base = self._rows * self.rebuild_every
        self._cs_base = (self._rows * (nc + 1))[:, None]
        self._cell_base = self._rows * nc
        self._hist_flat = [self._hist[k].reshape(-1) for k in range(d)]

    # ------------------------------------------------------------------ state
    def reset(self, idx: np.ndarray) -> None:
        """Empty the histories ``idx`` (int indices)."""
        if idx.size == 0:
            return
        if self.method == "numba":
            self._compiled.reset(idx)
            return
        used = int(self.n[idx].max())
        if used:
            self._hist[:, idx, :used] = np.inf
            if self.method == "grid":
                self._key[idx, :used] = np.iinfo(self._key.dtype).max
        self.n[idx] = 0
        if self.method == "grid":
            self.n_indexed[idx] = 0
            self._cstart[idx] = (idx * self.capacity)[:, None]
            self._ccount[idx] = 0
            self._buf[:, idx, :] = np.inf

    def _cells(self, norm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat cell ``(B,)`` of normalised tasks ``(B, d)``, and a lower bound ``(B,)`` on the
        distance from each task to any task stored outside its cell's block (inf where the
        block reaches the grid's edge on every side)."""
        G = self.G
        scale = 0.5 * G
        cell = bound = None
        for k in range(self.d):  # one dimension at a time: 1-D operations on (B,) arrays
            u = norm[:, k] + 1.0
            u *= scale
            f = np.floor(u)
            c = f.astype(np.int64)
            np.clip(c, 0, G - 1, out=c)
            # a task in a cell <= c - 2 along k has u_k < c - 1: it is (frac + 1) cells away,
            # one in a cell >= c + 2 has u_k >= c + 2: (2 - frac) cells away (frac = u - c,
            # the clipped top cell's frac only larger than the value used here)
            u -= f
            b = np.where(c >= 2, u + 1.0, np.inf)
            np.minimum(b, np.where(c <= G - 3, 2.0 - u, np.inf), out=b)
            if k == 0:
                cell, bound = c, b
            else:
                c *= int(self._cell_strides[k])
                cell += c
                np.minimum(bound, b, out=bound)
        bound *= 2.0 / G
        return cell, bound

    def add(self, norm: np.ndarray) -> np.ndarray:
        """The nearest earlier task of each history (as :meth:`nearest`), then store ``norm``
        ``(B, d)`` in every history (none may be full)."""
        if self.method == "numba":
            return self._compiled.search(norm, insert=True)
        n = self.n
        if self.method == "brute":
            j = self.nearest(norm)
            self._hist[:, self._rows, n] = norm.T
            self.n = n + 1
            return j
        cell, bound = self._cells(norm)
        j = self._nearest_grid(norm, cell, bound)
        # a repeat of an earlier task never wins against it (same distances, later index):
        # it stays out of the index (the exhaustive passes still see it)
        old = self._row_base + np.maximum(j, 0)
        new = j >= 0
        for k in range(self.d):
            new &= self._hist_flat[k].take(old) == norm[:, k]
        new = ~new
        slot = self._row_base + n
        for k in range(self.d):
            self._hist_flat[k][slot] = norm[:, k]
        self._key.reshape(-1)[slot[new]] = (cell[new] << self._shift) | n[new]
        self._ccount.reshape(-1)[(self._cell_base + cell)[new]] += 1  # one per row
        self._buf.reshape(self.d, -1)[:, self._buf_base + (n - self.n_indexed)] = norm.T
        self.n = n + 1
        if int((self.n - self.n_indexed).max()) >= self.rebuild_every:
            self._rebuild()
        return j

    def _rebuild(self) -> None:
        """Index every stored task of every history: global slots sorted by (cell, index)."""
        m = int(self.n.max())
        key = self._key[:, :m].copy()
        key.sort(axis=1)  # unused slots (max key) last
        key &= (1 << self._shift) - 1
        # past a row's indexed tasks the order holds junk (never read): capped at the last
        # slot so that it stays inside the row (take's default mode is several times faster
        # than mode="clip")
        np.minimum(key, self.capacity - 1, out=key)
        idx = key + self._row_base[:, None]  # contiguous: take is several times faster
        self._order.reshape(self.B, self.capacity)[:, :m] = idx
        srt = self._sorted.reshape(self.B, self.capacity, self.d)
        for k in range(self.d):
            srt[:, :m, k] = self._hist_flat[k].take(idx)
        np.cumsum(self._ccount, axis=1, out=self._cstart[:, 1:])
        self._cstart[:, 1:] += self._row_base[:, None]
        self._cstart[:, 0] = self._row_base
        self.n_indexed = self.n.copy()
        self._buf.fill(np.inf)

    # ------------------------------------------------------------------ queries
    def _brute(self, norm: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Exhaustive nearest (earliest on ties) of the rows ``rows`` (None: all)."""
        n = self.n if rows is None else self.n[rows]
        n_max = max(1, int(n.max()))
        hist = self._hist[:, :, :n_max] if rows is None else self._hist[:, rows, :n_max]
        q = norm if rows is None else norm[rows]
        d2 = hist[0] - q[:, 0:1]
        d2 *= d2
        for k in range(1, self.d):
            diff = hist[k] - q[:, k : k + 1]
            diff *= diff
            d2 += diff
        return np.argmin(d2, axis=1)

    def nearest(self, norm: np.ndarray) -> np.ndarray:
        """Index of each history's nearest stored task to ``norm[b]`` (earliest on ties);
        ``-1`` for an empty history. ``norm``: ``(B, d)`` normalised tasks."""
        if self.method == "numba":
            return self._compiled.search(norm, insert=False)
        if self.method == "brute":
            j = self._brute(norm)
            return np.where(self.n > 0, j, -1)
        return self._nearest_grid(norm, *self._cells(norm))

    def _nearest_grid(self, norm: np.ndarray, cell: np.ndarray, bound: np.ndarray) -> np.ndarray:
        best_d2, best_j = self._grid_part(norm, cell)
        # buffer: the tasks since the last rebuild, exhaustively (all later than indexed ones)
        kb = int((self.n - self.n_indexed).max())
        if kb:
            buf = self._buf[:, :, :kb]
            d2 = buf[0] - norm[:, 0:1]
            d2 *= d2
            for k in range(1, self.d):
                diff = buf[k] - norm[:, k : k + 1]
                diff *= diff
                d2 += diff
            jb = np.argmin(d2, axis=1)
            b_d2 = d2[self._rows, jb]  # (a gather is cheaper than a second reduction)
            use_buf = b_d2 < best_d2  # ties go to the older, indexed task
            np.copyto(best_d2, b_d2, where=use_buf)
            np.copyto(best_j, self.n_indexed + jb, where=use_buf)
        # indexed tasks outside the block are at least `bound` away
        bound = bound - _MARGIN
        np.maximum(bound, 0.0, out=bound)
        bound *= bound
        ok = best_d2 < bound
        ok |= self.n_indexed == 0
        if not ok.all():
            rows = np.flatnonzero(~ok)
            best_j[rows] = self._brute(norm, rows)
        best_j[self.n == 0] = -1
        return best_j

    def _grid_part(self, norm: np.ndarray, cell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Best (squared distance, index) among the indexed tasks of each query's block
        (inf and -1 where the block holds none)."""
        B = self.B
        lo = self._run_lo[cell] + self._cs_base  # (B, runs)
        cs = self._cstart.reshape(-1)
        starts = cs.take(lo).ravel()
        counts = cs.take(lo + self._run_len[cell]).ravel()
        counts -= starts
        best_d2 = np.full(B, np.inf)
        best_j = np.full(B, -1, dtype=np.int64)
        ends = np.cumsum(counts)
        total = int(ends[-1])
        if total == 0:
            return best_d2, best_j
        starts -= ends
        starts += counts  # start of each run in _order less its offset in the candidates
        pos = np.repeat(starts, counts)
        pos += np.arange(total)
        row_end = ends.reshape(B, -1)[:, -1]
        per_row = np.diff(row_end, prepend=0)
        diff = self._sorted.take(pos, axis=0)  # (total, d), contiguous runs
        diff -= np.repeat(norm, per_row, axis=0)
        diff *= diff
        d2 = diff[:, 0].copy()
        for k in range(1, self.d):
            d2 += diff[:, k]  # the NearestNeighbourALP formula: summed in dimension order
        nz = np.flatnonzero(per_row)
        best_d2[nz] = np.minimum.reduceat(d2, (row_end - per_row)[nz])
        hits = np.flatnonzero(d2 == np.repeat(best_d2, per_row))
        if hits.size == nz.size:  # one candidate at the minimum per row: no tie to break
            best_j[nz] = self._order.take(pos[hits]) - self._row_base[nz]
        else:
            tie = np.full(total, np.iinfo(np.int64).max)
            tie[hits] = self._order.take(pos[hits])
            best_j[nz] = np.minimum.reduceat(tie, (row_end - per_row)[nz]) - self._row_base[nz]
        return best_d2, best_j
