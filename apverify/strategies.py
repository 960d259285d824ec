"""Hypothesis strategies for models and beliefs, for apverify's tests and for users' own.

Requires ``hypothesis`` (``pip install 'apverify[test]'``)::

    from hypothesis import given
    from apverify.strategies import active_perception_pomdps

    @given(active_perception_pomdps(max_states=4, max_sensors=3))
    def test_my_solver(model):
        ...

Generated distributions have strictly positive entries unless ``allow_zeros`` is set, built from
integer weights so that shrinking moves toward small, round models. ``exact=True`` gives
``Fraction`` entries (for the exact-arithmetic checks).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from hypothesis import strategies as st

from apverify.model import ActivePerceptionPOMDP, POMDP

__all__ = ["distributions", "stochastic_matrices", "beliefs", "pomdps", "active_perception_pomdps"]


@st.composite
def distributions(draw, n: int, *, exact: bool = False, allow_zeros: bool = False, max_weight: int = 9):
    """A probability vector of length ``n`` from integer weights."""
    lo = 0 if allow_zeros else 1
    w = draw(st.lists(st.integers(lo, max_weight), min_size=n, max_size=n).filter(lambda x: sum(x) > 0))
    total = sum(w)
    if exact:
        return np.array([Fraction(x, total) for x in w], dtype=object)
    return np.array(w, dtype=float) / total


@st.composite
def stochastic_matrices(draw, rows: int, cols: int, **kw):
    """A (rows, cols) row-stochastic matrix."""
    return np.stack([draw(distributions(cols, **kw)) for _ in range(rows)])


def beliefs(n_states: int, **kw):
    """A belief over ``n_states`` states."""
    return distributions(n_states, **kw)


@st.composite
def pomdps(draw, *, max_states: int = 4, max_actions: int = 3, max_observations: int = 3,
           exact: bool = False, allow_zeros: bool = True):
    """A valid tabular POMDP with state rewards in [-10, 10] (integers)."""
    S = draw(st.integers(1, max_states))
    A = draw(st.integers(1, max_actions))
    Z = draw(st.integers(1, max_observations))
    kw = dict(exact=exact, allow_zeros=allow_zeros)
    T = np.stack([draw(stochastic_matrices(S, S, **kw)) for _ in range(A)])
    O = np.stack([draw(stochastic_matrices(S, Z, **kw)) for _ in range(A)])
    R = np.array(draw(st.lists(st.lists(st.integers(-10, 10), min_size=A, max_size=A),
                               min_size=S, max_size=S)), dtype=object if exact else float)
    if exact:
        R = np.vectorize(Fraction, otypes=[object])(R)
    b0 = draw(distributions(S, exact=exact, allow_zeros=allow_zeros))
    disc = draw(st.sampled_from([Fraction(1, 2), Fraction(9, 10), Fraction(1)] if exact else [0.5, 0.9, 0.95, 1.0]))
    return POMDP(T, O, R, discount=disc, initial_belief=b0, name="hypothesis-pomdp")


@st.composite
def active_perception_pomdps(draw, *, max_states: int = 4, max_sensors: int = 3, max_readings: int = 2,
                             exact: bool = False, allow_zeros: bool = False, budget_modes=("at_most", "exactly")):
    """A valid active-perception POMDP with conditionally independent sensors and ρ = −H."""
    S = draw(st.integers(1, max_states))
    N = draw(st.integers(1, max_sensors))
    kw = dict(exact=exact, allow_zeros=allow_zeros)
    T = draw(stochastic_matrices(S, S, **kw))
    sensors = [draw(stochastic_matrices(S, draw(st.integers(1, max_readings)), **kw)) for _ in range(N)]
    K = draw(st.integers(0, N))
    mode = draw(st.sampled_from(list(budget_modes)))
    b0 = draw(distributions(S, **kw))
    disc = Fraction(9, 10) if exact else draw(st.sampled_from([0.9, 0.95, 0.99]))
    return ActivePerceptionPOMDP(T, sensors, budget=K, budget_mode=mode, discount=disc,
                                 initial_belief=b0, name="hypothesis-ap")

