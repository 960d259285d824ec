"""Conformance tests for solvers, including users' own (scikit-learn's ``check_estimator`` idea).

:func:`check_solver` runs a solver on small models and compares it with the exhaustive belief
tree, found through the registry (``apverify.registry.get("solver", "tree")``, never imported by
name). It checks that

1. ``solve(model)`` returns a :class:`~apverify.results.SolveResult`;
2. V_t(b0) is finite for every checked horizon t, and equals the tree's V*_t(b0) within ``atol``
   (``exact=True``: exact solvers) or lies below it (``exact=False``: approximate solvers whose
   values are lower bounds, such as PBVI; V_t(b0) ≤ V*_t(b0) + atol);
3. ``policies`` (when the result has any) hold one :class:`~apverify.results.AlphaVectorPolicy`
   per horizon t = 0..h, each with vectors of shape (n, |S|), n ≥ 1, finite entries, one action
   per vector, and every action of t ≥ 1 an action of the model;
4. solving twice with the same seed gives the same values and vectors (determinism).

The tree uses the terminal convention of a model wrapped by :func:`apverify.horizon.fixhorizon`,
else the one the solver reports in ``result.params["terminal"]`` (else the solver's ``terminal``
attribute, else the model's default). A solver whose ``horizon`` is None is given each model
wrapped (``fixhorizon(model, max(horizons), solver.terminal)``).

A failure raises :class:`AssertionError` whose message names the check, the model, the horizon
and the numbers; success returns a report dict.

Named checks, one pytest test each (scikit-learn's ``parametrize_with_checks``):
:func:`solver_checks` and :func:`model_checks` yield :class:`Check` objects named
``"<check>[<model>]"``, and :func:`parametrize_with_checks` turns a list of solvers and models into
one parametrized test::

    from apverify.testing import parametrize_with_checks

    @parametrize_with_checks([MySolver(horizon=3), my_model()])
    def test_conformance(check):
        check()

:func:`check_solver` and :func:`check_model` run every check at once. :func:`check_model` checks
the model protocol (``n_states``, ``action_list()``, ``transition(a)`` and ``observation(a)``
stochastic matrices of the right shapes, ``discount`` in (0, 1], ``initial_belief`` a distribution,
``belief_reward`` None or a reward of the right shape) and that the exact tree values it.
:func:`check_maximizer` and :func:`check_policy` (:mod:`apverify.testing_protocols`) check the
maximizer protocol (budget, ties toward the lowest index, cost estimate, determinism) and the policy
protocol (feasible actions, batch = one at a time, determinism).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from apverify.horizon import fixhorizon, is_fixed, split
from apverify.model import POMDP, ActivePerceptionPOMDP
from apverify.results import AlphaVectorPolicy, SolveResult
from apverify.rewards import PWLCReward

from apverify.testing_protocols import check_maximizer, check_policy  # noqa: E402  (the protocols' checks)

__all__ = ["check_solver", "check_model", "check_maximizer", "check_policy", "solver_checks", "model_checks", "parametrize_with_checks", "Check",
           "default_models", "tiger", "tangent_reward", "mobile_line"]


def tiger(discount: float = 0.95) -> POMDP:
    """Kaelbling, Littman & Cassandra's tiger problem (``tiger.95.POMDP``): listen (−1, 85 %
    accurate), open-left, open-right (+10 / −100, then reset to the uniform belief)."""
    T = np.array([np.eye(2), np.full((2, 2), 0.5), np.full((2, 2), 0.5)])
    O = np.array([[[0.85, 0.15], [0.15, 0.85]], np.full((2, 2), 0.5), np.full((2, 2), 0.5)])
    R = np.array([[-1.0, -100.0, 10.0], [-1.0, 10.0, -100.0]])
    return POMDP(T, O, R, discount=discount, states=["tiger-left", "tiger-right"],
                 actions=["listen", "open-left", "open-right"],
                 observations=["tiger-left", "tiger-right"], name="tiger")


def tangent_reward(n_states: int, points=None) -> PWLCReward:
    """Tangents of ρ = −H at ``points`` (default: the centre and, for each state s, the belief
    with 0.7 on s and the rest spread evenly): α_c(s) = ln c(s) (``DESIGN.md`` §2)."""
    if points is None:
        pts = [np.full(n_states, 1.0 / n_states)]
        if n_states > 1:
            for s in range(n_states):
                c = np.full(n_states, 0.3 / (n_states - 1))
                c[s] = 0.7
                pts.append(c)
        points = np.array(pts)
    points = np.asarray(points, float)
    return PWLCReward(np.log(points), points)


def mobile_line(discount: float = 0.9) -> ActivePerceptionPOMDP:
    """Three cells on a line, a robot that either stays or shifts the target belief, two sensors."""
    stay = np.array([[0.8, 0.2, 0.0], [0.1, 0.8, 0.1], [0.0, 0.2, 0.8]])
    push = np.array([[0.2, 0.8, 0.0], [0.0, 0.2, 0.8], [0.0, 0.0, 1.0]])
    sensors = [np.array([[0.9, 0.1], [0.2, 0.8], [0.2, 0.8]]), np.array([[0.2, 0.8], [0.2, 0.8], [0.9, 0.1]])]
    return ActivePerceptionPOMDP(np.stack([stay, push]), sensors, budget=1, discount=discount,
                                 belief_reward=tangent_reward(3), movement_names=["stay", "push"],
                                 name="mobile-line")


def default_models() -> list:
    """Small models every PWLC solver must handle: a state-reward POMDP, sensor selection with
    both budget modes, a mobile robot, and a random model, all with PWLC (tangent) rewards."""
    from apverify.problems import random_active_perception, ring_tracking

    ring = ring_tracking(cells=3, k=1, discount=0.9)
    ring.belief_reward = tangent_reward(3)
    ring.name = "ring:cells=3,k=1 (tangents)"
    ring4 = ring_tracking(cells=4, k=2, mode="exactly", discount=0.9)
    ring4.belief_reward = tangent_reward(4)
    ring4.name = "ring:cells=4,k=2,mode=exactly (tangents)"
    rnd = random_active_perception(states=3, sensors=3, k=2, seed=1, discount=0.9)
    rnd.belief_reward = tangent_reward(3)
    rnd.name = "random:states=3,sensors=3,k=2,seed=1 (tangents)"
    return [tiger(), ring, ring4, mobile_line(), rnd]


def _fail(check: str, model, msg: str):
    label = getattr(model, "name", None) or repr(model)
    raise AssertionError(f"check_solver[{check}] on {label}: {msg}")


def _num(x) -> float:
    return float(x)


def _check_policies(res: SolveResult, model, h: int) -> None:
    if not res.policies:
        return
    if len(res.policies) != h + 1:
        _fail("policies", model, f"expected {h + 1} policies (t = 0..{h}), found {len(res.policies)}")
    actions = model.action_list()
    for t, pol in enumerate(res.policies):
        if not isinstance(pol, AlphaVectorPolicy):
            _fail("policies", model, f"policies[{t}] is a {type(pol).__name__}, not an AlphaVectorPolicy")
        V = np.asarray(pol.vectors, float)
        if V.ndim != 2 or V.shape[1] != model.n_states or V.shape[0] < 1:
            _fail("policies", model, f"policies[{t}].vectors: expected shape (n >= 1, {model.n_states}), "
                                     f"found {V.shape}")
        if not np.all(np.isfinite(V)):
            _fail("policies", model, f"policies[{t}].vectors has non-finite entries")
        if len(pol.actions) != len(V):
            _fail("policies", model, f"policies[{t}]: {len(V)} vectors but {len(pol.actions)} actions")
        if t >= 1:
            bad = [a for a in pol.actions if a not in actions]
            if bad:
                _fail("policies", model, f"policies[{t}] has actions that are not actions of the model: {bad[:3]}")


def _solve(solver, model, h):
    """Solve ``model`` to horizon ``h``: a wrapped model (:func:`apverify.horizon.fixhorizon`) as
    given (re-wrapped at ``h`` for a factory's smaller horizons); a bare model as given to a solver
    with a horizon, wrapped at ``h`` (with the solver's terminal) for one whose ``horizon`` is None."""
    s = solver(h) if (callable(solver) and not hasattr(solver, "solve")) else solver
    if is_fixed(model):
        if model.horizon != h:
            model = fixhorizon(model.model, h, model.terminal)
    elif hasattr(s, "horizon") and s.horizon is None:
        model = fixhorizon(model, h, getattr(s, "terminal", None))
    return s, s.solve(model)


@dataclass(frozen=True)
class Check:
    """One named conformance check; calling it runs it (AssertionError on failure)."""

    name: str
    fn: Callable[[], None]
    group: int = 0          # which model of the run (checks of one model share its solve)

    def __call__(self) -> None:
        self.fn()

    def __repr__(self) -> str:
        return self.name


def _label(model) -> str:
    return getattr(model, "name", None) or type(model).__name__


class _Run:
    """The solver's results on one model, solved once and shared by that model's checks."""

    def __init__(self, solver, tree_cls, model, horizons, seed):
        self.solver, self.tree_cls, self.model = solver, tree_cls, model
        if is_fixed(model):     # a wrapped model is checked at its own horizon and the smaller ones asked
            horizons = sorted({t for t in horizons if t <= model.horizon} | {model.horizon})
        self.horizons, self.seed = tuple(horizons), seed
        self._results = self._ref = self._again = None

    def results(self) -> dict:
        if self._results is None:
            hmax = max(self.horizons)
            per_h = not hasattr(self.solver, "solve")
            out = {}
            for h in (self.horizons if per_h else (hmax,)):
                _, res = _solve(_seeded(self.solver, self.seed), self.model, h)
                if not isinstance(res, SolveResult):
                    _fail("result-type", self.model, f"solve returned {type(res).__name__}, expected SolveResult")
                if res.horizon < h:
                    _fail("horizon", self.model, f"the solver planned for horizon {res.horizon}, the check needs {h}")
                _check_policies(res, self.model, res.horizon)
                out[h] = res
            self._results = out if per_h else {t: out[hmax] for t in self.horizons}
        return self._results

    def reference(self):
        if self._ref is None:
            first = self.results()[max(self.horizons)]
            model, _, terminal = split(self.model)
            if terminal is None:
                terminal = first.params.get("terminal") or getattr(self.solver, "terminal", None)
            self._ref = self.tree_cls(horizon=max(self.horizons), terminal=terminal, q_tables=False).solve(model)
        return self._ref


def solver_checks(solver, models=None, horizons=(1, 2, 3), atol: float = 1e-9, *, exact: bool = True,
                  seed: int = 0, report: dict | None = None) -> Iterator[Check]:
    """The conformance checks of ``solver`` (see :func:`check_solver`), one :class:`Check` per
    (check, model): ``result[m]`` (type, horizon, policies), ``value[m]`` (finite, against the
    tree) and ``determinism[m]``. ``report`` (optional) receives the compared values."""
    from apverify.registry import get

    tree_cls = get("solver", "tree")
    for i, model in enumerate(default_models() if models is None else list(models)):
        run = _Run(solver, tree_cls, model, horizons, seed)
        label = _label(model)
        yield Check(f"result[{label}]", run.results, i)
        yield Check(f"value[{label}]", lambda run=run: _check_values(run, atol, exact, report), i)
        yield Check(f"determinism[{label}]", lambda run=run: _check_determinism(run), i)


def check_solver(solver, models=None, horizons=(1, 2, 3), atol: float = 1e-9, *, exact: bool = True,
                 seed: int = 0, raise_on_failure: bool = True) -> dict:
    """Run the conformance checks (module docstring) on ``solver``.

    Parameters
    ----------
    solver : object with ``solve(model) -> SolveResult``, or a callable ``horizon -> solver``
        A solver instance is solved once per model and must plan for at least ``max(horizons)``
        steps (V_t for smaller t is read from the same result); a factory is called per horizon.
        An instance whose ``horizon`` is None takes it from the model: it is given
        ``fixhorizon(model, max(horizons), solver.terminal)`` (:mod:`apverify.horizon`).
    models : list, optional
        Models to check (:func:`default_models` by default). A model wrapped by
        :func:`apverify.horizon.fixhorizon` is solved as given (its horizon and V_0; the tree's
        reference with the same), at its horizon and at the smaller ones of ``horizons``.
    horizons : tuple of int
    atol : float
        Absolute tolerance on values (1e-9: rounding of a few hundred float operations).
    exact : bool
        The solver claims V_t = V*_t (True) or only V_t ≤ V*_t (False).
    seed : int
        Set on the solver (``solver.seed``) when it has that attribute, for both runs of the
        determinism check.
    raise_on_failure : bool
        Raise AssertionError on the first failure (default) or record failures in the report.

    Returns
    -------
    dict
        ``{"passed": bool, "failures": [...], "models": [{"model", "t", "value", "reference",
        "diff"}, ...]}``.
    """
    report = {"passed": True, "failures": [], "models": []}
    failed: set = set()
    for check in solver_checks(solver, models, horizons, atol, exact=exact, seed=seed, report=report):
        if check.group in failed:           # a model that failed one check is reported once
            continue
        try:
            check()
        except AssertionError as exc:
            if raise_on_failure:
                raise
            report["passed"] = False
            report["failures"].append(str(exc))
            failed.add(check.group)
    return report


def _seeded(solver, seed):
    if hasattr(solver, "solve") and hasattr(solver, "seed"):
        s = copy.copy(solver)
        s.seed = seed
        return s
    return solver


def _check_values(run: _Run, atol, exact, report) -> None:
    model, b0 = run.model, run.model.initial_belief
    results, ref = run.results(), run.reference()
    for t in run.horizons:
        try:
            v = _num(results[t].value(b0, t))
        except Exception as exc:  # noqa: BLE001 - reported as a conformance failure
            _fail("value", model, f"result.value(b0, {t}) raised {type(exc).__name__}: {exc}")
        if not math.isfinite(v):
            _fail("finite", model, f"V_{t}(b0) = {v}")
        r = _num(ref.value(b0, t))
        diff = v - r
        if report is not None:
            report["models"].append({"model": model.name, "t": t, "value": v, "reference": r, "diff": diff})
        if exact and abs(diff) > atol:
            _fail("value", model, f"V_{t}(b0) = {v!r} but the tree's V*_{t}(b0) = {r!r} "
                                  f"(difference {diff:.3e} > atol {atol:g})")
        if not exact and diff > atol:
            _fail("upper-bound", model, f"V_{t}(b0) = {v!r} exceeds the tree's V*_{t}(b0) = {r!r} by "
                                        f"{diff:.3e} > atol {atol:g}; an approximate solver must stay below V*")


def _check_determinism(run: _Run) -> None:
    """A second run with the same seed gives the same values and vectors."""
    model, b0, seed = run.model, run.model.initial_belief, run.seed
    hmax = max(run.horizons)
    first = run.results()[hmax]
    _, again = _solve(_seeded(run.solver, seed), model, hmax)
    for t in run.horizons:
        if t > again.horizon:
            continue
        v1, v2 = _num(first.value(b0, t)), _num(again.value(b0, t))
        if v1 != v2:
            _fail("determinism", model, f"two runs with seed {seed} give V_{t}(b0) = {v1!r} and {v2!r}")
    if first.policies and again.policies:
        for t, (p1, p2) in enumerate(zip(first.policies, again.policies)):
            if np.asarray(p1.vectors).shape != np.asarray(p2.vectors).shape or not np.array_equal(
                    np.asarray(p1.vectors, float), np.asarray(p2.vectors, float)):
                _fail("determinism", model, f"two runs with seed {seed} give different vectors at t = {t}")


# -- models -------------------------------------------------------------------------------------------

def _fail_model(check: str, model, msg: str):
    raise AssertionError(f"check_model[{check}] on {_label(model)}: {msg}")


def _model_protocol(model) -> None:
    for attr in ("n_states", "discount", "initial_belief"):
        if not hasattr(model, attr):
            _fail_model("protocol", model, f"has no {attr!r}")
    for meth in ("action_list", "transition", "observation"):
        if not callable(getattr(model, meth, None)):
            _fail_model("protocol", model, f"has no method {meth}()")
    acts = model.action_list()
    if not acts:
        _fail_model("protocol", model, "action_list() is empty")


def _model_stochastic(model, atol) -> None:
    S = model.n_states
    for a in model.action_list():
        for name, M, cols in (("transition", model.transition(a), S), ("observation", model.observation(a), None)):
            M = np.asarray(M, dtype=float)
            if M.ndim != 2 or M.shape[0] != S or (cols is not None and M.shape[1] != cols) or M.shape[1] < 1:
                _fail_model("stochastic", model, f"{name}({a!r}) has shape {M.shape}, expected ({S}, "
                                                 f"{cols if cols is not None else 'Z >= 1'})")
            if np.any(M < 0) or np.any(np.abs(M.sum(axis=1) - 1) > atol):
                _fail_model("stochastic", model, f"{name}({a!r}): rows must be distributions "
                                                 f"(sums {np.round(M.sum(axis=1), 6).tolist()})")
    b = np.asarray(model.initial_belief, dtype=float)
    if b.shape != (S,) or np.any(b < 0) or abs(b.sum() - 1) > atol:
        _fail_model("stochastic", model, f"initial_belief must be a distribution over {S} states, found {b.tolist()}")
    g = float(model.discount)
    if not 0 < g <= 1:
        _fail_model("discount", model, f"discount must lie in (0, 1], found {g}")


def _model_reward(model) -> None:
    rho = getattr(model, "belief_reward", None)
    if rho is None or callable(rho) and not hasattr(rho, "value"):
        return
    B = np.vstack([np.asarray(model.initial_belief, float), np.full(model.n_states, 1 / model.n_states)])
    v = np.asarray(rho.value(B), dtype=float)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        _fail_model("belief-reward", model, f"belief_reward.value(B[2, S]) must be 2 finite numbers, found {v!r}")
    if getattr(rho, "is_pwlc", False):
        V = np.asarray(rho.vectors, dtype=float)
        if V.ndim != 2 or V.shape[1] != model.n_states:
            _fail_model("belief-reward", model, f"PWLC vectors have shape {V.shape}, expected (m, {model.n_states})")


def _model_tree(model, horizon) -> None:
    from apverify.registry import get

    try:
        res = get("solver", "tree")(horizon=horizon, q_tables=False).solve(model)
        vals = [float(res.value(model.initial_belief, t)) for t in range(horizon + 1)]
    except ValueError as exc:
        _fail_model("tree", model, f"the exact tree cannot value it: {exc}")
    if not all(math.isfinite(v) for v in vals):
        _fail_model("tree", model, f"the exact tree gives non-finite values {vals}")


def model_checks(model, *, atol: float = 1e-6, horizon: int = 1) -> Iterator[Check]:
    """The conformance checks of a model (module docstring), one :class:`Check` each:
    ``protocol``, ``stochastic``, ``belief-reward`` and ``tree`` (the exact tree values it to
    ``horizon``), named ``"<check>[<model>]"``."""
    label = _label(model)
    yield Check(f"protocol[{label}]", lambda: _model_protocol(model))
    yield Check(f"stochastic[{label}]", lambda: _model_stochastic(model, atol))
    yield Check(f"belief-reward[{label}]", lambda: _model_reward(model))
    yield Check(f"tree[{label}]", lambda: _model_tree(model, horizon))


def check_model(model, *, atol: float = 1e-6, horizon: int = 1) -> dict:
    """Run every :func:`model_checks` check; raises the first failure, else returns
    ``{"passed": True, "checks": [names]}``."""
    names = []
    for check in model_checks(model, atol=atol, horizon=horizon):
        check()
        names.append(check.name)
    return {"passed": True, "checks": names}


def parametrize_with_checks(objects, **kwargs):
    """A ``pytest.mark.parametrize("check", ...)`` over the named checks of every solver (an object
    with ``solve``) and model in ``objects``: one test per check (scikit-learn's idiom).
    ``kwargs`` go to :func:`solver_checks` (``models``, ``horizons``, ``atol``, ``exact``, ``seed``)."""
    import pytest

    checks = []
    for i, obj in enumerate(objects):
        if hasattr(obj, "solve"):
            name = getattr(obj, "name", None) or type(obj).__name__
            checks += [Check(f"{name}:{c.name}", c.fn, c.group) for c in solver_checks(obj, **kwargs)]
        else:
            checks += list(model_checks(obj))
    return pytest.mark.parametrize("check", checks, ids=[c.name for c in checks])
