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

The tree uses the terminal convention the solver reports in ``result.params["terminal"]``
(else the solver's ``terminal`` attribute, else the model's default).

A failure raises :class:`AssertionError` whose message names the check, the model, the horizon
and the numbers; success returns a report dict.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from apverify.model import POMDP, ActivePerceptionPOMDP
from apverify.results import AlphaVectorPolicy, SolveResult
from apverify.rewards import PWLCReward

__all__ = ["check_solver", "default_models", "tiger", "tangent_reward", "mobile_line"]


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
    s = solver(h) if (callable(solver) and not hasattr(solver, "solve")) else solver
    return s, s.solve(model)


def check_solver(solver, models=None, horizons=(1, 2, 3), atol: float = 1e-9, *, exact: bool = True,
                 seed: int = 0, raise_on_failure: bool = True) -> dict:
    """Run the conformance checks (module docstring) on ``solver``.

    Parameters
    ----------
    solver : object with ``solve(model) -> SolveResult``, or a callable ``horizon -> solver``
        A solver instance is solved once per model and must plan for at least ``max(horizons)``
        steps (V_t for smaller t is read from the same result); a factory is called per horizon.
    models : list, optional
        Models to check (:func:`default_models` by default).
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
    from apverify.registry import get

    tree_cls = get("solver", "tree")
    models = default_models() if models is None else list(models)
    report = {"passed": True, "failures": [], "models": []}
    for model in models:
        try:
            _check_one(solver, tree_cls, model, tuple(horizons), atol, exact, seed, report)
        except AssertionError as exc:
            if raise_on_failure:
                raise
            report["passed"] = False
            report["failures"].append(str(exc))
    return report


def _seeded(solver, seed):
    if hasattr(solver, "solve") and hasattr(solver, "seed"):
        s = copy.copy(solver)
        s.seed = seed
        return s
    return solver


def _check_one(solver, tree_cls, model, horizons, atol, exact, seed, report):
    hmax = max(horizons)
    per_h = not hasattr(solver, "solve")
    results = {}
    for h in (horizons if per_h else (hmax,)):
        s, res = _solve(_seeded(solver, seed), model, h)
        if not isinstance(res, SolveResult):
            _fail("result-type", model, f"solve returned {type(res).__name__}, expected SolveResult")
        if res.horizon < h:
            _fail("horizon", model, f"the solver planned for horizon {res.horizon}, the check needs {h}")
        _check_policies(res, model, res.horizon)
        results[h] = res
    first = results[hmax]
    terminal = first.params.get("terminal") or getattr(solver, "terminal", None)
    ref = tree_cls(horizon=hmax, terminal=terminal, q_tables=False).solve(model)
    b0 = model.initial_belief
    for t in horizons:
        res = results[t] if per_h else first
        try:
            v = _num(res.value(b0, t))
        except Exception as exc:  # noqa: BLE001 - reported as a conformance failure
            _fail("value", model, f"result.value(b0, {t}) raised {type(exc).__name__}: {exc}")
        if not math.isfinite(v):
            _fail("finite", model, f"V_{t}(b0) = {v}")
        r = _num(ref.value(b0, t))
        diff = v - r
        report["models"].append({"model": model.name, "t": t, "value": v, "reference": r, "diff": diff})
        if exact and abs(diff) > atol:
            _fail("value", model, f"V_{t}(b0) = {v!r} but the tree's V*_{t}(b0) = {r!r} "
                                  f"(difference {diff:.3e} > atol {atol:g})")
        if not exact and diff > atol:
            _fail("upper-bound", model, f"V_{t}(b0) = {v!r} exceeds the tree's V*_{t}(b0) = {r!r} by "
                                        f"{diff:.3e} > atol {atol:g}; an approximate solver must stay below V*")
    # determinism: a second run with the same seed
    _, again = _solve(_seeded(solver, seed), model, hmax)
    for t in horizons:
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
