r"""The feasible sensor sets of a budget, as an implicit, indexable sequence.

``SensorSets(N, sizes)`` is the sequence of every subset of ``range(N)`` whose size is in
``sizes``, by size then lexicographically — the order of ``ActivePerceptionPOMDP.sensor_sets()``
— without building it: its length is Σ_k C(N, k), a set's position is computed from its elements
(:meth:`rank`) and the set at a position from the position (:meth:`unrank`, vectorised), and
:meth:`blocks` walks the sequence in bounded pieces. A greedy solve never needs more than the
count and the names of the sets it chose; C(1280, 3) = 3.5·10⁸ sets are never listed.

Unranking: among the k-subsets of {lo, …, N−1} in lexicographic order, the subsets whose smallest
element is below c number C(N−lo, k) − C(N−c, k), so the smallest element of the subset at offset
i is the largest c with C(N−c, k) ≥ C(N−lo, k) − i — a ``searchsorted`` in a column of the table
of binomial coefficients.
"""

from __future__ import annotations

import itertools
import math
from typing import Iterator, Sequence

import numpy as np

__all__ = ["SensorSets"]


class SensorSets(Sequence):
    """The subsets of ``range(n)`` with a size in ``sizes``, by size then lexicographically.

    Parameters
    ----------
    n : int
        Ground set size (sensors).
    sizes : iterable of int
        The allowed set sizes (the budget rule), each in 0..n.
    """

    def __init__(self, n: int, sizes):
        self.n = int(n)
        self.sizes = tuple(sorted(int(k) for k in sizes))
        if any(not 0 <= k <= self.n for k in self.sizes):
            raise ValueError(f"sizes: expected sizes in 0..{self.n}, found {self.sizes}")
        self.counts = tuple(math.comb(self.n, k) for k in self.sizes)
        self.offsets = tuple(itertools.accumulate((0,) + self.counts))
        kmax = max(self.sizes, default=0)
        # C(m, j) for m = 0..n, j = 0..kmax, exact in int64 while the counts fit (checked)
        if math.comb(self.n, min(kmax, self.n // 2)) >= 2 ** 62:
            self._table = None
        else:
            self._table = np.array([[math.comb(m, j) for j in range(kmax + 1)] for m in range(self.n + 1)],
                                   dtype=np.int64).reshape(self.n + 1, kmax + 1)
        # contiguous columns of the table and the offsets/sizes as arrays (``unrank`` runs per walk step)
        self._cols = None if self._table is None else [np.ascontiguousarray(c) for c in self._table.T]
        self._ends = np.asarray(self.offsets[1:], dtype=np.int64)
        self._sizes = np.asarray(self.sizes, dtype=np.intp)

    def __len__(self) -> int:
        return self.offsets[-1]

    def __repr__(self) -> str:
        return f"SensorSets(n={self.n}, sizes={self.sizes})"

    def __iter__(self) -> Iterator[tuple[int, ...]]:
        for k in self.sizes:
            yield from itertools.combinations(range(self.n), k)

    def __contains__(self, item) -> bool:
        try:
            s = tuple(int(x) for x in item)
        except TypeError:
            return False
        return len(s) in self.sizes and list(s) == sorted(set(s)) and all(0 <= x < self.n for x in s)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        i = int(index)
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(f"sensor set index {index} out of range for {len(self)} sets")
        sets, k = self.unrank(np.array([i]))
        return tuple(int(x) for x in sets[0, : k[0]])

    def size_of(self, index) -> np.ndarray:
        """The size of the set at each position ``index`` (array)."""
        idx = np.asarray(index, dtype=np.int64)
        return self._sizes[np.searchsorted(self._ends, idx, side="right")]

    def unrank(self, index) -> tuple[np.ndarray, np.ndarray]:
        """The sets at positions ``index``: (elements (m, kmax), padded with ``n``; sizes (m,))."""
        idx = np.asarray(index, dtype=np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise IndexError(f"sensor set index out of range for {len(self)} sets")
        kmax = max(self.sizes, default=0)
        out = np.full((idx.size, kmax), self.n, dtype=np.intp)
        k_of = self.size_of(idx)
        for g, k in enumerate(self.sizes):
            sel = np.flatnonzero(k_of == k)
            if sel.size == 0 or k == 0:
                continue
            rel = idx[sel] - self.offsets[g]
            if self._table is None:
                out[sel, :k] = [_unrank_one(self.n, k, int(r)) for r in rel]
                continue
            lo = np.zeros(sel.size, dtype=np.int64)
            for j in range(k):
                kk = k - j
                col = self._cols[kk]
                target = col[self.n - lo] - rel
                m = np.searchsorted(col, target, side="left")        # smallest m with C(m, kk) >= target
                c = self.n - m
                rel = rel - (col[self.n - lo] - col[m])
                out[sel, j] = c
                lo = c + 1
        return out, k_of

    def rank(self, sensors) -> int:
        """The position of a sorted sensor tuple (ValueError if it is not in the sequence)."""
        s = tuple(int(x) for x in sensors)
        if s not in self:
            raise ValueError(f"{s} is not a feasible sensor set of {self!r}")
        k = len(s)
        r, lo = self.offsets[self.sizes.index(k)], 0
        for j, c in enumerate(s):
            r += math.comb(self.n - lo, k - j) - math.comb(self.n - c, k - j)
            lo = c + 1
        return r

    def blocks(self, size: int):
        """(first position, k, sets (m, k)) for consecutive pieces of at most ``size`` sets of one
        size each, in sequence order; memory O(size·k)."""
        size = max(1, int(size))
        for g, k in enumerate(self.sizes):
            it = itertools.combinations(range(self.n), k)
            start, left = self.offsets[g], self.counts[g]
            while left:
                m = min(size, left)
                flat = np.fromiter(itertools.chain.from_iterable(itertools.islice(it, m)), dtype=np.intp,
                                   count=m * k)
                yield start, k, flat.reshape(m, k)
                start, left = start + m, left - m


def _unrank_one(n: int, k: int, r: int) -> list[int]:
    """The r-th k-subset of range(n) in lexicographic order (exact integers)."""
    out, lo = [], 0
    for j in range(k):
        c = lo
        while True:
            cnt = math.comb(n - 1 - c, k - 1 - j)
            if r < cnt:
                break
            r -= cnt
            c += 1
        out.append(c)
        lo = c + 1
    return out
