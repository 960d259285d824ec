r"""Maximization of a :class:`~apverify.setfun.SetFunction` over sensor subsets.

* :func:`greedy_argmax` — Algorithm 1 of Satsangi et al. (``greedy-argmax``): from ∅, add the
  element of largest marginal gain ``K`` times, ties toward the lowest index; for non-negative
  monotone submodular f, :math:`f(Y) \ge (1 - e^{-1})\,\mathrm{OPT}_K` (Nemhauser et al. 1978,
  the paper's Theorem 3).
* :func:`lazy_greedy_argmax` — Minoux's lazy greedy (1978): the same chain from stale upper bounds
  on the gains, with fewer evaluations.
* :func:`partition_matroid`, :func:`greedy_argmax_partition_matroid` — greedy under a partition
  matroid (Section 6.4: sensors plus one movement action), :math:`f(Y) \ge \tfrac12 \mathrm{OPT}`
  (Fisher, Nemhauser & Wolsey 1978).
* :func:`exhaustive_argmax` — the optimum by enumeration, the reference for the ratios.
* :func:`online_upper_bound` — Minoux's data-dependent upper bound on :math:`\mathrm{OPT}_K` from
  greedy's chain, which certifies a ratio without the optimum.

**One maximizer protocol** (:class:`SetMaximizer`): a maximizer has a ``name``, owns its tie rule
(``ties``, a :class:`~apverify.conventions.TieRule`) and its cost estimate (``set_evaluations``, what
:mod:`apverify.resources` asks), and maximizes with ``maximize(f, K)``: :class:`Greedy`,
:class:`LazyGreedy`, :class:`Exhaustive`, :class:`PartitionMatroidGreedy` (:data:`MAXIMIZERS`,
:func:`as_set_maximizer`). :func:`greedy_chain` is *the* greedy loop, batched over set functions:
:func:`greedy_argmax`, the tree's greedy value function (:class:`solvers._tree_core.GreedyMaximizer`)
and the greedy lookahead policy (:class:`solvers.baselines.LookaheadPolicy`) are uses of it. PBVI's
batched kernels (:mod:`solvers.greedy_backup`, :class:`solvers.backup.Exhaustive`) implement the same
protocol faster and are tested to choose the same sets (``tests/solvers/test_maximizer_protocol.py``);
:func:`apverify.testing.check_maximizer` checks any implementation.

Results are :class:`GreedyResult`, :class:`ExhaustiveResult` and :class:`OnlineBound`. The
lattice checks of the hypotheses (submodularity, monotonicity, ε, ratio, curvature) are in
:mod:`apverify.setfun`.

Ties follow :mod:`apverify.conventions`: two values f(Y ∪ {e}) tie when they differ by at most
``TIE_RTOL · max(1, f.scale())`` (``TIE_RTOL = 1e-9``; ``f.scale() = max_X |f(X)|``, the scale of the
values whose differences the gains are; 0 in exact mode), and the lowest index (bitmask for
:func:`exhaustive_argmax`) among the tied wins. Greedy, lazy greedy and exhaustive share this rule,
so on a symmetric instance all three name the same set.
"""

from __future__ import annotations

import abc
import heapq
from dataclasses import dataclass
from numbers import Number
from typing import Callable, Sequence

import numpy as np

from apverify.conventions import (TIE_RTOL, TIE_RULE, TieRule, feasible_set_count, feasible_sizes, greedy_rank,
                                  tie_tolerance)
from apverify.setfun import Feasible, SetFunction, _feasible_array, mask_to_set, popcounts

__all__ = [
    "GreedyResult", "ExhaustiveResult", "OnlineBound",
    "greedy_argmax", "lazy_greedy_argmax", "partition_matroid", "greedy_argmax_partition_matroid",
    "exhaustive_argmax", "online_upper_bound", "ChainState", "greedy_chain",
    "SetMaximizer", "Greedy", "LazyGreedy", "Exhaustive", "PartitionMatroidGreedy", "MAXIMIZERS", "as_set_maximizer", "lookup_maximizer",
]


@dataclass(frozen=True)
class GreedyResult:
    """Outcome of a greedy run.

    Attributes
    ----------
    selected : tuple of int
        The chosen set, sorted.
    order : tuple of int
        The elements in the order they were added (the chain :math:`A_0 \\subset A_1 \\subset \\dots`).
    value : Number
        ``f(selected)``.
    gains : tuple
        Marginal gain of each step, :math:`\\Delta(a_i \\mid A_{i-1})`.
    evaluations : int
        Function evaluations (``f(∅)`` once, then one per computed marginal gain).
    candidate_gains : tuple of dict or None
        For plain greedy, ``{e: Δ(e | A_i)}`` of every candidate at every step (used by
        :func:`online_upper_bound`); ``None`` for lazy greedy.
    """

    selected: tuple[int, ...]
    order: tuple[int, ...]
    value: Number
    gains: tuple
    evaluations: int
    candidate_gains: tuple | None = None


def _tie_tol(f: SetFunction, rtol=None):
    """Absolute tie tolerance for scores (values or gains) of ``f``: 0 in exact mode, else
    ``rtol · max(1, f.scale())`` with ``rtol = TIE_RTOL`` by default."""
    if f.exact:
        return 0
    return float(tie_tolerance(f.scale(), TIE_RTOL if rtol is None else float(rtol)))


def _is_feasible(feasible, mask: int) -> bool:
    if feasible is None:
        return True
    if callable(feasible):
        return bool(feasible(mask_to_set(mask)))
    return bool(feasible[mask])


class ChainState:
    """Greedy's sets during :func:`greedy_chain`, one row per set function: ``chosen`` (rows,
    elements) booleans, ``masks`` their bitmasks (int64; None above 62 elements), ``values`` f(Y) of
    the current sets once a step has run (None before), ``order`` the elements added (−1 padded),
    ``step`` the step under way."""

    def __init__(self, n_rows: int, n_elements: int, steps: int):
        self.chosen = np.zeros((n_rows, n_elements), dtype=bool)
        self.masks = np.zeros(n_rows, dtype=np.int64) if n_elements < 63 else None
        self.order = np.full((n_rows, max(int(steps), 0)), -1, dtype=np.intp)
        self.values = None
        self.evaluations = 0
        self.step = 0
        self.steps: list = []

    def sets(self) -> list[tuple[int, ...]]:
        """Each row's set as a sorted tuple."""
        return [tuple(np.flatnonzero(row).tolist()) for row in self.chosen]


def greedy_chain(value: Callable, n_rows: int, n_elements: int, steps: int, *, admissible: Callable,
                 ties: TieRule = TIE_RULE, scale=None, dtype=float, record: bool = False,
                 dense: bool = False) -> ChainState:
    r"""**The** greedy loop (Algorithm 1 of the paper, ``greedy-argmax``), batched over set functions.

    From :math:`Y = \emptyset`, ``steps`` times, for every row :math:`i` add

    .. math:: e^* = \operatorname{argmax}_{e \in \text{admissible}(Y_i)} f_i(Y_i \cup \{e\}),

    the element of largest marginal gain :math:`\Delta_{f_i}(e \mid Y_i)` (the same argmax: the gains
    are the values minus :math:`f_i(Y_i)`). Ties follow ``ties`` (:class:`~apverify.conventions.TieRule`):
    values within ``rtol · max(1, |scale|)`` of the best tie and the lowest element wins; ``scale``
    (scalar or (rows, 1)) is the scale of the values, by default each step's best value. A row
    with no admissible element keeps its set; the loop stops when no row has one.

    Parameters
    ----------
    value : callable ``(rows, elements, state) -> array``
        :math:`f_{\text{rows}[j]}(Y_{\text{rows}[j]} \cup \{\text{elements}[j]\})` for every pair
        (``state`` a :class:`ChainState` holding the sets before the step).
    admissible : callable ``(state) -> bool (rows, elements)``
        Which elements may be added (e.g. :func:`apverify.conventions.admissible_elements`).
    dtype : numpy dtype
        ``object`` for exact (Fraction) values, compared exactly.
    record : bool
        Keep ``(values, admissible)`` of every step in ``state.steps`` (for the gains of every
        candidate, :func:`online_upper_bound`).
    dense : bool
        Call ``value`` once on the whole (rows, elements) grid of pairs (2-D ``rows`` and
        ``elements``), inadmissible pairs included (their values are discarded): one gather instead
        of index lists, for a ``value`` that can read any pair (the tree's Q table).
    """
    st = ChainState(n_rows, n_elements, steps)
    rows_all = np.arange(n_rows)
    for step in range(int(steps)):
        st.step = step
        ok = admissible(st)
        live = ok.any(axis=1)
        if not live.any():
            break
        if dense:
            V = np.where(ok, value(rows_all[:, None], np.arange(n_elements)[None, :], st), -np.inf).astype(dtype, copy=False)
            st.evaluations += int(ok.sum())
        else:
            rr, ee = ok.nonzero()
            V = np.full((n_rows, n_elements), -np.inf, dtype=dtype)
            V[rr, ee] = value(rr, ee, st)
            st.evaluations += rr.size
        choice = ties.first(V, axis=1, scale=scale)
        lr = rows_all[live]
        ce = choice[lr]
        if record:
            st.steps.append((V, ok))
        if st.values is None:
            st.values = np.full(n_rows, np.nan, dtype=dtype)
        st.values[lr] = V[lr, ce]
        st.chosen[lr, ce] = True
        if st.masks is not None:
            st.masks[lr] |= np.int64(1) << ce.astype(np.int64)
        st.order[lr, step] = ce
    return st


def greedy_argmax(f: SetFunction, K: int, *, feasible: Feasible = None, ties: TieRule = TIE_RULE) -> GreedyResult:
    r"""Algorithm 1 of the paper (``greedy-argmax``): from :math:`Y = \emptyset`, ``K`` times add

    .. math:: \operatorname{argmax}_{e \in V \setminus Y,\ Y + e \text{ feasible}} \Delta_f(e \mid Y),

    ties (:mod:`apverify.conventions`, at the scale ``f.scale()``) broken toward the lowest element
    index. Steps add an element even when its gain is negative; the run stops early only when no
    feasible element is left. For non-negative monotone submodular ``f``,
    :math:`f(Y) \ge (1 - e^{-1}) \max_{|A| \le K} f(A)` (Nemhauser et al. 1978, Theorem 3).
    One row of :func:`greedy_chain`.
    """
    t = f.table

    def admissible(st):
        ok = ~st.chosen
        if feasible is not None:
            Y = int(st.masks[0])
            for e in np.flatnonzero(ok[0]).tolist():
                ok[0, e] = _is_feasible(feasible, Y | (1 << e))
        return ok

    def value(rr, ee, st):
        return t[st.masks[rr] | (np.int64(1) << ee.astype(np.int64))]

    st = greedy_chain(value, 1, f.n, K, admissible=admissible, ties=ties,
                      scale=None if f.exact else f.scale(), dtype=t.dtype, record=True)
    order = [int(e) for e in st.order[0] if e >= 0]
    gains, cands, Y = [], [], 0
    for (V, ok), e in zip(st.steps, order):
        es = np.flatnonzero(ok[0])
        g = V[0, es] - t[Y]
        cands.append(dict(zip(es.tolist(), g)))
        gains.append(V[0, e] - t[Y])
        Y |= 1 << e
    return GreedyResult(mask_to_set(Y), tuple(order), t[Y], tuple(gains), 1 + st.evaluations, tuple(cands))


def lazy_greedy_argmax(f: SetFunction, K: int, *, feasible: Feasible = None, tol=None,
                       ties: TieRule = TIE_RULE) -> GreedyResult:
    r"""Lazy greedy (Minoux 1978): keep stale upper bounds :math:`\rho_e \ge \Delta(e \mid Y)` in a
    priority queue ordered by (bound, index) and recompute only the top until a fresh gain is on top.

    Returns exactly :func:`greedy_argmax`'s set, order and gains on submodular ``f`` (stale bounds are
    then upper bounds), including the tie-break toward the lowest index: when a fresh gain ``g`` is
    on top, every element whose bound is within the tie tolerance of ``g`` (``tol`` relative, default
    ``TIE_RTOL``; :mod:`apverify.conventions`) is refreshed too, and the lowest index among the gains
    tied with the best wins, as in greedy. In exact mode the tolerance is 0 and this is plain Minoux. On a **non-submodular** ``f`` a stale bound can be too low and
    lazy greedy may return a different set than greedy. Never uses more evaluations than greedy.
    """
    t = f.table
    abs_tol = _tie_tol(f, ties.rtol if tol is None else tol)
    heap = [(-float("inf"), e, -1) for e in range(f.n)]
    Y, order, gains, evals = 0, [], [], 1
    for step in range(K):
        skipped, chosen = [], None
        while heap:
            nub, e, stamp = heapq.heappop(heap)
            if not _is_feasible(feasible, Y | (1 << e)):
                skipped.append((nub, e, stamp))
                continue
            if stamp != step:
                evals += 1
                heapq.heappush(heap, (-(t[Y | (1 << e)] - t[Y]), e, step))
                continue
            pool = [(-nub, e)]
            while heap and -heap[0][0] > -nub - abs_tol:
                nub2, e2, stamp2 = heapq.heappop(heap)
                if not _is_feasible(feasible, Y | (1 << e2)):
                    skipped.append((nub2, e2, stamp2))
                    continue
                if stamp2 != step:
                    evals += 1
                    nub2 = -(t[Y | (1 << e2)] - t[Y])
                pool.append((-nub2, e2))
            top = max(p[0] for p in pool)
            g, chosen = min((p for p in pool if p[0] >= top - abs_tol), key=lambda p: p[1])
            for g2, e2 in pool:
                if e2 != chosen:
                    heapq.heappush(heap, (-g2, e2, step))
            break
        if chosen is None:
            break
        for item in skipped:
            heapq.heappush(heap, item)
        order.append(chosen)
        gains.append(g)
        Y |= 1 << chosen
    return GreedyResult(mask_to_set(Y), tuple(order), t[Y], tuple(gains), evals, None)


def partition_matroid(blocks: Sequence[int], capacities: Sequence[int]) -> Callable[[tuple], bool]:
    """Independence predicate of the partition matroid: element ``e`` lies in block ``blocks[e]``
    and a set is independent iff it holds at most ``capacities[b]`` elements of each block ``b``."""
    blocks, capacities = np.asarray(blocks), np.asarray(capacities)

    def independent(subset: tuple) -> bool:
        counts = np.bincount(blocks[list(subset)], minlength=capacities.size)
        return bool(np.all(counts <= capacities))
    return independent


def greedy_argmax_partition_matroid(f: SetFunction, blocks: Sequence[int], capacities: Sequence[int],
                                    *, lazy: bool = False, ties: TieRule = TIE_RULE) -> GreedyResult:
    r"""Greedy under a partition matroid, run until a basis is reached (Section 6.4: a block of
    sensors of capacity ``K`` plus a block of movement actions of capacity 1, ``K + 1`` iterations).

    For non-negative monotone submodular ``f``, greedy on a matroid returns a basis with
    :math:`f(Y) \ge \tfrac12 \max_{A \text{ independent}} f(A)` (Fisher, Nemhauser & Wolsey 1978).
    """
    blocks_arr = np.asarray(blocks)
    rank = int(sum(min(int(c), int((blocks_arr == b).sum())) for b, c in enumerate(capacities)))
    pred = partition_matroid(blocks, capacities)
    run = lazy_greedy_argmax if lazy else greedy_argmax
    return run(f, rank, feasible=pred, ties=ties)


@dataclass(frozen=True)
class ExhaustiveResult:
    """Best set found by enumeration (ties toward the lowest bitmask), its value, candidates seen."""

    selected: tuple[int, ...]
    value: Number
    n_candidates: int


def exhaustive_argmax(f: SetFunction, K: int, *, mode: str = "at_most",
                      feasible: Feasible = None, ties: TieRule = TIE_RULE) -> ExhaustiveResult:
    r""":math:`\max f(A)` over feasible :math:`A` with :math:`|A| \le K` (``mode="at_most"``, the
    paper's :math:`A = \{\mathfrak a : |\mathfrak a| \le K\}`) or :math:`|A| = K` (``"exactly"``)."""
    sizes = feasible_sizes(K, mode)
    ok = np.isin(popcounts(f.n), np.asarray(sizes))
    ok &= _feasible_array(f, feasible, None)
    cand = np.flatnonzero(ok)
    if cand.size == 0:
        raise ValueError(f"K: no feasible set of size {'<=' if mode == 'at_most' else '=='} {K}")
    i = int(cand[int(ties.first(f.table[cand], scale=None if f.exact else f.scale()))])
    return ExhaustiveResult(mask_to_set(i), f.table[i], int(cand.size))


@dataclass(frozen=True)
class OnlineBound:
    """Minoux's bound: ``bound >= OPT_K``, attained at chain step ``step``; ``certified_ratio`` is
    ``greedy_value / bound`` (a lower bound on ``greedy_value / OPT_K``); ``per_step`` lists all i."""

    bound: Number
    step: int
    greedy_value: Number
    certified_ratio: float
    per_step: tuple
    evaluations: int


def online_upper_bound(f: SetFunction, result: GreedyResult, K: int | None = None) -> OnlineBound:
    r"""Data-dependent upper bound on :math:`\mathrm{OPT}_K = \max_{|A| \le K} f(A)` from greedy's
    chain :math:`A_0 \subset \dots \subset A_m` (Minoux 1978; Krause & Golovin 2014, survey on submodular maximization):

    .. math:: \mathrm{OPT}_K \le \min_i \Big[ f(A_i) + \sum_{e \in \text{top-}K(A_i)}
              \max(0, \Delta(e \mid A_i)) \Big],

    valid for monotone submodular ``f`` (:math:`f(A^*) \le f(A^* \cup A_i) \le f(A_i) +
    \sum_{e \in A^*} \Delta(e|A_i)`). It certifies :math:`f(A_m)/\mathrm{OPT}_K \ge f(A_m)/\text{bound}`
    without the optimum. ``K`` defaults to ``len(result.order)``. Gains stored in the result are
    reused; the others (lazy greedy, and the final set) are evaluated and counted.
    """
    t = f.table
    K = len(result.order) if K is None else K
    stored = result.candidate_gains or ()
    per_step, evals, A = [], 0, 0
    for i in range(len(result.order) + 1):
        if i < len(stored) and len(stored[i]) == f.n - i:
            g = np.array(list(stored[i].values()), dtype=t.dtype)
        else:
            es = np.array([e for e in range(f.n) if not (A >> e) & 1], dtype=np.int64)
            g = t[A | (1 << es)] - t[A] if es.size else np.zeros(0, dtype=t.dtype)
            evals += es.size
        g = np.sort(np.maximum(g, 0 * t[0]))[::-1][:K] if g.size else g
        per_step.append(t[A] + sum(g, 0 * t[0]))
        if i < len(result.order):
            A |= 1 << result.order[i]
    step = int(np.argmin(np.array(per_step, dtype=t.dtype)))
    bound = per_step[step]
    ratio = float(result.value / bound) if bound > 0 else float("nan")
    return OnlineBound(bound, step, result.value, ratio, tuple(per_step), evals)


# --------------------------------------------------------------------------- the protocol

class SetMaximizer(abc.ABC):
    """The maximizer protocol every maximizer of apverify implements (:mod:`apverify.maximize` over set
    functions, the tree's over Q tables, PBVI's batched kernels in :mod:`solvers.backup`).

    A maximizer has a ``name`` (the command line's ``--maximizer``), owns its tie rule ``ties``
    (:class:`~apverify.conventions.TieRule`; the convention's by default) and its cost estimate
    :meth:`set_evaluations`, and maximizes a set function with :meth:`maximize`. ``elementwise`` says
    whether it builds its set one element at a time (greedy, lazy) or enumerates the feasible sets.
    An abstract base: a subclass that lacks either method cannot be instantiated.
    """

    name = "maximizer"
    elementwise = False
    ties: TieRule = TIE_RULE

    @abc.abstractmethod
    def set_evaluations(self, n: int, k: int, mode: str = "at_most", movements: int = 0) -> int:
        """Sets whose value one maximization evaluates (per belief) for ``n`` sensors, budget ``k``
        and ``movements`` movement actions: the resource model's count (:mod:`apverify.resources`)."""

    @abc.abstractmethod
    def maximize(self, f: SetFunction, K: int, *, mode: str = "at_most", feasible: Feasible = None):
        """The maximizer's set for ``f`` under the budget ``K`` (and ``feasible``)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class Greedy(SetMaximizer):
    """Algorithm 1 (:func:`greedy_argmax`, :func:`greedy_chain`): (K + [movement])·(N + movements)
    evaluations at most per maximization."""

    name = "greedy"
    elementwise = True

    def set_evaluations(self, n, k, mode="at_most", movements=0) -> int:
        return max(1, greedy_rank(k, bool(movements)) * (int(n) + int(movements)))

    def maximize(self, f, K, *, mode="at_most", feasible=None) -> GreedyResult:
        return greedy_argmax(f, K, feasible=feasible, ties=self.ties)


class LazyGreedy(Greedy):
    """Minoux's lazy greedy (:func:`lazy_greedy_argmax`): greedy's sets on submodular f, never more
    evaluations than greedy (the estimate is greedy's)."""

    name = "lazy"

    def maximize(self, f, K, *, mode="at_most", feasible=None) -> GreedyResult:
        return lazy_greedy_argmax(f, K, feasible=feasible, ties=self.ties)


class Exhaustive(SetMaximizer):
    """The optimum by enumeration (:func:`exhaustive_argmax`): every feasible set, C(N, ≤K) per
    movement."""

    name = "exhaustive"

    def set_evaluations(self, n, k, mode="at_most", movements=0) -> int:
        return feasible_set_count(n, k, mode) * max(int(movements), 1)

    def maximize(self, f, K, *, mode="at_most", feasible=None) -> ExhaustiveResult:
        return exhaustive_argmax(f, K, mode=mode, feasible=feasible, ties=self.ties)


class PartitionMatroidGreedy(Greedy):
    """Greedy under the partition matroid ``blocks`` / ``capacities``
    (:func:`greedy_argmax_partition_matroid`; Section 6.4), run to a basis (``K`` is ignored)."""

    name = "matroid-greedy"

    def __init__(self, blocks: Sequence[int], capacities: Sequence[int], lazy: bool = False):
        self.blocks, self.capacities, self.lazy = list(blocks), list(capacities), bool(lazy)

    def maximize(self, f, K=None, *, mode="at_most", feasible=None) -> GreedyResult:
        return greedy_argmax_partition_matroid(f, self.blocks, self.capacities, lazy=self.lazy, ties=self.ties)

    def __repr__(self) -> str:
        return f"PartitionMatroidGreedy({self.blocks!r}, {self.capacities!r}, lazy={self.lazy})"


#: The maximizers by their command-line name.
MAXIMIZERS = {"exhaustive": Exhaustive, "greedy": Greedy, "lazy": LazyGreedy}


def lookup_maximizer(maximizer, registry: dict, method: str, what: str):
    """A maximizer from its name in ``registry`` (a fresh instance of the class registered), or the
    object itself when it has a callable ``method``; else ValueError naming the registry's names and
    ``what`` an object must be. The one lookup of :func:`as_set_maximizer` (:data:`MAXIMIZERS`) and
    PBVI's ``solvers.backup.as_maximizer`` (its batched kernels)."""
    if isinstance(maximizer, str):
        cls = registry.get(maximizer)
        if cls is None:
            raise ValueError(f"maximizer: expected one of {', '.join(registry)}, found {maximizer!r}")
        return cls()
    if not callable(getattr(maximizer, method, None)):
        raise ValueError(f"maximizer: expected a name ({', '.join(registry)}) or {what}, found {maximizer!r}")
    return maximizer


def as_set_maximizer(maximizer) -> SetMaximizer:
    """A maximizer from its name in :data:`MAXIMIZERS`, or the object itself when it has
    ``set_evaluations`` (any implementation of the protocol, PBVI's included)."""
    return lookup_maximizer(maximizer, MAXIMIZERS, "set_evaluations", "a maximizer object")
