r"""Conformance checks of the maximizer and policy protocols (re-exported by :mod:`apverify.testing`).

:func:`check_maximizer` runs a maximizer (:class:`apverify.maximize.SetMaximizer`: ``name``,
``ties``, ``set_evaluations``, ``maximize(f, K, mode=...)``) on small set functions and checks

1. **budget**: the set is a sorted tuple of distinct elements of the ground set whose size is one
   of :func:`apverify.conventions.feasible_sizes` (at most K, or exactly K), never over budget;
2. **reference**: the same set as the reference of its kind — Algorithm 1 by brute force over the
   table for an element-wise maximizer (``elementwise = True``: greedy, lazy greedy on submodular
   functions), the lowest-bitmask optimum by enumeration otherwise (``exhaustive``) — on coverage
   functions with **ties** (duplicated sensors, exact and within rounding noise 1e-13 of each
   other) and on random ones;
3. **cost**: ``set_evaluations(n, K)`` is a positive int and, when the result counts its
   evaluations, they do not exceed it (plus f(∅));
4. **determinism**: the same set twice.

The references here are written independently of :mod:`apverify.maximize` (a loop over the table
per step, ``numpy.argmax`` after snapping scores within the tie tolerance), so that the library's
own maximizers are checked by them, not against themselves.

:func:`check_policy` checks a :class:`apverify.policy.Policy` on a model: every ``action(b, t)`` is
an action of the model (a feasible sensor set: within budget), ``batch(B, t)`` equals the actions
one at a time, the same action twice, and a policy that says it ignores t (``uses_t`` False) acts
the same at every t.

Both raise :class:`AssertionError` naming the check, the case and the sets; success returns a report.
"""

from __future__ import annotations

import numpy as np

from apverify.conventions import TIE_RTOL, feasible_sizes

__all__ = ["check_maximizer", "check_policy", "maximizer_cases", "reference_greedy", "reference_exhaustive"]


def _fail(what: str, obj, msg: str):
    label = getattr(obj, "name", None) or type(obj).__name__
    raise AssertionError(f"{what} on {label}: {msg}")


def _coverage_table(cover: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """f(A) = Σ_u w_u [u covered by some e ∈ A] over every mask (monotone submodular)."""
    n = cover.shape[0]
    table = np.zeros(1 << n)
    for m in range(1 << n):
        covered = np.zeros(cover.shape[1], bool)
        for e in range(n):
            if (m >> e) & 1:
                covered |= cover[e]
        table[m] = float(weights[covered].sum())
    return table


def maximizer_cases(seed: int = 0) -> list[tuple[str, np.ndarray]]:
    """(name, table over 2^n masks) of the set functions :func:`check_maximizer` uses: coverage
    functions with duplicated elements (exact ties; and ties within 1e-13, below the tie tolerance),
    a modular function with equal weights (every set of a size ties), and random coverage."""
    rng = np.random.default_rng(seed)
    out = []
    cover = np.array([[1, 1, 0, 0, 0], [0, 0, 1, 1, 0], [1, 1, 0, 0, 0], [0, 0, 1, 1, 0], [0, 0, 0, 0, 1]], bool)
    w = np.array([1.0, 1.0, 1.0, 1.0, 0.5])
    out.append(("coverage with duplicated sensors (exact ties)", _coverage_table(cover, w)))
    noisy = _coverage_table(cover, w)
    noisy = noisy + 1e-13 * rng.standard_normal(noisy.size) * (np.arange(noisy.size) > 0)
    out.append(("coverage with duplicated sensors (ties within 1e-13)", noisy))
    out.append(("modular, equal weights", np.array([bin(m).count("1") * 0.7 for m in range(1 << 5)])))
    for i in range(3):
        c = rng.random((6, 8)) < 0.35
        out.append((f"random coverage {i}", _coverage_table(c, rng.random(8) + 0.1)))
    return out


def _tied_first(scores, rtol: float = TIE_RTOL, scale=None) -> int:
    """Lowest index among the scores within rtol·max(1, |scale|) of the best (scale: the best)."""
    scores = np.asarray(scores, float)
    top = np.nanmax(scores)
    tol = rtol * max(1.0, abs(top) if scale is None else abs(scale))
    return int(np.flatnonzero(scores >= top - tol)[0])


def reference_greedy(table: np.ndarray, K: int) -> tuple[int, ...]:
    """Algorithm 1 by brute force: K times the element of largest f(Y ∪ {e}), ties to the lowest."""
    n = int(np.log2(len(table)))
    scale = float(np.max(np.abs(table)))
    Y = 0
    for _ in range(min(K, n)):
        cand = [e for e in range(n) if not (Y >> e) & 1]
        e = cand[_tied_first([table[Y | (1 << c)] for c in cand], scale=scale)]
        Y |= 1 << e
    return tuple(e for e in range(n) if (Y >> e) & 1)


def reference_exhaustive(table: np.ndarray, K: int, mode: str = "at_most") -> tuple[int, ...]:
    """The optimum over the sets of a feasible size, ties to the lowest bitmask."""
    n = int(np.log2(len(table)))
    sizes = set(feasible_sizes(K, mode))
    masks = [m for m in range(1 << n) if bin(m).count("1") in sizes]
    m = masks[_tied_first([table[m] for m in masks], scale=float(np.max(np.abs(table))))]
    return tuple(e for e in range(n) if (m >> e) & 1)


def check_maximizer(maximizer, *, budgets=(1, 2, 3), modes=("at_most",), seed: int = 0) -> dict:
    """Run the maximizer conformance checks (module docstring); returns ``{"passed": True, "cases": n}``."""
    from apverify.setfun import SetFunction

    for attr in ("name", "ties", "set_evaluations", "maximize"):
        if not hasattr(maximizer, attr):
            _fail("check_maximizer[protocol]", maximizer, f"no attribute {attr!r} (the protocol of apverify.maximize)")
    elementwise = bool(getattr(maximizer, "elementwise", False))
    n_cases = 0
    for name, table in maximizer_cases(seed):
        n = int(np.log2(len(table)))
        f = SetFunction(table)
        for K in budgets:
            for mode in modes:
                res = maximizer.maximize(f, K, mode=mode)
                sel = tuple(res.selected)
                case = f"{name}, K={K}, {mode}"
                if sel != tuple(sorted(set(sel))) or any(not 0 <= e < n for e in sel):
                    _fail("check_maximizer[budget]", maximizer, f"{case}: {sel} is not a sorted set of elements of 0..{n - 1}")
                allowed = [j for j in feasible_sizes(K, mode) if j <= n] if not elementwise else list(range(min(K, n) + 1))
                if len(sel) not in allowed:
                    _fail("check_maximizer[budget]", maximizer,
                          f"{case}: {sel} holds {len(sel)} elements, outside the budget (allowed sizes {allowed})")
                want = reference_greedy(table, K) if elementwise else reference_exhaustive(table, K, mode)
                if sel != want:
                    _fail("check_maximizer[reference]", maximizer,
                          f"{case}: chose {sel} (f = {table[sum(1 << e for e in sel)]:.15g}), the reference "
                          f"{'greedy' if elementwise else 'optimum'} with ties to the lowest index chooses {want} "
                          f"(f = {table[sum(1 << e for e in want)]:.15g})")
                est = maximizer.set_evaluations(n, K, mode, 0)
                if not isinstance(est, (int, np.integer)) or est < 1:
                    _fail("check_maximizer[cost]", maximizer, f"set_evaluations({n}, {K}) = {est!r}, expected an int >= 1")
                used = getattr(res, "evaluations", getattr(res, "n_candidates", None))
                if used is not None and used > est + 1:
                    _fail("check_maximizer[cost]", maximizer, f"{case}: {used} evaluations, above its estimate {est} (+ f(∅))")
                again = tuple(maximizer.maximize(f, K, mode=mode).selected)
                if again != sel:
                    _fail("check_maximizer[determinism]", maximizer, f"{case}: {sel} then {again}")
                n_cases += 1
    return {"passed": True, "cases": n_cases}


def _is_action(model, a) -> bool:
    if hasattr(model, "is_feasible") and hasattr(model, "n_sensors"):
        try:
            return isinstance(a, tuple) and bool(model.is_feasible(a)) and a == tuple(sorted(set(a)))
        except (TypeError, ValueError):
            return False
    return a in model.action_list()


def check_policy(policy, model, *, horizons=(1, 2), n_beliefs: int = 6, seed: int = 0, atol: float = 1e-9) -> dict:
    """Run the policy conformance checks (module docstring) of ``policy`` on ``model``."""
    from apverify.beliefs import sample_reachable
    from apverify.policy import as_policy

    pol = as_policy(policy)
    label = f"{getattr(pol, 'description', type(pol).__name__)} / {getattr(model, 'name', type(model).__name__)}"
    B = np.vstack([np.asarray(model.initial_belief, float)[None],
                   sample_reachable(model, n_beliefs - 1, max(horizons), seed=seed)]) if n_beliefs > 1 \
        else np.asarray(model.initial_belief, float)[None]
    for t in horizons:
        one = [pol.action(b, t) for b in B]
        bad = [(i, a) for i, a in enumerate(one) if not _is_action(model, a)]
        if bad:
            i, a = bad[0]
            raise AssertionError(f"check_policy[action] on {label}: action({B[i].round(4).tolist()}, t={t}) = {a!r} "
                                 "is not an action of the model (a feasible set within the budget)")
        if not pol.uses_history:
            batched = list(pol.batch(B, t))
            if batched != one:
                i = next(i for i, (x, y) in enumerate(zip(batched, one)) if x != y)
                raise AssertionError(f"check_policy[batch] on {label}: batch(B, t={t})[{i}] = {batched[i]!r}, "
                                     f"action(B[{i}], t={t}) = {one[i]!r}")
        again = [pol.action(b, t) for b in B]
        if again != one:
            raise AssertionError(f"check_policy[determinism] on {label}: two calls at t={t} differ")
        if not pol.uses_t and t != horizons[0]:
            first = [pol.action(b, horizons[0]) for b in B]
            if first != one:
                raise AssertionError(f"check_policy[uses_t] on {label}: uses_t is False but the actions at "
                                     f"t={horizons[0]} and t={t} differ")
    return {"passed": True, "beliefs": len(B), "horizons": list(horizons)}
