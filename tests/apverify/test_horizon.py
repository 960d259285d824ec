"""apverify.horizon.fixhorizon: the wrapper and the per-solver parameters give bit-identical results.

Differential: every solver — the tree (V*, V^G), exact VI, PBVI with every registered maximizer, the
bounds solver — solves a ring (sensor selection, PWLC ρ) and the classic ``tiger.95.POMDP`` file
(a state-reward POMDP) under both terminal conventions (and α-vectors as V_0 on tiger), once as
``Solver(horizon=h, terminal=c).solve(model)`` and once as ``Solver().solve(fixhorizon(model, h, c))``;
every value, vector, action and parameter must be equal bit for bit (``tobytes``). Negative controls:
the fingerprint tells two conventions apart (so the comparison can fail), and a conflicting explicit
horizon or terminal next to a wrapped model is refused in one line by every solver.
"""

import pickle
from pathlib import Path

import numpy as np
import pytest

from apverify.errors import ConventionError, UsageError
from apverify.formats.cassandra import read_pomdp
from apverify.horizon import FixedHorizonModel, fixhorizon, is_fixed, split
from apverify.kernel import compile_model
from apverify.problems import ring_tracking
from apverify.testing import check_solver, tangent_reward
from solvers.backup import MAXIMIZERS
from solvers.exact_vi import ExactVISolver
from solvers.pbvi import PBVISolver
from solvers.tree import TreeSolver
from solvers.value_bounds import BoundsEngine, BoundsSolver

TIGER = Path(__file__).resolve().parents[1] / "data" / "peer-models" / "tiger.95.POMDP"
H = 2


def ring():
    m = ring_tracking(cells=3, k=1, discount=0.9)
    m.belief_reward = tangent_reward(3)      # PWLC: exact VI and PBVI solve it as the tree does
    return m


def tiger():
    return read_pomdp(TIGER)


TIGER_V0 = np.array([[1.0, -2.0], [-0.5, 0.25]])       # α-vectors as V_0 (a third form of terminal)

#: (model, terminal) cases: both conventions on each model; tiger's "rho" is refused (no belief reward)
CASES = [("ring", "rho"), ("ring", "zero"), ("ring", None), ("tiger", "zero"), ("tiger", None),
         ("tiger", "vectors")]
MODELS = {"ring": ring, "tiger": tiger}


def _terminal(name):
    return TIGER_V0 if name == "vectors" else name


def _solvers(model_name):
    """(label, factory(horizon, terminal) -> object with a .run(model)), every solver for the model."""
    sensor = model_name == "ring"
    out = [("tree", lambda h, c: TreeSolver(h, c)),
           ("exact-vi", lambda h, c: ExactVISolver(h, c))]
    if sensor:
        out.append(("tree-greedy", lambda h, c: TreeSolver(h, c, maximizer="greedy")))
    for name in (MAXIMIZERS if sensor else ["exhaustive"]):
        out.append((f"pbvi-{name}", lambda h, c, name=name: PBVISolver(h, name, n_beliefs=12, terminal=c, seed=3)))
    return out


def _array_bytes(a):
    a = np.asarray(a)
    return (a.dtype.str, a.shape, a.tobytes() if a.dtype != object else repr(a.tolist()))


def fingerprint(res):
    """Every number of a SolveResult, bit for bit (timings left out)."""
    tables = {}
    for key, tab in res.tables.items():
        vals = getattr(tab, "values", None)
        vals = [_array_bytes(v) for v in vals] if isinstance(vals, list) else _array_bytes(vals)
        vecs = getattr(tab, "vectors", None)
        tables[key] = (vals, None if vecs is None else _array_bytes(vecs), repr(getattr(tab, "actions", None)))
    pols = [(_array_bytes(p.vectors), repr(p.actions)) for p in res.policies]
    params = {k: (_array_bytes(v) if isinstance(v, np.ndarray) else v) for k, v in res.params.items()}
    stats = {k: v for k, v in res.stats.items() if k in ("value_b0", "nodes_per_level", "vectors", "n_beliefs")}
    return res.solver, params, tables, pols, repr(stats)


@pytest.mark.parametrize("model_name,convention", CASES)
def test_every_solver_gives_the_same_bits_wrapped_and_with_parameters(model_name, convention):
    model = MODELS[model_name]()
    terminal = _terminal(convention)
    for label, make in _solvers(model_name):
        with_params = fingerprint(make(H, terminal).solve(model))
        wrapped = fingerprint(make(None, None).solve(fixhorizon(model, H, terminal)))
        assert wrapped == with_params, f"{label} on {model_name}, terminal={convention}"
        # an explicit parameter equal to the wrapper's is not a conflict
        same = fingerprint(make(H, terminal).solve(fixhorizon(model, H, terminal)))
        assert same == with_params, label


# greedy bounds need sensor sets (refused on a plain POMDP, wrapped or not)
@pytest.mark.parametrize("model_name,convention,maximizer",
                         [(m, c, x) for m, c in CASES if c != "vectors"
                          for x in (["exhaustive", "greedy"] if m == "ring" else ["exhaustive"])])
def test_the_bounds_solver_and_engine_give_the_same_intervals(model_name, convention, maximizer):
    model = MODELS[model_name]()
    b0 = np.asarray(model.initial_belief, float)
    keys = ("lower", "upper", "width", "depth", "complete", "nodes", "kind", "terminal")
    a = BoundsSolver(H, convention, maximizer, budget_seconds=600).interval(model, b0)
    b = BoundsSolver(maximizer=maximizer, budget_seconds=600).interval(fixhorizon(model, H, convention), b0)
    assert {k: a[k] for k in keys} == {k: b[k] for k in keys}
    kind = "greedy" if maximizer == "greedy" else "optimal"
    e1 = BoundsEngine(model, terminal=convention).values(b0[None], H, kind)
    e2 = BoundsEngine(fixhorizon(model, H, convention)).values(b0[None], H, kind)
    assert e1.lower.tobytes() == e2.lower.tobytes() and e1.upper.tobytes() == e2.upper.tobytes()


def test_negative_control_the_fingerprint_tells_the_conventions_apart():
    m = ring()
    rho = fingerprint(TreeSolver().solve(fixhorizon(m, H, "rho")))
    zero = fingerprint(TreeSolver().solve(fixhorizon(m, H, "zero")))
    assert rho != zero
    assert fingerprint(ExactVISolver(H).solve(m)) != fingerprint(ExactVISolver(H + 1).solve(m))


def _conflicts():
    yield "tree", lambda **kw: TreeSolver(**kw).solve
    yield "exact-vi", lambda **kw: ExactVISolver(**kw).solve
    yield "pbvi", lambda **kw: PBVISolver(**kw, n_beliefs=4).solve
    b0 = ring().initial_belief
    yield "bounds", lambda **kw: (lambda m: BoundsSolver(**kw).interval(m, b0))


@pytest.mark.parametrize("label,solve", list(_conflicts()), ids=[c[0] for c in _conflicts()])
def test_a_conflicting_parameter_next_to_a_wrapped_model_is_refused_in_one_line(label, solve):
    problem = fixhorizon(ring(), H, "rho")
    with pytest.raises(UsageError, match=r"^horizon: the solver was given horizon=3 .*fixhorizon") as e:
        solve(horizon=3)(problem)
    assert "\n" not in str(e.value)
    with pytest.raises(UsageError, match=r"^terminal: the solver was given terminal='zero' .*terminal='rho'") as e:
        solve(terminal="zero")(problem)
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="horizon: expected an integer >= 0, found None; give the solver horizon="):
        solve()(ring())                               # neither a horizon nor a wrapper


def test_the_bounds_engine_and_the_kernel_refuse_a_conflicting_terminal():
    problem = fixhorizon(ring(), H, "zero")
    with pytest.raises(UsageError, match="^terminal: "):
        BoundsEngine(problem, terminal="rho")
    with pytest.raises(UsageError, match="^terminal: "):
        compile_model(problem, "rho")
    assert compile_model(problem).horizon == H and compile_model(problem).terminal == "zero"
    assert compile_model(ring()).horizon is None


def test_terminal_is_resolved_once_by_the_kernel():
    # None becomes the convention in force; "rho" without a belief reward is refused, as the solvers refuse it
    assert fixhorizon(ring(), 1).terminal == "rho" and fixhorizon(tiger(), 1).terminal == "zero"
    with pytest.raises(ConventionError) as wrapped:
        fixhorizon(tiger(), 1, "rho")
    with pytest.raises(ConventionError) as param:
        TreeSolver(1, "rho").solve(tiger())
    assert str(wrapped.value) == str(param.value) and "\n" not in str(wrapped.value)
    with pytest.raises(ValueError, match="horizon"):
        fixhorizon(ring(), -1)
    with pytest.raises(ValueError, match="terminal: expected vectors of shape"):
        fixhorizon(tiger(), 1, np.zeros((1, 5)))


def test_the_wrapper_reads_through_and_nests():
    m = ring()
    w = fixhorizon(m, 3, "zero")
    assert isinstance(w, FixedHorizonModel) and is_fixed(w) and not is_fixed(m)
    assert w.n_states == m.n_states and w.action_list() == m.action_list()
    assert np.array_equal(w.initial_belief, m.initial_belief)
    assert split(w) == (m, 3, "zero") and split(m, 4, "rho") == (m, 4, "rho")
    assert split(fixhorizon(w, 3)) == (m, 3, "zero")          # a wrapper of a wrapper: the same h and V_0
    with pytest.raises(UsageError):
        fixhorizon(w, 4)
    assert "fixhorizon(" in repr(w)
    again = pickle.loads(pickle.dumps(w))                     # the suite's processes pickle models
    assert split(again)[1:] == (3, "zero") and again.n_states == m.n_states


def test_check_solver_takes_a_solver_without_horizon_and_wrapped_models():
    r = check_solver(ExactVISolver(), [ring(), tiger()], horizons=(1, 2))
    assert r["passed"] and len(r["models"]) == 4
    r = check_solver(PBVISolver(maximizer="greedy", n_beliefs=8), [fixhorizon(ring(), 2, "zero")],
                     horizons=(1, 2, 3), exact=False)
    assert r["passed"] and [row["t"] for row in r["models"]] == [1, 2]
    # negative control: a solver whose values are wrong for the wrapper's V_0 fails against the tree
    class ZeroIgnoringSolver(ExactVISolver):
        def solve(self, model):
            inner, h, _ = split(model, self.horizon)
            return ExactVISolver(h, "rho").solve(inner)
    r = check_solver(ZeroIgnoringSolver(), [fixhorizon(ring(), 2, "zero")], raise_on_failure=False)
    assert not r["passed"]
