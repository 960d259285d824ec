r"""Finite-horizon point-based value iteration with a pluggable maximizer (paper Sections 3, 5, 6).

PBVI keeps one vector per belief of a set B (eqs. ``gamma-az``–``pbvifinstep``):

.. math::

    Γ_0 = Γρ \;(\text{``terminal="rho"``: } V_0 = ρ̃) \quad\text{or}\quad Γ_0 = \{0\}
    \;(\text{``terminal="zero"``}),\qquad
    Γ_t = \{α_b : b ∈ B\},\quad α_b = α^{𝔞^*_b}_b,\quad
    𝔞^*_b = \operatorname{argmax}_{𝔞} Q_t(b, 𝔞),

    Q_t(b, 𝔞) = ρ̃(b) + γ \sum_𝐳 \max_{α ∈ Γ_{t−1}} \sum_{s'} (bT_𝔞)(s') O_𝔞(s', 𝐳) α(s'),

so V_t(b) = max_{α∈Γ_t} b·α ≤ V*_t(b) for every belief (each vector is the value of a policy
tree), with equality at b when B holds every belief reachable from b in fewer than t steps.
The argmax over 𝔞 is ``exhaustive``, ``greedy`` (greedy PBVI, eq. ``pbvistep2`` replaced by
``greedy-argmax``, Section 6) or ``lazy`` (:mod:`solvers.greedy_backup`); the max over the
reward vectors is decomposed (Section 5) or naive (joint actions), :mod:`solvers.backup`.

Belief sets: ``"reachable"`` — random walks of uniformly random actions from b0
(:func:`apverify.beliefs.sample_reachable`), ``"simulate"`` — Pineau et al.'s (2003) stochastic
simulation with explorative action: from every b ∈ B one simulated step per action, keeping the
successor farthest (L1) from B, until |B| is reached; ``"fixed"`` — the user's beliefs
(:mod:`solvers.belief_sets`).

Factored multi-person value (Section 7.1.2): V_t(b) = Σ_i V^i_t(b^i), acting with
:func:`factored_action` — one single-person solution, the set maximising Σ_i Q_t(b^i, 𝔞).
"""

from __future__ import annotations

import time

import numpy as np

from apverify import resources
from apverify.conventions import TERMINALS, TIE_RTOL, first_max
from apverify.errors import Interrupted
from apverify.horizon import bind, missing_horizon
from apverify.results import AlphaVectorPolicy, SolveResult, ValueTable
from solvers.backup import BackupModel, as_maximizer, maximizer_name, pbvi_backup
from solvers.backup_kernels import first_distinct_rows
from solvers.belief_sets import EXPANSIONS, belief_set

__all__ = ["PBVISolver", "TERMINALS", "factored_action", "factored_value", "q_values",
           "prune_vectors"]



class PBVISolver:
    """Finite-horizon PBVI; the maximizer over sensor sets is a parameter.

    Parameters
    ----------
    horizon : int or None
        h, the number of backups (decisions). The paper uses h = 10, γ = 0.99. None: the model
        gives h and V_0 (:func:`apverify.horizon.fixhorizon`, the primary form); ``horizon`` and
        ``terminal`` are the backward-compatible path, refused when they conflict with the wrapper's.
    maximizer : {"exhaustive", "greedy", "lazy"} or a maximizer object
        The argmax over actions (plain POMDPs: exhaustive only): a name of
        :data:`solvers.backup.MAXIMIZERS` or an object with ``select(ctx)``
        (:class:`~solvers.backup.Exhaustive`, :class:`~solvers.greedy_backup.Greedy`,
        :class:`~solvers.greedy_backup.LazyGreedy`, or a user's).
    beliefs : None, int or array (n, S)
        An array is the fixed belief set; an int the number of beliefs to generate.
    expansion : {"reachable", "simulate", "fixed"}
    n_beliefs : int
        |B| when ``beliefs`` is not given.
    tangents : PWLCReward, array (m, S), "per-state:K" or None
        Γρ (prediction vectors); required for a negative-entropy model.
    terminal : {"rho", "zero"} or None
        V_0 = ρ̃ (the paper; default with Γρ) or V_0 = 0 (default for state-reward POMDPs).
    discount : float, optional
        γ; the model's by default.
    seed : int or Generator
        Drives the belief expansion.
    decomposed : bool
        Decomposed maximization over Γρ (Section 5) or naive joint actions; same values.
    sparse : bool
        Closed form for single-state posteriors, skip impossible observations (all maximizers).
    prune : bool or {"pointwise", "belief", "none"}
        ``True``/``"pointwise"`` (default): drop duplicate and pointwise-dominated vectors of each
        Γ_t (the value function is unchanged everywhere). ``"belief"``: point-based — keep only
        each belief's best vector (duplicates and vectors dominated at every b ∈ B dropped), so
        |Γ_t| ≤ |B| at any horizon; V_t is unchanged on B. ``False``/``"none"``: keep all.
    tie_tol : float
        See :func:`solvers.backup.pbvi_backup`.

    Greedy PBVI can exceed the tree's V^G (the greedy Bellman equation): a vector made at
    another belief b₂ (for the set greedy chose at b₂) can beat, at b, the vector of greedy's
    own set at b, and the max over Γ_t takes it. It never exceeds V*.
    """

    name = "pbvi"

    def __init__(self, horizon: int | None = None, maximizer: str = "exhaustive", beliefs=None,
                 expansion: str = "reachable", n_beliefs: int = 100, tangents=None, terminal=None,
                 discount=None, seed=0, decomposed: bool = True, sparse: bool = True,
                 prune: bool = True, tie_tol: float = TIE_RTOL, max_expansion_actions: int = 64):
        self.horizon = horizon
        self.maximizer = maximizer
        self.beliefs = beliefs
        self.expansion = expansion
        self.n_beliefs = n_beliefs
        self.tangents = tangents
        self.terminal = terminal
        self.discount = discount
        self.seed = seed
        self.decomposed = decomposed
        self.sparse = sparse
        self.prune = prune
        self.tie_tol = tie_tol
        self.max_expansion_actions = max_expansion_actions

    def _validate(self):
        """Check the parameters; return the maximizer object (built once per solve)."""
        missing_horizon(self.horizon)
        mx = as_maximizer(self.maximizer)      # a name in MAXIMIZERS or an object with select()
        if self.expansion not in EXPANSIONS:
            raise ValueError(f"expansion: expected one of {', '.join(EXPANSIONS)}, found {self.expansion!r}")
        if self._prune_mode() not in PRUNES:
            raise ValueError(f"prune: expected True, False or one of {', '.join(PRUNES)}, found {self.prune!r}")
        return mx

    def _prune_mode(self) -> str:
        return {True: "pointwise", False: "none"}[self.prune] if isinstance(self.prune, bool) else self.prune

    def _n_beliefs_bound(self) -> int:
        if isinstance(self.beliefs, (np.ndarray, list, tuple)):
            return len(self.beliefs)
        return int(self.beliefs) if isinstance(self.beliefs, (int, np.integer)) else int(self.n_beliefs)

    def belief_set(self, model, counts: dict | None = None) -> np.ndarray:
        """The belief set this solver uses on ``model`` (``counts``: see :func:`reachable_beliefs`)."""
        fixed = self.beliefs if isinstance(self.beliefs, (np.ndarray, list, tuple)) else None
        n = int(self.beliefs) if isinstance(self.beliefs, (int, np.integer)) else int(self.n_beliefs)
        dyn = model.unwrap()
        return belief_set(dyn, "fixed" if fixed is not None else self.expansion, n, int(self.horizon),
                          self.seed, fixed, self.max_expansion_actions, counts=counts)

    def terminal_vectors(self, bm: BackupModel) -> tuple[np.ndarray, str]:
        """(Γ_0, the convention's name): V_0 as the kernel resolved it (:mod:`apverify.kernel`)."""
        return bm.kernel.terminal_vectors(), bm.kernel.terminal

    def solve(self, model) -> SolveResult:
        """Run h backups at B; ``policies[t]`` represents V_t, t = 0..h. A Ctrl-C during the
        backups raises :class:`apverify.errors.Interrupted` (a KeyboardInterrupt) carrying V_0..V_t
        of the horizons completed."""
        bound = bind(self, model)                # fixhorizon(model, h, terminal): the wrapper's h and V_0
        if bound is not None:
            return bound[0].solve(bound[1])
        mx = self._validate()
        start = time.perf_counter()
        bm = BackupModel(model, self.tangents, self.sparse, terminal=self.terminal)
        if not bm.active and mx.name != "exhaustive":
            raise ValueError(f"maximizer {mx.name!r} needs an active-perception model (sensor "
                             "sets); a plain POMDP is solved with maximizer='exhaustive'")
        if hasattr(mx, "check"):           # refuse an exhaustive solve that would not fit, before any work
            mx.check(bm, self._n_beliefs_bound())
        gamma = bm.discount if self.discount is None else float(self.discount)
        expansion_counts: dict = {}
        B = self.belief_set(model, expansion_counts)
        t_expand = time.perf_counter() - start
        Gamma, term = self.terminal_vectors(bm)
        policies = [AlphaVectorPolicy(Gamma, [None] * len(Gamma), horizon=0)]
        values = [policies[0].values(B)]
        backups = []
        interrupted = False
        try:
            for t in range(1, int(self.horizon) + 1):
                resources.poll(f"PBVI backup {t} of {int(self.horizon)}",
                               f"V_0..V_{t - 1} (horizon {t - 1} of {int(self.horizon)}), {len(B)} beliefs")
                res = pbvi_backup(bm, B, Gamma, maximizer=mx, decomposed=self.decomposed,
                                  discount=gamma, tie_tol=self.tie_tol)
                keep, BG = _prune(res.vectors, 0.0, B, self._prune_mode())
                Gamma = res.vectors[keep]
                policies.append(AlphaVectorPolicy(Gamma, [res.actions[i] for i in keep], horizon=t))
                # V_t at B: the pruning's own products B·Γᵀ when it kept every distinct vector (the
                # same product ``values`` makes), else ``values``
                values.append(BG.max(axis=-1) if BG is not None else policies[-1].values(B))
                res.stats.update(vectors=len(keep), vectors_before_pruning=len(B))
                backups.append(res.stats)
        except KeyboardInterrupt:   # Ctrl-C: keep the horizons completed (the three lists grow in turn)
            n = min(len(policies), len(values), len(backups) + 1)
            del policies[n:], values[n:], backups[n - 1:]
            interrupted = True
        b0 = np.asarray(getattr(model, "initial_belief", B[0]), float)
        stats = {"backups": backups, "time_s": time.perf_counter() - start, "time_expansion_s": t_expand,
                 "time_per_backup_s": [s["time_s"] for s in backups],
                 "candidate_evaluations": [s["candidate_evaluations"] for s in backups],
                 "branches": [s["branches"] for s in backups], "n_beliefs": len(B),
                 "n_candidates": bm.n_candidates, "value_b0": [p.value(b0) for p in policies],
                 "expansion_multiply_adds": expansion_counts.get("multiply_adds", 0)}
        if interrupted:
            stats["interrupted"] = True
        params = {"horizon": len(policies) - 1, "maximizer": maximizer_name(self.maximizer), "expansion":
                  "fixed" if isinstance(self.beliefs, (np.ndarray, list, tuple)) else self.expansion,
                  "n_beliefs": len(B), "terminal": term, "discount": gamma, "decomposed": self.decomposed,
                  "sparse": self.sparse, "prune": self._prune_mode(), "tie_tol": self.tie_tol,
                  "n_reward_vectors": 0 if bm.rho is None else len(bm.rho)}
        tables = {"V": ValueTable(beliefs=B, values=values, label="V_pbvi")}
        if bm.rho is not None:
            tables["reward_vectors"] = AlphaVectorPolicy(bm.rho, list(range(len(bm.rho))), horizon=0)
        if interrupted:
            params["requested_horizon"] = int(self.horizon)
        result = SolveResult(solver=self.name, params=params, policies=policies, tables=tables,
                             stats=stats, seed=self.seed if isinstance(self.seed, (int, np.integer)) else None)
        if interrupted:
            raise Interrupted(result, int(self.horizon)) from None
        return result

    def __repr__(self) -> str:
        return (f"PBVISolver(horizon={self.horizon}, maximizer={self.maximizer!r}, "
                f"expansion={self.expansion!r}, decomposed={self.decomposed})")


def factored_action(model, solution: SolveResult, person_beliefs, t: int | None = None, *,
                    maximizer: str = "greedy", tangents=None, discount=None, tie_tol: float = TIE_RTOL):
    r"""The sensor set for several people tracked with one single-person solution (Section 7.1.2).

    .. math:: 𝔞 = \operatorname{argmax}_𝔞 \sum_i Q_t(b^i, 𝔞),\qquad
              Q_t(b^i, 𝔞) = ρ̃(b^i) + γ \sum_𝐳 \max_{α∈Γ_{t−1}} u^i_𝐳·α,

    each person observed independently by the chosen sensors, Γ_{t−1} from ``solution``
    (``policies[t − 1]``; t = its horizon by default). ``maximizer`` is "greedy", "lazy"
    (Σ_i Q is submodular when each Q is) or "exhaustive".

    Returns
    -------
    action : tuple
        The chosen set.
    value : float
        Σ_i Q_t(b^i, action) = Σ_i b^i·α_i, the factored value V_t(b) = Σ_i V^i_t(b^i) of acting so.
    per_person : ndarray
        Q_t(b^i, action).
    """
    t = solution.horizon if t is None else int(t)
    if t < 1:
        raise ValueError(f"t: expected a horizon >= 1 (a decision), found {t}")
    if tangents is None and "reward_vectors" in solution.tables:
        tangents = solution.tables["reward_vectors"].vectors
    bm = BackupModel(model, tangents, solution.params.get("sparse", True))
    B = np.atleast_2d(np.asarray(person_beliefs, float))
    gamma = solution.params.get("discount") if discount is None else discount
    res = pbvi_backup(bm, B, solution.policies[t - 1].vectors, maximizer=maximizer, discount=gamma,
                      units=np.zeros(len(B), np.intp), tie_tol=tie_tol)
    return res.actions[0], float(res.q.sum()), res.q


def factored_value(solution: SolveResult, person_beliefs, t: int | None = None) -> float:
    """V_t(b) = Σ_i V_t(b^i) from one single-person solution."""
    return float(solution.values(np.atleast_2d(np.asarray(person_beliefs, float)), t).sum())


def q_values(model, B, Gamma, actions=None, *, tangents=None, discount=None) -> np.ndarray:
    """Q(b, 𝔞) = ρ̃(b) [+ b·R_𝔞] + γ Σ_𝐳 max_{α∈Γ} u_𝐳·α for each belief and listed action.

    A direct reference implementation (one observation matrix per action from
    ``model.observation_matrix``/``model.observation``, no sparsity, no reuse), for tests and
    checks. ``actions`` may be any sensor sets, feasible or not (the action list by default).
    """
    bm = BackupModel(model, tangents, sparse=False)
    B = np.atleast_2d(np.asarray(B, float))
    Gamma = np.atleast_2d(np.asarray(Gamma, float))
    gamma = bm.discount if discount is None else float(discount)
    acts = bm.model.action_list() if actions is None else list(actions)
    r = (B @ bm.rho.T).max(axis=1) if bm.rho is not None else np.zeros(len(B))
    Q = np.empty((len(B), len(acts)))
    for j, a in enumerate(acts):
        T = np.asarray(bm.model.transition(a), float)
        O = np.asarray(bm.model.observation(a), float)
        U = (B @ T)[:, :, None] * O[None]                     # (nB, S, Z)
        F = (np.einsum("bsz,gs->bzg", U, Gamma)).max(axis=2).sum(axis=1)
        Q[:, j] = r + gamma * F + (B @ bm.R[:, a] if bm.R is not None else 0.0)
    return Q


PRUNES = ("pointwise", "belief", "none")
_UNIT_ROUNDOFF, _TINY = float(np.finfo(float).eps) / 2, float(np.finfo(float).tiny)


def prune_vectors(V, tol: float = 0.0, beliefs=None, mode: str = "pointwise") -> np.ndarray:
    """Indices of the vectors kept, in order.

    ``mode="pointwise"``: duplicates and pointwise-dominated vectors are removed — α_i is dropped
    when some α_j ≥ α_i − tol in every state (j < i for equal vectors). Beliefs and posteriors are
    non-negative, so max_α u·α is unchanged for every u ≥ 0: the value function is the same
    everywhere, only ties between equal vectors can change. With ``beliefs`` (non-negative) the
    test is only run for the vectors that are not the clear winner at some belief (a winner by
    more than a bound on the rounding of b·α cannot be dominated), each against the vectors
    that come within that bound of it at one belief, so it costs O(|B|·|Γ|·S) and a few calls.

    ``mode="belief"`` (point-based, needs ``beliefs``): keep the first vector of largest b·α at
    each belief b (ties within :func:`apverify.conventions.first_max`'s tolerance to the first), so
    |Γ| ≤ |B| and V is unchanged on B; elsewhere V can only drop (a subset of vectors), so PBVI
    stays a lower bound of V*.
    """
    return _prune(V, tol, beliefs, mode)[0]


def _prune(V, tol, beliefs, mode):
    """:func:`prune_vectors`, and B·V[keep]ᵀ when it was computed on the way (every distinct vector
    kept, beliefs given: the product ``B @ V[keep].T`` itself), else None."""
    V = np.asarray(V, float)
    if mode == "none":
        return np.arange(len(V)), None
    if mode not in PRUNES:
        raise ValueError(f"prune: expected one of {', '.join(PRUNES)}, found {mode!r}")
    first = first_distinct_rows(V)               # distinct vectors, first occurrences
    U = V[first]
    n = len(U)
    if mode == "belief":
        if beliefs is None:
            raise ValueError("prune='belief' needs the belief set (beliefs=)")
        win = first_max(np.atleast_2d(np.asarray(beliefs, float)) @ U.T, axis=1)
        return first[np.unique(win)], None
    keep = np.ones(n, bool)
    B = None if beliefs is None else np.atleast_2d(np.asarray(beliefs, float))
    if (n > 1 and B is not None and B.shape[0] and np.all(B >= 0) and np.isfinite(B).all()
            and np.isfinite(U).all()):           # the margin argument needs b >= 0, finite values
        P = _drop_dominated_at_beliefs(U, B, tol, keep)
        return first[keep], (P if keep.all() else None)
    UT = np.ascontiguousarray(U.T)                  # (S, n)
    step = max(1, (1 << 18) // max(1, n))
    for i0 in range(0, n, step):
        rows = np.arange(i0, min(n, i0 + step))
        # pairs (i, j) with α_j ≥ α_i − tol on the first few states, then the survivors in full
        cand = UT[0][None, :] >= UT[0, rows][:, None] - tol
        for s in range(1, min(4, UT.shape[0])):
            cand &= UT[s][None, :] >= UT[s, rows][:, None] - tol
        ii, jj = cand.nonzero()
        i, j = rows[ii], jj
        # α_j ≥ α_i − tol on the other states, a block of states at a time on the pairs left
        # (they thin out fast: no (pairs, S) gathers), then α_j ≤ α_i + tol on the survivors
        for s0 in range(4, UT.shape[0], 4):
            if not i.size:
                break
            blk = UT[s0:s0 + 4]
            ge = (blk[:, j] >= blk[:, i] - tol).all(axis=0)
            i, j = i[ge], j[ge]
        _drop(U, i, j, tol, keep, checked=True)
    return first[keep], None


def _drop(U, i, j, tol, keep, checked=False) -> None:
    """keep[i] = False for the pairs (i, j) with α_j ≥ α_i − tol everywhere (``checked``: known)
    and α_j ≰ α_i + tol somewhere or j < i."""
    if not i.size:
        return
    if not checked:
        ge = (U[j] >= U[i] - tol).all(axis=1)
        i, j = i[ge], j[ge]
    le = (U[j] <= U[i] + tol).all(axis=1)            # with ge: equal within tol
    keep[i[~le | (j < i)]] = False


def _drop_dominated_at_beliefs(U, B, tol, keep) -> np.ndarray:
    """The pointwise test of :func:`prune_vectors`, on the pairs that pass it at one belief each.

    If α_j ≥ α_i − tol everywhere then b·α_j ≥ b·α_i − tol Σb exactly at every b ≥ 0, and each
    computed product differs from the exact one by at most γ_S b·|α| (any summation order, with
    or without FMA; γ_S = S u / (1 − S u)): so such a j has P[b, j] ≥ P[b, i] − margin(b) at
    every belief, margin(b) = tol Σb + 2 γ_S b·max|α| (with slack for the rounding of the test
    itself). Hence a vector that beats every other by more than margin(b) at some belief is not
    dominated; each other α_i is compared state by state only with the α_j that pass at the
    belief b_i where α_i comes closest to the best vector. O(|B|·|Γ|·S) flops and few calls.
    Returns P = B·Uᵀ (as computed: entries changed on the way are restored)."""
    n, S = U.shape
    P = B @ U.T                                                       # (nB, n)
    rows = np.arange(len(P))
    arg = P.argmax(axis=1)
    top = P[rows, arg]
    err = 8.0 * (S + 2) * _UNIT_ROUNDOFF
    margin = (tol * B.sum(axis=1) + err * (B @ np.abs(U).max(axis=0))) * (1.0 + 1e-6) + _TINY
    P[rows, arg] = -np.inf
    clear = top - P.max(axis=1) > margin                              # a clear winner at b
    P[rows, arg] = top
    winner = np.zeros(n, bool)
    winner[arg[clear]] = True
    check = np.flatnonzero(~winner)
    if not check.size:
        return P
    b = (P[:, check] - top[:, None]).argmax(axis=0)                   # b_i
    step = max(1, (1 << 18) // n)
    for c0 in range(0, check.size, step):
        i, bi = check[c0:c0 + step], b[c0:c0 + step]
        Pb = P[bi]                                                    # (m, n): b_i·α_j
        ii, j = np.divmod(np.flatnonzero(Pb >= (Pb[np.arange(len(i)), i] - margin[bi])[:, None]), n)
        _drop(U, i[ii], j, tol, keep)                                 # (1-D flatnonzero: faster)
    return P
