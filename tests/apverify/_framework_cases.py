"""Exact (Fraction) models and belief rewards shared by the tests of apverify.frameworks, apverify.reductions,
apverify.dynamics_view and proofs_checks."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np

from apverify.frameworks import tangent_set_from_spec
from apverify.model import POMDP, ActivePerceptionPOMDP
from apverify.rewards import PWLCReward


def fr(rows):
    """An object array of Fractions from nested lists of ints/Fractions/strings."""
    return np.vectorize(F, otypes=[object])(np.array(rows, dtype=object))


def exact_ring(cells: int, k: int, p=F(7, 10), stay=F(7, 10), discount=F(9, 10)) -> ActivePerceptionPOMDP:
    """The ring tracking problem of the paper's Section 7 with Fraction T and O (p = 7/10)."""
    n = cells
    T = fr([[0] * n for _ in range(n)])
    for i in range(n):
        T[i, i] += stay
        T[i, (i + 1) % n] += (1 - stay) / 2
        T[i, (i - 1) % n] += (1 - stay) / 2
    sensors = [fr([[p, 1 - p] if s == i else [0, 1] for s in range(n)]) for i in range(n)]
    return ActivePerceptionPOMDP(T, sensors, budget=k, discount=discount, initial_belief=fr([F(1, n)] * n),
                                 name=f"exact-ring:cells={n},k={k}")


def tiger_like(hybrid: bool = False, discount=F(19, 20)) -> POMDP:
    """Two states; listen (accurate 17/20), peek (7/10, state may flip 1/10), reset (uniform)."""
    T = fr([[[1, 0], [0, 1]], [[F(9, 10), F(1, 10)], [F(1, 10), F(9, 10)]], [[F(1, 2), F(1, 2)]] * 2])
    O = fr([[[F(17, 20), F(3, 20)], [F(3, 20), F(17, 20)]], [[F(7, 10), F(3, 10)], [F(3, 10), F(7, 10)]],
            [[F(1, 2), F(1, 2)]] * 2])
    R = fr([[F(-1, 10), 0, F(1, 5)], [F(-1, 10), 0, F(-3, 10)]]) if hybrid else None
    return POMDP(T, O, R, discount=discount, initial_belief=fr([F(2, 5), F(3, 5)]),
                 actions=["listen", "peek", "reset"], name="tiger-like" + ("-hybrid" if hybrid else ""))


def rational_tangents(n_states: int, per_state: int) -> PWLCReward:
    """Rational approximations of the tangents ln c(s) at K points per state (any PWLC ρ will do)."""
    return tangent_set_from_spec(f"per-state:{per_state}", n_states, exact=True)


def unit_vectors(n_states: int) -> PWLCReward:
    """The paper's Γρ of unit vectors α_i(s) = [s = i] (the POMDP-IR of eq. example)."""
    return PWLCReward(fr(np.eye(n_states, dtype=int).tolist()))


# -- the engine at one belief and one horizon (the former apverify.evaluation signatures) ----------

def optimal_value(problem, horizon, *, belief=None, terminal="rho", **kw):
    """V*_h at one belief (the initial belief by default), from :mod:`solvers.tree`."""
    from solvers.tree import optimal_values

    return optimal_values(problem, [horizon], beliefs=belief, terminal=terminal, **kw)[horizon][0]


def evaluate_policy(problem, policy, horizon, *, belief=None, terminal="rho", **kw):
    """V^π_h at one belief (the initial belief by default), from :mod:`solvers.tree`."""
    from solvers.tree import policy_values

    return policy_values(problem, policy, [horizon], beliefs=belief, terminal=terminal, **kw)[horizon][0]
