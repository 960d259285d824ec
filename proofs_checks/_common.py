r"""Machinery shared by the claim checks of Section 6 and its appendix.

* **Belief sets** (:func:`belief_set`): the model's initial belief plus ``n`` beliefs reached by
  random walks of at most ``depth`` decisions (:func:`apverify.beliefs.sample_reachable`), seeded.
* **Set-up of a check** (:func:`reject_options`, :func:`beliefs_and_policies`, :func:`assumed`):
  the steps every ``check`` starts with — refuse unknown options, draw the belief and policy sets,
  take the caller's ``assume`` as given.
* **Policy sets** (:func:`policy_set`): the optimal and greedy value functions the proofs use, and
  policies ``π`` for the "for all π" of Theorems 4-7: *open-loop* ones (a fixed action for each
  number of steps to go, whatever was observed) and *adaptive* ones (functions of the belief, hence
  of the observations: the myopic entropy policy and random linear classifiers of the belief).
* **Cases** (:func:`q_cases`): one Q function :math:`Q_t(b, \cdot)` over the sensor lattice per
  (horizon t, belief b, value function, movement), from the exhaustive tree solver
  (:func:`solvers.tree.q_table`). For a mobile-robot model the sensor lattice is taken with each
  movement fixed.
* **Shifts** (:func:`shift_amount`): a constant c added to ρ adds :math:`c\sum_{k=0}^{t}\gamma^k` to
  :math:`V_t` and to every :math:`Q_t` and changes no maximiser (greedy included), so every shift is
  evaluated on one tree computation (:func:`shift_weight`). ``"paper"`` is Theorem 6's
  :math:`\rho = -H + \log(1/|S|)`; ``"corrected"`` is the smallest shift making ρ ≥ 0 on the simplex
  (:math:`+\log|S|` for :math:`-H`).
* **Verdicts per case** (:func:`per_case_verdict`): a claim "hypotheses ⇒ conclusion" quantified
  over cases is violated by a case whose hypotheses hold and whose conclusion fails.
* **Witnesses** (:func:`case_witness`): belief, t, which Q (and the policy), the sets and numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import numpy as np

from apverify import setfun
from apverify.beliefs import as_rng, sample_reachable, update
from apverify.claims import Hypothesis
from apverify.errors import UsageError
from apverify.rewards import NegativeEntropy, PWLCReward
from solvers.tree import q_table, values as tree_values


__all__ = [
    "PolicySpec", "OpenLoopPolicy", "LinearBeliefPolicy", "MyopicPolicy", "policy_set", "family_option",
    "belief_set", "belief_rows", "reject_options", "beliefs_and_policies", "assumed",
    "Case", "q_rows", "q_cases", "sensor_lattices", "shift_weight", "reward_floor", "shift_amount",
    "SHIFTS", "lattice_check", "lattice_status", "conclusion_of", "Record", "per_case_verdict", "case_witness", "policy_values",
    "midpoint_convexity", "jensen_chord", "element_names", "fl", "parse_choice", "FAMILIES", "PROOF_FAMILIES",
    "rho_convex", "convexity_for_all_policies", "proof_class_convexity", "paper_shift_hypothesis",
    "switching_policy_monotonicity", "refute_by_construction", "lemma4_structure", "decide_by_structure",
]

#: Value functions / policy classes a check can measure.
FAMILIES = ("optimal", "greedy", "open-loop", "adaptive")
#: The value functions the appendix proofs actually use (V* and V^G).
PROOF_FAMILIES = ("optimal", "greedy")
SHIFTS = ("none", "paper", "corrected")


def fl(x, digits: int = 12):
    """A JSON-friendly float (rounded), or the input unchanged when it is not a number."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return x
    return round(v, digits) if math.isfinite(v) else v


def parse_choice(name: str, value, allowed: Sequence[str]):
    """Validate a string option against ``allowed`` (a number passes through for shifts)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if value not in allowed:
        raise UsageError(f"option {name}: expected one of {', '.join(allowed)} or a number, found {value!r}")
    return value


# --------------------------------------------------------------------------- policies

@dataclass(frozen=True)
class PolicySpec:
    """A value function to measure: ``kind`` is the tree solver's ("optimal", "greedy", "policy")."""

    name: str
    kind: str
    family: str
    description: str
    fn: Callable | None = None

    @property
    def q_label(self) -> str:
        return {"optimal": "Q*", "greedy": "QG"}.get(self.kind, f"Qpi[{self.name}]")

    @property
    def v_label(self) -> str:
        return {"optimal": "V*", "greedy": "VG"}.get(self.kind, f"Vpi[{self.name}]")


class OpenLoopPolicy:
    """π(b, k) = ``sequence[k]``: the action with k steps to go, whatever the belief (non-adaptive)."""

    def __init__(self, sequence: dict):
        self.sequence = dict(sequence)

    def __call__(self, belief, steps_to_go):
        return self.sequence[int(steps_to_go)]

    def batch(self, B, steps_to_go) -> list:
        """The actions at each belief of ``B`` (the same one)."""
        return [self.sequence[int(steps_to_go)]] * len(B)


class LinearBeliefPolicy:
    r"""An adaptive policy: :math:`\pi(b, k) = \text{actions}[\arg\max_j (W_k b)_j]` with random
    :math:`W_k` — a deterministic function of the belief, so of the observations received."""

    def __init__(self, actions, weights):
        self.actions = list(actions)
        self.weights = np.asarray(weights, float)

    def __call__(self, belief, steps_to_go):
        return self.batch(np.asarray(belief, float)[None], steps_to_go)[0]

    def batch(self, B, steps_to_go) -> list:
        """The actions at each belief of ``B``. Scores are summed row by row in one fixed order (not by a
        BLAS product, whose rounding depends on the batch), so a belief gets the same action alone or in
        any batch."""
        W = self.weights[int(steps_to_go) % len(self.weights)]
        B = np.asarray(B, float)
        out = []
        for i in range(0, len(B), 128):
            scores = (B[i:i + 128, None, :] * W[None, :, :]).sum(axis=2)
            out.extend(self.actions[int(j)] for j in np.argmax(scores, axis=1))
        return out


class MyopicPolicy:
    r"""The adaptive one-step policy :math:`\pi(b) = \arg\max_{\mathfrak a} \mathbb E_{\mathbf z}\,
    \rho(b^{\mathfrak a,\mathbf z})` (ties to the first action)."""

    def __init__(self, model):
        self.model = model
        self.actions = model.action_list()

    def __call__(self, belief, steps_to_go):
        return self.batch(np.asarray(belief, float)[None], steps_to_go)[0]

    def batch(self, B, steps_to_go, check=None) -> list:
        """The actions at each belief of ``B``: the scan of :meth:`__call__` (first action more than
        1e-12 above the best so far), vectorised over beliefs; ``check()`` is called between actions
        (a deadline)."""
        B = np.asarray(B, float)
        best = np.full(len(B), -np.inf)
        arg = np.zeros(len(B), dtype=np.intp)
        for j, a in enumerate(self.actions):
            post, probs = update(B, np.asarray(self.model.transition(a), float),
                                 np.asarray(self.model.observation(a), float))
            v = (probs * np.asarray(self.model.belief_reward.value(post), float)).sum(axis=1)
            better = v > best + 1e-12
            best = np.where(better, v, best)
            arg = np.where(better, j, arg)
            if check is not None and j % 64 == 63:
                check()
        return [self.actions[int(j)] for j in arg]


def family_option(policies) -> tuple[str, ...]:
    """The ``policies`` option: ``"all"``, ``"proof"`` (V*, V^G), families joined by ``+``, or a list."""
    if policies == "all":
        return FAMILIES
    if policies == "proof":
        return PROOF_FAMILIES
    if isinstance(policies, str):
        return tuple(p.strip() for p in policies.split("+"))
    # a list may mix family names and policies (a user's, given with ``-o policy=``)
    return tuple(x for p in policies for x in (family_option(p) if isinstance(p, str) else (p,)))


def policy_set(model, horizon: int, seed=0, *, families: Iterable[str] = FAMILIES, n_open_loop: int = 2,
               n_adaptive: int = 2) -> list[PolicySpec]:
    """The value functions a check measures: V*, V^G, open-loop and adaptive policies.

    Open-loop policies draw one feasible action per step to go; adaptive ones are the myopic
    policy and ``n_adaptive - 1`` random linear classifiers of the belief. Seeded by ``seed``.
    """
    user = [f for f in families if not isinstance(f, str)]
    families = tuple(f for f in families if isinstance(f, str))
    bad = [f for f in families if f not in FAMILIES]
    if bad:
        raise UsageError(f"option policies: unknown family {bad[0]!r}; known: {', '.join(FAMILIES)}")
    rng = as_rng(seed)
    acts = model.action_list()
    out = []
    if "optimal" in families:
        out.append(PolicySpec("optimal", "optimal", "optimal", "V*: exhaustive max in every backup"))
    if "greedy" in families:
        out.append(PolicySpec("greedy", "greedy", "greedy", "VG: greedy-argmax (Algorithm 1) in every backup"))
    if "open-loop" in families:
        for j in range(n_open_loop):
            seq = {k: acts[int(rng.integers(len(acts)))] for k in range(1, horizon + 1)}
            desc = "open-loop: " + ", ".join(f"{k} to go -> {model.action_name(seq[k])}"
                                             for k in sorted(seq, reverse=True))
            out.append(PolicySpec(f"open-loop-{j}", "policy", "open-loop", desc, OpenLoopPolicy(seq)))
    if "adaptive" in families and n_adaptive > 0:
        out.append(PolicySpec("myopic", "policy", "adaptive",
                              "adaptive: myopic, argmax_a E_z rho(b^{a,z})", MyopicPolicy(model)))
        for j in range(n_adaptive - 1):
            s = int(rng.integers(2**31))
            W = np.random.default_rng(s).normal(size=(horizon + 1, len(acts), model.n_states))
            out.append(PolicySpec(f"adaptive-{j}", "policy", "adaptive",
                                  f"adaptive: argmax_j (W_k b)_j over the actions, W_k ~ N(0,1) with seed {s}",
                                  LinearBeliefPolicy(acts, W)))
    for j, pol in enumerate(user):
        out.append(PolicySpec(f"user-{j}", "policy", "user", f"user policy: {getattr(pol, 'description', pol)}", pol))
    return out


# --------------------------------------------------------------------------- beliefs

#: Walks drawn at most per requested belief (a model with few reachable beliefs stops early).
BELIEF_WALKS_PER_BELIEF = 8


def belief_stream_seed(seed) -> int:
    """The integer that names a belief stream: ``seed`` itself, or one draw from a ``Generator``."""
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(2**63))
    if seed is None:
        return int(np.random.SeedSequence().entropy % 2**63)
    return int(seed)


def belief_set(model, n: int, depth: int, seed=0) -> np.ndarray:
    """The initial belief, then up to ``n`` distinct beliefs reachable in ≤ ``depth`` decisions.

    **Nested** (issue 26): the beliefs are the first distinct ones of one fixed stream per ``seed`` —
    element j is the end of one random walk (:func:`apverify.beliefs.sample_reachable`) seeded by
    ``(seed, j)`` alone — so the first m + 1 rows of ``belief_set(model, n, depth, seed)`` are
    ``belief_set(model, m, depth, seed)`` for every m ≤ n: asking for more beliefs never removes one.
    At most :data:`BELIEF_WALKS_PER_BELIEF` · n walks are drawn (fewer distinct beliefs may exist).
    """
    b0 = np.asarray(model.initial_belief, float)
    out, seen = [b0], {tuple(np.round(b0, 12))}
    n, depth = max(int(n), 0), max(int(depth), 0)
    base = belief_stream_seed(seed) if n > 0 else 0
    for j in range(BELIEF_WALKS_PER_BELIEF * n):
        if len(out) > n:
            break
        b = sample_reachable(model, 1, depth, seed=np.random.default_rng(np.random.SeedSequence([base, j])))[0]
        key = tuple(np.round(b, 12))
        if key not in seen:
            seen.add(key)
            out.append(b)
    return np.array(out)


def belief_rows(B, digits: int = 12) -> list[list[float]]:
    """The beliefs of a check as JSON rows (``b0`` first), so that a result names every belief it used."""
    return [[fl(x, digits) for x in b] for b in np.asarray(B, float)]


# --------------------------------------------------------------------------- set-up of a check

def reject_options(options: dict) -> None:
    """Raise the TypeError of an unexpected keyword for the first of a check's leftover ``**options``."""
    if options:
        raise TypeError(f"check() got an unexpected keyword argument {next(iter(options))!r}")


def beliefs_and_policies(model, horizon: int, seed, *, beliefs: int, policies, n_open_loop: int,
                         n_adaptive: int, policy_model=None) -> tuple[np.ndarray, list[PolicySpec]]:
    """``(B, specs)`` of a check: the :func:`belief_set` of ``model`` (``beliefs`` reachable in at
    most ``horizon`` decisions) and the :func:`policy_set` of the families named by ``policies``
    (:func:`family_option`) on ``policy_model`` (default ``model``), both seeded by ``seed``, the
    beliefs drawn first."""
    B = belief_set(model, beliefs, horizon, seed)
    specs = policy_set(model if policy_model is None else policy_model, horizon, seed,
                       families=family_option(policies), n_open_loop=n_open_loop, n_adaptive=n_adaptive)
    return B, specs


def assumed(hypotheses: Iterable[Hypothesis], assume: Iterable[str]) -> list[Hypothesis]:
    """``hypotheses`` with those named in ``assume`` taken as holding, method ``assumed``; the tool's
    own measurement is kept in the reason and in the scope (``measured``: its status, ``measured_reason``,
    ``measured_method``), so that a result shows it next to the assumption
    (:func:`apverify.claims.assumption_text`)."""
    assume = set(assume)
    return [Hypothesis(h.name, True, f"assumed by the caller (measured: {h.reason})", "assumed",
                       dict(h.scope, measured=h.status, measured_method=h.method, measured_reason=h.reason))
            if h.name in assume else h for h in hypotheses]


# --------------------------------------------------------------------------- Q tables as cases

@dataclass
class Case:
    """One set function :math:`\\mathfrak a \\mapsto Q_t(b, \\mathfrak a)` over the sensor lattice."""

    t: int
    index: int
    belief: np.ndarray
    policy: PolicySpec
    values: np.ndarray
    movement: int | None = None
    extra: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        mv = "" if self.movement is None else f", movement {self.movement}"
        return f"{self.policy.q_label}_{self.t}(b{self.index}{mv})"


def element_names(model, full: bool = False) -> list[str]:
    """Names of the lattice elements: the sensors (and, with ``full``, the movements)."""
    names = list(getattr(model, "sensor_names", None) or [str(i) for i in range(model.n_sensors)])
    if full and getattr(model, "has_movements", False):
        names += [f"move:{m}" for m in model.movement_names]
    return names


def q_rows(model, beliefs, t: int, spec: PolicySpec, *, terminal=None, inject=None, name: str = "Q"):
    """Q_t(b, ·) over every subset at each belief (float array (n, 2^n_elements); NaN = undefined)."""
    tab = q_table(model, beliefs, t, spec.kind, policy=spec.fn, terminal=terminal)
    vals = np.asarray(tab.values, dtype=float)
    if inject is not None:
        vals = np.asarray(inject(name, t, spec.name, vals), dtype=float)
    return vals, np.asarray(tab.feasible, bool)


def sensor_lattices(model, row):
    """``(movement, values over the 2^N sensor subsets)``: the row itself for a sensor model, one
    restriction per movement (sensor set ∪ {movement}) for a mobile-robot model."""
    if not getattr(model, "has_movements", False):
        yield None, row
        return
    N = model.n_sensors
    masks = np.arange(1 << N)
    for m in range(model.n_movements):
        yield m, row[masks | (1 << (N + m))]


def q_cases(model, beliefs, horizon: int, policies: Sequence[PolicySpec], *, terminal=None, inject=None,
            name: str = "Q", t_values=None) -> list[Case]:
    """Every case (t = 1..horizon, belief, policy, movement) of Q_t on the sensor lattice."""
    cases = []
    for t in (range(1, horizon + 1) if t_values is None else t_values):
        for spec in policies:
            rows, _ = q_rows(model, beliefs, t, spec, terminal=terminal, inject=inject, name=name)
            for i, row in enumerate(rows):
                for m, vals in sensor_lattices(model, row):
                    cases.append(Case(t, i, np.asarray(beliefs[i], float), spec, vals, m))
    return cases


def policy_values(model, beliefs, t: int, spec: PolicySpec, *, terminal=None) -> np.ndarray:
    """V_t at each belief for the value function of ``spec``."""
    return np.asarray(tree_values(model, beliefs, t, spec.kind, policy=spec.fn, terminal=terminal), float)


# --------------------------------------------------------------------------- shifts

def shift_weight(model, t: int, terminal=None) -> float:
    r""":math:`\sum_k \gamma^k` over the rewards of :math:`V_t`: t + 1 of them with V_0 = ρ
    (``DESIGN.md`` §2), t with V_0 = 0. A shift c of ρ adds c times this to V_t and to Q_t."""
    g = float(model.discount)
    n = t if terminal == "zero" else t + 1
    return float(sum(g ** k for k in range(n)))


def reward_floor(reward, n_states: int) -> float:
    r""":math:`\min_{b \in \Delta(S)} \rho(b)`: :math:`\text{offset} - \log|S|` for :math:`-H`,
    a linear program for a PWLC ρ, ``offset - log F`` for the negative entropy of F features."""
    from scipy.optimize import linprog

    if isinstance(reward, NegativeEntropy):
        return reward.offset - math.log(n_states)
    if isinstance(reward, PWLCReward):
        V = np.asarray(reward.vectors, float)
        m, S = V.shape
        # min τ  s.t.  V b − τ ≤ 0,  Σ b = 1,  b ≥ 0
        c = np.r_[np.zeros(S), 1.0]
        A = np.hstack([V, -np.ones((m, 1))])
        res = linprog(c, A_ub=A, b_ub=np.zeros(m), A_eq=np.r_[np.ones(S), 0.0][None], b_eq=[1.0],
                      bounds=[(0, None)] * S + [(None, None)], method="highs")
        if not res.success:  # pragma: no cover - a bounded feasible LP
            raise RuntimeError(f"reward floor LP failed: {res.message}")
        return float(res.fun)
    if hasattr(reward, "n_features") and hasattr(reward, "offset"):
        return float(reward.offset) - math.log(reward.n_features)
    raise UsageError(f"shift: cannot compute the minimum of {type(reward).__name__} on the simplex")


def shift_amount(model, mode) -> float:
    """The constant added to the model's ρ by shift ``mode`` (module docstring)."""
    mode = parse_choice("shift", mode, SHIFTS)
    if isinstance(mode, float):
        return mode
    if mode == "none":
        return 0.0
    S = model.n_states
    rho = model.belief_reward
    if mode == "paper":
        base = rho.offset if isinstance(rho, NegativeEntropy) else 0.0
        return math.log(1.0 / S) - base
    return -reward_floor(rho, S)


def paper_shift_hypothesis(model, shift_added: float, user_shift=None) -> Hypothesis:
    r"""Theorem 6's hypothesis :math:`\rho(b) = -H_b(s) + \log(1/|S|)`, decided on the reward the check
    measures: the model's ρ plus ``shift_added``. It holds (exact: −H is structural, the offset
    compared within the rounding of one log and one addition) iff ρ is the negative entropy and its
    offset plus the shift is :math:`\log(1/|S|)`; any other shift (``"none"``, ``"corrected"``, a
    number) makes the row vacuous as a claim of the paper, its conclusion still measured. The scope
    names the paper's shift, the corrected one and the user's."""
    S = model.n_states
    rho = model.belief_reward
    paper = math.log(1.0 / S)
    scope = {"beliefs": "every belief", "paper_shift": fl(paper), "corrected_shift": fl(math.log(S)),
             "user_shift": user_shift if isinstance(user_shift, str) else fl(shift_added)}
    name = "rho = -H + log(1/|S|)"
    if not isinstance(rho, NegativeEntropy):
        return Hypothesis(name, "fails", f"belief reward is {rho!r}, not the negative entropy", "exact", scope)
    offset = float(rho.offset) + float(shift_added)
    scope["offset_measured"] = fl(offset)
    ok = abs(offset - paper) <= 4 * setfun.UNIT_ROUNDOFF * max(1.0, abs(paper), abs(float(rho.offset)))
    if ok:
        return Hypothesis(name, "holds", f"rho = -H with offset {offset:.6g} = log(1/{S}) after the check's shift "
                          f"{float(shift_added):.6g}", "exact", scope)
    return Hypothesis(name, "fails", f"rho = -H + {offset:.6g} (the model's offset {float(rho.offset):.6g} plus the "
                      f"shift {user_shift!r} = {float(shift_added):.6g}), not the paper's -H + log(1/{S}) = -H + "
                      f"{paper:.6g}: the row measures another statement (a diagnostic), not Theorem 6", "exact", scope)


# --------------------------------------------------------------------------- lattice checks

def lattice_check(values, prop: str, *, shift: float = 0.0, tol=None, max_size=None, claimed=0, family=None):
    """A :mod:`apverify.setfun` check of ``values + shift`` over the lattice (NaN sets excluded);
    ``family`` (bool array over masks) restricts the sets that may appear in an inequality."""
    vals = np.asarray(values, float)
    defined = ~np.isnan(vals)
    if family is not None:
        defined &= np.asarray(family, bool)
    f = setfun.SetFunction(np.where(defined, vals + shift, 0.0))
    feas = None if defined.all() else defined
    if prop == "submodular":
        return setfun.check_submodular(f, tol=tol, feasible=feas, max_size=max_size)
    if prop == "monotone":
        return setfun.check_monotone(f, tol=tol, feasible=feas, max_size=max_size)
    if prop == "epsilon":
        return setfun.epsilon_submodularity(f, claimed=claimed, tol=tol, feasible=feas, max_size=max_size)
    raise ValueError(f"lattice_check.prop: unknown {prop!r}")


def lattice_status(result) -> str:
    """A :func:`lattice_check` result as a hypothesis status: ``holds``, ``fails`` or ``undecided``
    (a float failure within the band around the tolerance, :mod:`apverify.setfun`); a check with no
    inequality to test holds vacuously."""
    return setfun.STATUS_OF[result.verdict]


def conclusion_of(status: str):
    """A three-valued status as a conclusion: ``True``, ``False`` or ``None`` (undecided)."""
    return {"holds": True, "fails": False, "undecided": None}[status]


def held_word(held) -> str:
    """A three-valued bound decision (``True``/``False``/``None``) as the word the reasons print."""
    return {True: "held", False: "FAILED", None: "undecided (within the tolerance band)"}[held]


# --------------------------------------------------------------------------- verdicts

@dataclass
class Record:
    """One case of a claim quantified over cases: hypotheses, conclusion, slack, witness."""

    hypotheses: dict
    conclusion: bool
    margin: float
    witness: dict
    group: str = ""


def _status(v) -> str:
    if isinstance(v, str):
        return v
    return "holds" if v else "fails"


def per_case_verdict(records: Sequence[Record], names: Sequence[str], *, assume: Iterable[str] = (),
                     reasons: dict | None = None, methods: dict | None = None, scope: dict | None = None):
    """Hypotheses, conclusion and witness of "for every case: hypotheses ⇒ conclusion".

    A record's hypotheses are ``True``/``False`` or ``"holds"``/``"fails"``/``"undecided"``, each
    decided by ``methods[name]`` (default ``"exact"``: exhaustive on the case); its conclusion is
    ``True``, ``False`` or ``None`` (undecided: a float comparison within the band of
    :mod:`apverify.setfun`). Names in ``assume`` are taken as given. Each case is

    * a **counterexample** — every hypothesis holds and the conclusion is ``False``;
    * **open** — no hypothesis fails, it is not a counterexample, and the conclusion is not ``True``
      (a hypothesis undecided with a false or undecided conclusion, or every hypothesis holding
      with an undecided conclusion);
    * **satisfied** otherwise (a hypothesis fails, or the conclusion is ``True``).

    One counterexample makes the claim ``violated`` (every hypothesis reported ``holds``, the
    conclusion ``False``), whatever the open cases. Else an open case makes it ``inconclusive``
    (the hypotheses undecided on an open case reported ``undecided``, the conclusion ``False`` if an
    open case's is, else ``None``). Else the implication holds on every case: ``holds`` when some
    case has every hypothesis decided true (the conclusion is judged on those cases, which the
    reason counts), and otherwise each hypothesis is reported as measured (failed somewhere →
    ``fails``, so ``vacuous``; else undecided somewhere → ``undecided``).

    The witness is the counterexample (or, when there is none, the open case with a false
    conclusion) of smallest margin, the first in the order of ``records`` among equal margins.

    Returns ``(hypotheses, conclusion, witness, figures)``.
    """
    assume = set(assume)
    reasons = reasons or {}
    methods = methods or {}
    scope = dict(scope or {})
    n = len(records)
    if n == 0:
        return [Hypothesis("cases", False, "no case was measured")], None, None, {"n_cases": 0}

    def st(r, k):
        return "holds" if k in assume else _status(r.hypotheses.get(k, True))

    stats = [[st(r, k) for k in names] for r in records]
    ok = [all(x == "holds" for x in row) for row in stats]
    refuted = ["fails" in row for row in stats]
    judged = [r for r, o in zip(records, ok) if o]
    counter = [r for r, o in zip(records, ok) if o and r.conclusion is False]
    open_idx = [i for i, r in enumerate(records)
                if not refuted[i] and r.conclusion is not True and not (ok[i] and r.conclusion is False)]
    open_ = [records[i] for i in open_idx]
    counts = {k: sum(_status(r.hypotheses.get(k, True)) == "holds" for r in records) for k in names}
    hyps = []
    for j, k in enumerate(names):
        extra = f"; {reasons[k]}" if k in reasons else ""
        how = methods.get(k, "exact")
        sc = dict(scope, cases=f"{counts[k]}/{n}")
        if k in assume:
            col = [_status(r.hypotheses.get(k, True)) for r in records]
            measured = "fails" if "fails" in col else ("undecided" if "undecided" in col else "holds")
            hyps.append(Hypothesis(k, True, f"assumed by the caller (measured: holds on {counts[k]}/{n} cases){extra}",
                                   "assumed", dict(sc, measured=measured,
                                                   measured_reason=f"holds on {counts[k]}/{n} cases")))
            continue
        if counter:
            status = "holds"
            note = f"; decided true on each of the {len(counter)} counterexample cases"
        elif open_:
            status = "undecided" if any(stats[i][j] == "undecided" for i in open_idx) else "holds"
            note = "" if status == "holds" else f"; undecided on {sum(stats[i][j] == 'undecided' for i in open_idx)} " \
                "case(s) whose conclusion is not decided true"
        elif judged:
            status = "holds"
            note = "" if counts[k] == n else f"; the conclusion is judged on the {len(judged)} cases where every hypothesis holds"
        else:
            col = [row[j] for row in stats]
            status = "fails" if "fails" in col else ("undecided" if "undecided" in col else "holds")
            note = ""
        hyps.append(Hypothesis(k, status, f"holds on {counts[k]}/{n} cases{note}{extra}", how,
                               dict(sc, judged_cases=len(judged)) if status == "holds" else sc))
    if counter:
        conclusion = False
    elif open_:
        conclusion = False if any(r.conclusion is False for r in open_) else None
    else:
        pool = judged if judged else list(records)
        conclusion = all(r.conclusion is True for r in pool)
    failing = counter or [r for r in open_ if r.conclusion is False]
    if not failing and not counter and not open_ and not judged:
        failing = [r for r in records if r.conclusion is False]
    witness = min(failing, key=lambda r: r.margin).witness if failing else None
    figures = {"n_cases": n, "n_cases_hypotheses_hold": len(judged),
               "n_counterexample_cases": len(counter),
               "n_cases_undecided_and_conclusion_fails": sum(r.conclusion is False for r in open_),
               "n_cases_conclusion_undecided": sum(r.conclusion is None for r in records),
               "conclusion_on_all_cases": all(r.conclusion is True for r in records),
               "n_conclusion_failures_all_cases": sum(r.conclusion is False for r in records),
               "worst_margin_judged": fl(min(r.margin for r in judged)) if judged else None,
               "worst_margin_all_cases": fl(min(r.margin for r in records))}
    fails_outside = [r for r, o in zip(records, ok) if not o and r.conclusion is False]
    if fails_outside:
        figures["failure_where_hypotheses_fail"] = min(fails_outside, key=lambda r: r.margin).witness
    return hyps, conclusion, witness, figures


def case_witness(model, case: Case, lattice=None, **numbers) -> dict:
    """A JSON-ready witness: the belief, t, which Q (with the policy), the sets and the numbers."""
    names = element_names(model, full=False)
    w = {"t": case.t, "belief_index": case.index, "belief": [fl(x) for x in case.belief],
         "q": case.policy.q_label, "policy": case.policy.description}
    if case.movement is not None:
        w["movement"] = model.movement_names[case.movement]
    if lattice is not None:
        w["X"] = list(lattice.X)
        w["Y"] = list(lattice.Y)
        w["X_names"] = [names[i] for i in lattice.X]
        w["Y_names"] = [names[i] for i in lattice.Y]
        if lattice.e is not None:
            w["e"] = int(lattice.e)
            w["e_name"] = names[lattice.e]
        w["numbers"] = {k: fl(v) for k, v in lattice.numbers.items()}
    for k, v in numbers.items():
        w[k] = fl(v) if not isinstance(v, (list, tuple, dict, str)) else v
    return w


# --------------------------------------------------------------------------- convexity

def jensen_chord(model, belief, X, e: int, value_fn, movement: int | None = None, tol: float = 1e-9) -> dict:
    r"""The chord the proof of Lemma ``lem:mono`` uses: for each reading :math:`\mathbf z_X` of the
    sensors X, the posterior :math:`b^{X,\mathbf z_X}` is the average of the posteriors
    :math:`b^{X+e,(\mathbf z_X, z_e)}` weighted by :math:`\Pr(z_e \mid \mathbf z_X)`; convexity of
    V requires :math:`V(b^{X,\mathbf z_X}) \le \sum_{z_e} \Pr(z_e|\mathbf z_X)\, V(b^{X+e,\cdot})`.

    ``value_fn(B)`` evaluates V at beliefs ``B``. Returns ``holds`` and the largest gap (a positive
    gap refutes convexity of V exactly where a failure of monotonicity of Q at (b, X, X+e) needs it).
    """
    extra = () if movement is None else (model.n_sensors + movement,)
    aX, aN = tuple(sorted(X)) + extra, tuple(sorted(set(X) | {e})) + extra
    b = np.asarray(belief, float)[None]
    post_X, pX = update(b, np.asarray(model.transition(aX), float), np.asarray(model.observation_matrix(aX), float))
    post_N, pN = update(b, np.asarray(model.transition(aN), float), np.asarray(model.observation_matrix(aN), float))
    sensors_N = [i for i in aN if i < model.n_sensors]
    pos = sensors_N.index(e)
    labels_X = {lab: j for j, lab in enumerate(model.observation_labels(aX))}
    groups: dict = {}
    for j, lab in enumerate(model.observation_labels(aN)):
        groups.setdefault(labels_X[lab[:pos] + lab[pos + 1:]], []).append(j)
    pts, mix, wts, owner = [], [], [], []
    for jx, members in groups.items():
        if pX[0, jx] <= 0:
            continue
        w = pN[0, members] / pX[0, jx]
        keep = w > 0
        pts.append(post_N[0, members][keep])
        wts.append(w[keep])
        mix.append(post_X[0, jx])
        owner.append(len(pts) - 1)
    if not pts:
        return {"holds": True, "status": "holds", "max_gap": 0.0}
    allp = np.vstack(pts + [np.array(mix)])
    V = np.asarray(value_fn(allp), float)
    off, gaps = 0, []
    for k, P in enumerate(pts):
        gaps.append(float(V[len(allp) - len(mix) + k] - wts[k] @ V[off:off + len(P)]))
        off += len(P)
    k = int(np.argmax(gaps))
    status = setfun.decide_at_most(gaps[k], 0.0, float(np.max(np.abs(V))), tol=tol)
    return {"holds": status != "fails", "status": status, "max_gap": fl(gaps[k]), "points": int(len(pts[k])),
            "mixture": [fl(x) for x in mix[k]], "weights": [fl(x) for x in wts[k]],
            "V(mixture)": fl(V[len(allp) - len(mix) + k]), "chord": fl(V[len(allp) - len(mix) + k] - gaps[k])}


def midpoint_convexity(value_fn, pool, n_pairs: int, seed=0, tol: float = 1e-9) -> dict:
    r"""Sampled test of convexity: :math:`V(\lambda b_1 + (1-\lambda) b_2) \le \lambda V(b_1) +
    (1-\lambda) V(b_2)` on ``n_pairs`` random pairs of ``pool`` ∪ Dirichlet(1) beliefs.

    A failure refutes convexity; success only fails to refute it. Returns ``holds`` (not refuted),
    ``status`` (``fails`` when the largest gap exceeds the band above ``tol`` of
    :func:`apverify.setfun.decide_at_most`, ``undecided`` within it, ``holds`` below it — a sample
    never proves convexity, callers record at most ``undecided``), the largest gap (positive =
    non-convex) and the worst pair.
    """
    rng = as_rng(seed)
    pool = np.asarray(pool, float)
    S = pool.shape[1]
    P = np.vstack([pool, rng.dirichlet(np.ones(S), size=max(n_pairs, 1))])
    i = rng.integers(len(P), size=n_pairs)
    j = (i + 1 + rng.integers(len(P) - 1, size=n_pairs)) % len(P)  # j != i
    lam = rng.uniform(0.1, 0.9, size=n_pairs)
    B1, B2 = P[i], P[j]
    M = lam[:, None] * B1 + (1 - lam[:, None]) * B2
    V = np.asarray(value_fn(np.vstack([B1, B2, M])), float)
    v1, v2, vm = V[:n_pairs], V[n_pairs:2 * n_pairs], V[2 * n_pairs:]
    gap = vm - (lam * v1 + (1 - lam) * v2)
    k = int(np.argmax(gap))
    status = setfun.decide_at_most(gap[k], 0.0, float(np.max(np.abs(V))), tol=tol)
    return {"holds": status != "fails", "status": status, "max_gap": fl(gap[k]), "pairs": int(n_pairs),
            "worst": {"b1": [fl(x) for x in B1[k]], "b2": [fl(x) for x in B2[k]], "lambda": fl(lam[k]),
                      "V(b1)": fl(v1[k]), "V(b2)": fl(v2[k]), "V(mix)": fl(vm[k]),
                      "chord": fl(lam[k] * v1[k] + (1 - lam[k]) * v2[k])}}


# --------------------------------------------------------------------------- "for all pi" hypotheses

def rho_convex(model) -> tuple[str, str]:
    """``(status, reason)`` of "ρ convex on the simplex": exact for −H (plus a constant) and PWLC ρ."""
    rho = model.belief_reward
    if isinstance(rho, NegativeEntropy):
        return "holds", "rho = -H (+ constant) is convex"
    if isinstance(rho, PWLCReward):
        return "holds", "rho is PWLC (a max of linear functions), hence convex"
    return "undecided", f"convexity of {type(rho).__name__} is not decided here"


def convexity_for_all_policies(model, beliefs, horizon: int, *, terminal=None, tol: float = 1e-9) -> Hypothesis:
    r"""Decide "V^π_t convex over the belief space for all t, π" (Theorems 6 and 7) as stated.

    * One feasible sensor set: every policy is the one open-loop policy, and
      :math:`V_t(b) = \rho(b) + \gamma\sum_z \Pr(z|b) V_{t-1}(b^z)` is convex when :math:`V_{t-1}` is:
      each term is the perspective :math:`x \mapsto \mathbf 1^\top x\, V_{t-1}(x / \mathbf 1^\top x)` of a
      convex function at the unnormalised posterior :math:`x = (bT)\odot O_z`, linear in b. By
      induction from a convex ρ: **holds, exact** (structural), every belief and t.
    * Otherwise a policy is constructed whose value is not convex: at t steps to go it takes the
      best sensor set at the midpoint :math:`b_m` of two beliefs and the worst at both ends (then
      acts optimally), so :math:`V^\pi_t(b_m) = \max_a Q^*_t(b_m, a)` against the chord
      :math:`\tfrac12[\min_a Q^*_t(b_1, a) + \min_a Q^*_t(b_2, a)]`; for nearby beliefs the gap tends to
      :math:`\max_a Q^*_t - \min_a Q^*_t > 0`. The three values come from the exhaustive tree: **fails,
      exact** when the gap exceeds the band above ``tol`` (relative to the largest |Q|,
      :func:`apverify.setfun.decide_at_most`); a gap within the band is **undecided**. A policy is any map from beliefs to feasible
      sensor sets, as in the paper's "for all π"; the value functions its proofs use (V*, V^G) are
      reported separately.
    * If every feasible set ties at every belief tried: **undecided**.
    """
    status, why = rho_convex(model)
    steps = range(1, horizon + 1)
    if status != "holds":
        return Hypothesis("V^pi_t convex for all t, pi", "undecided", why, "exact", {"policies": "every policy"})
    acts = model.action_list()
    if len(acts) == 1:
        return Hypothesis("V^pi_t convex for all t, pi", "holds",
                          f"one feasible sensor set, so every policy is the same open-loop policy; its V_t is convex "
                          f"by induction ({why}; each E_z V_(t-1)(b^z) is a perspective of a convex function at a "
                          "linear image of b)", "exact",
                          {"policies": "every policy", "beliefs": "every belief", "t": f"0..{horizon}"})
    B = np.asarray(beliefs, float)
    S = B.shape[1]
    u = np.full(S, 1.0 / S)
    best, near = None, -np.inf
    for t in steps:
        for i, b in enumerate(B):
            for eps in (0.5, 0.1, 0.01):
                for target in (u, *np.eye(S)):
                    c = (1 - eps) * b + eps * target
                    if np.allclose(c, b):
                        continue
                    pts = np.vstack([b, c, (b + c) / 2])
                    tab = q_table(model, pts, t, "optimal", terminal=terminal)
                    vals = np.asarray(tab.values, float)
                    feas = np.asarray(tab.feasible, bool)
                    vals = np.where(feas, vals, np.nan)
                    hi = float(np.nanmax(vals[2]))
                    chord = 0.5 * (float(np.nanmin(vals[0])) + float(np.nanmin(vals[1])))
                    gap = hi - chord
                    st = setfun.decide_at_most(gap, 0.0, float(np.nanmax(np.abs(vals))), tol=tol)
                    if st == "undecided":
                        near = max(near, gap)
                    if st == "fails" and (best is None or gap > best[0]):
                        best = (gap, t, i, eps, pts, "the uniform belief" if target is u else
                                f"the vertex {model.states[int(np.argmax(target))]}")
                if best is not None:
                    break
            if best is not None:
                break
        if best is not None:
            break
    if best is not None:
        gap, t, i, eps, pts, d = best
        return Hypothesis(
            "V^pi_t convex for all t, pi", "fails",
            f"a policy that takes the best sensor set at b_m = (b{i} + c)/2 and the worst at b{i} and at c = "
            f"{1 - eps:g} b{i} + {eps:g} d, d {d} (then optimal) has V^pi_{t}(b_m) {gap:.4g} above its chord (values by the "
            "exhaustive tree)", "exact",
            {"policies": "a constructed belief policy", "beliefs": f"b{i} and c = {[fl(x, 6) for x in pts[1]]}",
             "t": str(t)})
    if near > -np.inf:
        return Hypothesis("V^pi_t convex for all t, pi", "undecided",
                          f"the switching policy's largest gap above its chord, {near:.3g}, lies within the band around "
                          f"the tolerance {tol:g} (apverify.setfun): rounding cannot be told from non-convexity",
                          "exact", {"policies": "every policy"})
    return Hypothesis("V^pi_t convex for all t, pi", "undecided",
                      "every feasible sensor set ties at every belief tried, so no switching policy shows non-convexity; "
                      "'for all pi' cannot be enumerated", "exact", {"policies": "every policy"})


def switching_policy_monotonicity(model, beliefs, horizon: int, *, terminal=None, tol: float = 1e-9):
    r"""Refute "Q^π_t(b, ·) monotone for all π" (Theorem 4's hypothesis) with a constructed policy, or ``None``.

    For t ≥ 2, a belief b and feasible sets X ⊂ X + e, the policy π takes, with t − 1 steps to go, the best
    sensor set at every posterior :math:`b^{X,\mathbf z}` and the worst at every posterior
    :math:`b^{X+e,\mathbf z'}` (then acts optimally); it is a map from beliefs to feasible sets — the paper's
    "for all π" — when the two sets of posteriors are disjoint. Then

    .. math:: Q^\pi_t(b, X) - Q^\pi_t(b, X + e) = \gamma\Big[\sum_{\mathbf z} \Pr(\mathbf z|b, X)
              \max_{\mathfrak a} Q^*_{t-1}(b^{X,\mathbf z}, \mathfrak a) - \sum_{\mathbf z'}
              \Pr(\mathbf z'|b, X+e) \min_{\mathfrak a} Q^*_{t-1}(b^{X+e,\mathbf z'}, \mathfrak a)\Big],

    and a positive difference (beyond the band of :func:`apverify.setfun.decide_at_most`) is a failure of
    monotonicity: **fails, exact** (values from the exhaustive tree). ``None`` when no pair refutes it
    (t = 1, where Q^π_1 does not depend on π, is never refuted this way), or for a mobile-robot model.
    """
    if getattr(model, "has_movements", False) or horizon < 2:
        return None
    acts = model.action_list()
    N = model.n_sensors
    B = np.asarray(beliefs, float)
    g = float(model.discount)
    best = None
    for t in range(2, horizon + 1):
        for i, b in enumerate(B):
            post = {}
            for a in acts:
                P, pr = update(b[None], np.asarray(model.transition(a), float), np.asarray(model.observation(a), float))
                keep = pr[0] > 0
                post[a] = (P[0][keep], pr[0][keep])
            pts = np.vstack([post[a][0] for a in acts])
            tab = q_table(model, pts, t - 1, "optimal", terminal=terminal)
            vals = np.where(np.asarray(tab.feasible, bool), np.asarray(tab.values, float), np.nan)
            hi, lo = np.nanmax(vals, axis=1), np.nanmin(vals, axis=1)
            off, rows = 0, {}
            for a in acts:
                n = len(post[a][1])
                rows[a] = (off, off + n)
                off += n
            for X in acts:
                for e in range(N):
                    if e in X:
                        continue
                    Y = tuple(sorted(X + (e,)))
                    if Y not in rows:
                        continue
                    PX, PY = post[X][0], post[Y][0]
                    if np.any(np.all(np.abs(PX[:, None, :] - PY[None, :, :]) <= 1e-12, axis=2)):
                        continue  # a shared posterior: no policy can take both the best and the worst there
                    (x0, x1), (y0, y1) = rows[X], rows[Y]
                    gap = g * (float(post[X][1] @ hi[x0:x1]) - float(post[Y][1] @ lo[y0:y1]))
                    scale = float(np.nanmax(np.abs(vals)))
                    if setfun.decide_at_most(gap, 0.0, scale, tol=tol) == "fails" and (best is None or gap > best[0]):
                        best = (gap, t, i, X, e)
        if best is not None:
            break
    if best is None:
        return None
    gap, t, i, X, e = best
    names = element_names(model)
    Xn = "{" + ", ".join(names[k] for k in X) + "}"
    return Hypothesis(
        "monotone", "fails",
        f"a policy that, with {t - 1} steps to go, takes the best sensor set at every posterior of {Xn} and the worst at "
        f"every posterior of {Xn} + {names[e]} (then acts optimally) has Q^pi_{t}(b{i}, {Xn}) {gap:.4g} above "
        f"Q^pi_{t}(b{i}, {Xn} + {names[e]}) (values by the exhaustive tree): 'monotone for all pi' is false", "exact",
        {"policies": "a constructed belief policy", "beliefs": f"b{i}", "t": str(t),
         "belief": [fl(x) for x in B[i]], "X": [names[k] for k in X], "e": names[e], "gap": fl(gap)})


def lemma4_structure(model, horizon: int, terminal=None) -> list:
    r""""Q^π_t monotone" and "Q^π_t submodular" for all π, decided by structure where a lemma proves them: at
    horizon 1 with sensors conditionally independent given the state (eq. 16, exact) and ρ = −H (+ a constant),
    :math:`Q^\pi_1(b, \mathfrak a) = \rho(b) + \gamma(c - H(s' \mid \mathbf z_{\mathfrak a}))` for every π;
    it is submodular in 𝔞 by Lemma 4 (supermodularity of :math:`H(s' \mid \mathbf z_{\mathfrak a})`) and
    monotone because conditioning never increases entropy — **holds, exact**, every π, every belief. With
    V_0 = 0, :math:`Q_1 = \rho(b)` does not depend on 𝔞 (modular). ``[]`` otherwise (a movement, correlated
    sensors, another ρ, or horizon ≥ 2, where no lemma decides them)."""
    from apverify.independence import per_step_ci_exact

    if horizon != 1 or getattr(model, "has_movements", False) or not isinstance(model.belief_reward, NegativeEntropy):
        return []
    ci, why = per_step_ci_exact(model)
    if not ci:
        return []
    scope = {"policies": "every policy", "beliefs": "every belief", "t": "1"}
    if terminal == "zero":
        reason = "V_0 = 0: Q_1(b, a) = rho(b) for every set a and policy (modular)"
        return [Hypothesis(n, "holds", reason, "exact", scope) for n in ("monotone", "submodular")]
    base = f"Q^pi_1(b, a) = rho(b) + gamma (c - H(s'|z_a)) for every pi ({why}; rho = -H + const)"
    return [Hypothesis("monotone", "holds", base + ": conditioning never increases entropy", "exact", scope),
            Hypothesis("submodular", "holds", base + ": H(s'|z_a) is supermodular (Lemma 4)", "exact", scope)]


def decide_by_structure(hypotheses: list, structural: list) -> list:
    """``hypotheses`` with each one that is not decided (``undecided``) replaced by the structural decision of
    the same name (:func:`lemma4_structure`); a measured failure is kept (it would contradict the lemma)."""
    by_name = {h.name: h for h in structural}
    return [by_name[h.name] if (h.name in by_name and h.status == "undecided") else h for h in hypotheses]


def refute_by_construction(hypotheses: list, constructed) -> list:
    """``hypotheses`` with the one named like ``constructed`` replaced by it when ``constructed`` fails and the
    measured one does not already fail (a constructed policy refutes a "for all π" the sample left open)."""
    if constructed is None or not constructed.fails:
        return list(hypotheses)
    return [constructed if (h.name == constructed.name and not h.fails) else h for h in hypotheses]


def proof_class_convexity(model, beliefs, horizon: int, specs, *, n_pairs: int, seed, terminal=None) -> dict:
    """Per value function of ``specs`` and t: convexity of V_t decided where it can be — V* and open-loop
    V^π exactly (structure, when ρ is convex), others by sampled chords (which can only refute)."""
    status, why = rho_convex(model)
    out = {}
    for spec in specs:
        for t in range(0, horizon + 1):
            key = f"{spec.v_label}_{t}"
            if status == "holds" and (t == 0 or spec.family in ("optimal", "open-loop")):
                out[key] = {"status": "holds", "method": "exact",
                            "reason": "rho" if t == 0 else ("a max of convex functions" if spec.family == "optimal"
                                                            else "perspective argument (open-loop)")}
                continue
            r = midpoint_convexity(lambda X, t=t, spec=spec: policy_values(model, X, t, spec, terminal=terminal),
                                   beliefs, n_pairs, seed=(seed or 0) + 7919 * t)
            out[key] = {"status": "fails" if r["status"] == "fails" else "undecided", "method": "sampled",
                        "max_gap": r["max_gap"], "pairs": r["pairs"]}
    return out
