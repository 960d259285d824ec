"""apverify.problems: the rational ring (``ring:reward=max,exact=1``) is the float ring in Fractions.

Differential: the exact ring and the float ring with the same parameters have the same T, O, Γρ, γ and
b0 to float precision, and the exact tree's V*_t and V^G_t (Fractions) equal the float tree's to
1e-12; the default ring keeps its name. Negative controls: another ``stay`` is seen; ``exact=1`` with ρ = −H is refused.
"""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from apverify.errors import UsageError
from apverify.io import load_model
from apverify.problems import parse_spec, ring_tracking
from solvers import tree


def _numbers(m):
    T = np.asarray(m.transition(()), float)
    O = [np.asarray(m.observation((i,)), float) for i in range(m.n_sensors)]
    return T, O, np.asarray(m.belief_reward.vectors, float), float(m.discount), np.asarray(m.initial_belief, float)


@settings(max_examples=25, deadline=None)
@given(cells=st.integers(1, 5), k=st.integers(0, 3), p=st.sampled_from([0.6, 0.7, 0.85, 1.0]),
       stay=st.sampled_from([0.5, 0.7, 0.9, 1.0]), fp=st.sampled_from([0.0, 0.1]),
       discount=st.sampled_from([0.9, 0.95, 0.99]), offset=st.sampled_from([0.0, 0.25]))
def test_the_exact_ring_is_the_float_ring_in_fractions(cells, k, p, stay, fp, discount, offset):
    kw = dict(cells=cells, k=min(k, cells), p=p, stay=stay, false_positive=fp, discount=discount, offset=offset,
              reward="max")
    exact, flt = ring_tracking(**kw, exact=True), ring_tracking(**kw)
    assert all(isinstance(v, Fraction) for v in np.asarray(exact.transition(())).ravel())
    assert isinstance(exact.discount, Fraction)
    for a, b in zip(_numbers(exact), _numbers(flt)):
        if isinstance(a, list):
            for x, y in zip(a, b):
                np.testing.assert_allclose(x, y, rtol=0, atol=1e-15)
        else:
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)


@pytest.mark.parametrize("cells,k,stay", [(3, 2, 0.7), (3, 1, 0.5), (4, 2, 0.9)])
def test_the_exact_tree_on_the_rational_ring_is_the_float_tree(cells, k, stay):
    exact = ring_tracking(cells, k, stay=stay, discount=0.9, reward="max", exact=True)
    flt = ring_tracking(cells, k, stay=stay, discount=0.9, reward="max")
    for kind in ("optimal", "greedy"):
        ve = tree.values_by_horizon(exact, [1, 2, 3], kind)
        vf = tree.values_by_horizon(flt, [1, 2, 3], kind)
        for t in ve:
            assert isinstance(ve[t][0], Fraction)
            assert float(ve[t][0]) == pytest.approx(float(vf[t][0]), abs=1e-12)
    # negative control: another stay is another model (the comparison can fail)
    other = tree.optimal_values(ring_tracking(cells, k, stay=0.6, discount=0.9, reward="max", exact=True), [3])
    assert other[3][0] != tree.optimal_values(exact, [3])[3][0]


def test_the_spec_names_the_rational_ring():
    m = load_model("ring:cells=3,k=2,discount=0.9,reward=max,exact=1")
    assert m.name == "ring:cells=3,k=2,p=0.7,stay=0.7,reward=max,exact=1"
    assert m.transition(())[0, 0] == Fraction(7, 10) and m.discount == Fraction(9, 10)
    assert parse_spec("ring:exact=1,reward=max")[1] == {"exact": True, "reward": "max"}
    assert load_model("ring:cells=3,k=2").name == "ring:cells=3,k=2,p=0.7,stay=0.7"     # the default unchanged


@pytest.mark.parametrize("spec,message", [("ring:exact=1", "exact=1 needs reward=max"),
                                          ("ring:reward=gain", "reward must be 'entropy'")])
def test_bad_reward_specs_are_refused_in_one_line(spec, message):
    with pytest.raises(UsageError, match=message) as e:
        load_model(spec)
    assert "\n" not in str(e.value)
