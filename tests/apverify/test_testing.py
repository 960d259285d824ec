"""Tests of apverify.testing.check_solver: reference solvers pass, broken solvers are flagged
with the name of the failed check (negative controls)."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest

import apverify
from apverify.results import AlphaVectorPolicy, SolveResult
from apverify.testing import check_solver, default_models, tangent_reward, tiger
from solvers.exact_vi import ExactVISolver
from solvers.tree import TreeSolver


class _Shifted:
    """Wraps a solver and shifts its values by ``delta`` (and can add noise)."""

    def __init__(self, inner, delta=0.0, noise=False, seed=None):
        self.inner, self.delta, self.noise, self.seed = inner, delta, noise, seed
        self._rng = np.random.default_rng()

    def solve(self, model):
        res = self.inner.solve(model)
        shift = self.delta + (self._rng.normal() * 1e-3 if self.noise else 0.0)
        out = copy.copy(res)
        out.policies = [AlphaVectorPolicy(p.vectors + shift, p.actions, p.horizon) for p in res.policies]
        if res.value_fn is not None:
            out.value_fn = lambda b, t: res.value_fn(b, t) + shift
        return out


def test_tree_passes_and_reports():
    rep = check_solver(TreeSolver(3))
    assert rep["passed"] and not rep["failures"]
    assert {r["model"] for r in rep["models"]} == {m.name for m in default_models()}
    assert all(r["diff"] == 0 for r in rep["models"])


def test_exact_vi_passes():
    rep = check_solver(ExactVISolver(2), horizons=(1, 2))
    assert rep["passed"] and max(abs(r["diff"]) for r in rep["models"]) <= 1e-9


@pytest.mark.slow
def test_exact_vi_passes_at_horizon_3():
    assert check_solver(ExactVISolver(3))["passed"]


def test_a_factory_is_called_per_horizon():
    made = []

    def make(h):
        made.append(h)
        return ExactVISolver(h)

    check_solver(make, models=[tiger()], horizons=(1, 2, 3))
    assert made[:3] == [1, 2, 3]


def test_wrong_values_are_flagged():
    with pytest.raises(AssertionError, match=r"check_solver\[value\] on tiger: V_1\(b0\) = -0\.9"):
        check_solver(_Shifted(ExactVISolver(2), delta=0.1), models=[tiger()], horizons=(1, 2))


def test_approximate_solvers_must_stay_below():
    below = _Shifted(ExactVISolver(2), delta=-0.5)
    assert check_solver(below, models=[tiger()], horizons=(1, 2), exact=False)["passed"]
    with pytest.raises(AssertionError, match="value"):
        check_solver(below, models=[tiger()], horizons=(1, 2))
    above = _Shifted(ExactVISolver(2), delta=+0.5)
    with pytest.raises(AssertionError, match=r"upper-bound.*exceeds"):
        check_solver(above, models=[tiger()], horizons=(1, 2), exact=False)


def test_nondeterminism_is_flagged():
    with pytest.raises(AssertionError, match="determinism"):
        check_solver(_Shifted(ExactVISolver(1), noise=True), models=[tiger()], horizons=(1,), atol=1.0)


class _Bad:
    def __init__(self, what):
        self.what = what

    def solve(self, model):
        if self.what == "type":
            return {"value": 0.0}
        S = model.n_states
        if self.what == "nan":
            return SolveResult("bad", {"horizon": 1}, value_fn=lambda b, t: float("nan"))
        if self.what == "shape":
            pols = [AlphaVectorPolicy(np.zeros((1, S)), [None]), AlphaVectorPolicy(np.zeros((2, S + 1)), [0, 0])]
        elif self.what == "action":
            pols = [AlphaVectorPolicy(np.zeros((1, S)), [None]), AlphaVectorPolicy(np.zeros((1, S)), [99])]
        else:  # too short
            pols = [AlphaVectorPolicy(np.zeros((1, S)), [None])]
        return SolveResult("bad", {"horizon": 1}, policies=pols)


@pytest.mark.parametrize("what, check", [("type", "result-type"), ("nan", "finite"), ("shape", "policies"),
                                         ("action", "policies"), ("short", "policies")])
def test_malformed_results_are_flagged(what, check):
    with pytest.raises(AssertionError, match=re.escape(f"check_solver[{check}]")):
        check_solver(_Bad(what), models=[tiger()], horizons=(1,))


def test_failures_can_be_collected_instead_of_raised():
    rep = check_solver(_Shifted(TreeSolver(1), delta=1.0), models=[tiger(), tiger()], horizons=(1,),
                       raise_on_failure=False)
    assert not rep["passed"] and len(rep["failures"]) == 2


def test_solver_planning_too_short_is_flagged():
    with pytest.raises(AssertionError, match="horizon"):
        check_solver(TreeSolver(1), models=[tiger()], horizons=(1, 2))


def test_terminal_convention_is_taken_from_the_result():
    m = default_models()[1]                          # ring with tangents: default terminal rho
    assert check_solver(TreeSolver(2, terminal="zero"), models=[m], horizons=(1, 2))["passed"]
    assert check_solver(ExactVISolver(2, terminal="zero"), models=[m], horizons=(1, 2))["passed"]


def test_tangent_reward_vectors():
    r = tangent_reward(2, [[0.3, 0.7], [0.7, 0.3]])
    assert np.allclose(r.vectors, [[np.log(0.3), np.log(0.7)], [np.log(0.7), np.log(0.3)]])
    assert r.vectors[1, 0] == pytest.approx(-0.3567, abs=1e-4)


def test_apverify_does_not_import_solvers_by_name():
    root = Path(apverify.__file__).parent
    for path in [root / "testing.py", *sorted((root / "commands").glob("*.py"))]:
        text = path.read_text()
        assert not re.search(r"^\s*(from|import)\s+solvers\b", text, re.M), path


# -- named checks: one pytest test per check (scikit-learn's parametrize_with_checks) -----------------

from apverify.testing import Check, check_model, model_checks, parametrize_with_checks, solver_checks  # noqa: E402


@parametrize_with_checks([TreeSolver(2), tiger(), default_models()[3]], models=[tiger()], horizons=(1, 2))
def test_named_conformance_checks(check):
    check()


def test_solver_checks_are_named_per_check_and_model():
    names = [c.name for c in solver_checks(TreeSolver(1), models=[tiger()], horizons=(1,))]
    assert names == ["result[tiger]", "value[tiger]", "determinism[tiger]"]
    shifted = {c.name: c for c in solver_checks(_Shifted(TreeSolver(1), delta=1.0), models=[tiger()], horizons=(1,))}
    shifted["result[tiger]"]()                       # well formed ...
    with pytest.raises(AssertionError, match=re.escape("check_solver[value] on tiger")):
        shifted["value[tiger]"]()                    # ... but wrong: only the value check fails
    shifted["determinism[tiger]"]()


def test_model_checks_pass_on_the_built_in_models():
    for m in default_models():
        rep = check_model(m)
        assert rep["passed"] and [n.split("[")[0] for n in rep["checks"]] == ["protocol", "stochastic",
                                                                             "belief-reward", "tree"]


class _Wobbly:
    """A model-like object with a leaking transition (rows sum to 0.9): negative control."""

    def __init__(self, leak=0.1, discount=0.9, actions=True):
        self.inner, self.leak, self.discount = tiger(), leak, discount
        self.n_states, self.initial_belief, self.name = 2, np.array([0.5, 0.5]), "wobbly"
        self.belief_reward = None
        if actions:
            self.action_list = self.inner.action_list

    def transition(self, a):
        return self.inner.transition(a) * (1 - self.leak)

    def observation(self, a):
        return self.inner.observation(a)


def test_model_checks_flag_what_is_wrong():
    checks = {c.name: c for c in model_checks(_Wobbly())}
    checks["protocol[wobbly]"]()
    with pytest.raises(AssertionError, match=re.escape("check_model[stochastic] on wobbly")):
        checks["stochastic[wobbly]"]()
    with pytest.raises(AssertionError, match=re.escape("check_model[protocol]")):
        check_model(_Wobbly(actions=False))
    with pytest.raises(AssertionError, match=re.escape("check_model[discount]")):
        check_model(_Wobbly(leak=0.0, discount=1.5))
    assert isinstance(checks["tree[wobbly]"], Check)
