r"""Pruning of α-vector sets: Lark/White's filter with witness LPs, solved in batches by a
vectorised dense simplex, checked in float64, with HiGHS (``highspy``) behind it.

A vector α ∈ Γ is *useful* when it beats every other vector somewhere on the belief simplex Δ by
more than ε:

.. math::

    δ(α, Q) = \max_{b \in Δ} \big( α·b − \max_{β \in Q} β·b \big)
            = \min_{λ \in Δ_Q,\ w} \{ w : λ^\top Q + w\,\mathbf 1 ≥ α \},

and it is dominated (within ε) when δ(α, Q) ≤ ε. ε is **absolute** (in the model's reward
units) and defaults to 1e-9, pomdp-solve's ``-epsilon`` (its ``findRegionPoint`` keeps a vector
when the LP's δ ≥ ε; ``delta ≥ 0`` there).

Rooms, one concern each:

* :mod:`solvers.prune.lark` — Lark's filter (:func:`prune`, :func:`lark_filter`, the final check);
* :mod:`solvers.prune.cross_sum` — restricted-region pruning of a cross-sum (:func:`prune_cross_sum`);
* :mod:`solvers.prune.union` — the union over actions, seeded by each vector's own witness
  (:func:`~solvers.prune.union.prune_union`);
* :mod:`solvers.prune.simplex` — the batched dense simplex (``_batch_lp``) both of them use;
* :mod:`solvers.prune.region_lp` — one LP at a time: HiGHS, scipy, exact arithmetic, the float64
  re-check (:func:`find_witness`, :func:`dominated_by_lp`, ``_decide``);
* :mod:`solvers.prune.two_states` — the closed forms for S = 2.

:func:`prune` is Lark's filter as pomdp-solve's ``normalPrune`` runs it: the vectors best (ties
to the lexicographic maximum, within ``TIE_EPSILON`` = 1e-9 as its ``alpha_epsilon``) at the
simplex corners and at the beliefs passed as ``points`` are kept without an LP (each with the
point where its lead is largest as its witness); every other candidate is tested against the
kept set Q: no witness → discarded; a witness b → the best remaining candidate at b joins Q.

* The LPs (the dual form above: S + 1 rows, one column per vector of Q) are solved
  ``BATCH`` = 64 candidates at a time against the same Q by :func:`~solvers.prune.simplex._batch_lp`, a primal revised
  simplex vectorised over the batch (closed-form start, Dantzig pricing on a working set of
  columns with column generation). For the tiny LPs of α-vector pruning this costs a fraction
  of a HiGHS call (~0.1 ms a candidate against ~1 ms: HiGHS's fixed cost per ``run`` dominates).
  Its cost is numpy's per-operation overhead per pivot, shared by the batch: 64 candidates taken
  in ``ORDER`` = "stride" (every ⌈n/64⌉-th candidate, then the next offset, so that a batch's
  witnesses seldom fall in one region) cost less than 16 in index order (aloha H = 3: 3114
  instead of 3356 LPs, ~35 % less CPU).
  Nothing it returns is trusted: a witness counts only if the margin re-evaluated in float64 at
  its belief against Q exceeds ε; a dominance only if its certificate μ ∈ conv(Q) satisfies
  α ≤ μ + ε componentwise. A vector found useful from a batch joins Q only if it also beats the
  vectors that joined earlier in the same batch; anything else goes to HiGHS, one LP at a time
  (one model per prune, warm dual-simplex restarts, new members of Q added as columns).
* A dominated candidate's certificate μ discards every remaining candidate c with c ≤ μ + ε
  componentwise without an LP (c·b ≤ μ·b + ε ≤ max_Q β·b + ε).
* Two states need no LP (:func:`~solvers.prune.two_states._prune2`): the margin of an envelope line against its
  neighbours is in closed form.
* A cross-sum A ⊕ B (:func:`prune_cross_sum`) needs no LP against the whole sum: the margin of
  α + β against the other pairs is min(margin of α in A, margin of β in B) wherever it is
  positive, so each pair gets one LP with |A| + |B| − 2 columns (restricted region), batched by
  :func:`~solvers.prune.simplex._batch_lp` as the shared columns A (the pair's own α masked out) plus a block B shifted
  by the pair's offset α − β (no per-LP copy of the columns; the pairs of a batch share α's
  nearest columns as the working set); certificates of dominance are reused along the pair's
  row and column.

With ``final_check`` the kept vectors whose lead at their witness is ≤ ε are re-tested against
all the other kept ones (one batch), and the failures leave in order as a one-at-a-time pass
would drop them (a failure whose certificate uses an earlier dropped vector is tested again),
so every member of the result has δ > ε against the others (removing vectors only raises δ);
a dropped vector had δ ≤ ε against a superset of the result.

LPs are solved on shifted and scaled coefficients ((V − c)/r, δ is invariant to the shift and
scales with r). An LP that HiGHS does not solve to optimality is re-solved from scratch, then by
scipy's interior point at feasibility tolerances 1e-10 (at its default 1e-7 it leaves ε-ties
open: shuttle.95 H = 18 had 10, then 4, each with δ within [5.9e-10, 1.6e-9] of ε = 1e-9); if that
does not certify either side, :func:`solvers.exact_lp.decide` decides δ > ε in rational arithmetic
from scipy's belief (an exact witness or an exact dual certificate; counted in ``stats["lp_exact"]``,
its time in ``stats["lp_exact_s"]``; the μ of such a dominance is not used to discard other
candidates, as its float64 rounding could discard one with δ a rounding error above ε). Only what
the exact method refuses (NaN or inf input; an ``ExactLPError``, its own verification failing,
would be a bug) leaves the candidate kept (never an exception) and counted in
``stats["lp_failures"]``;
``stats["lp_fallbacks"]`` counts the batched answers that went to HiGHS.
"""

from __future__ import annotations

from solvers.prune.cross_sum import prune_cross_sum
from solvers.prune.lark import lark_filter, pointwise_dominated, prune
from solvers.prune.region_lp import (DEFAULT_EPSILON, TIE_EPSILON, dominated_by_lp, find_witness,
                                     find_witnesses)
from solvers.prune.two_states import _upper_hull  # noqa: F401 (exact VI's two-state envelopes)

__all__ = ["pointwise_dominated", "find_witness", "find_witnesses", "lark_filter", "prune", "dominated_by_lp",
           "prune_cross_sum", "DEFAULT_EPSILON", "TIE_EPSILON"]
