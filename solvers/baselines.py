"""Baseline policies of the paper's Section 7: myopic, rotate, coverage, random.

A policy is a callable ``policy(belief) -> action`` where the action is an element of
``model.action_list()`` (a sorted tuple of elements for an active-perception model, an index
for a plain POMDP). Policy protocol, as :func:`solvers.simulate.simulate` uses it:

* ``policy(b)`` — one decision; ``b`` is a belief (S,) or a factored belief (P, S), one row
  per person, whose scores are summed over persons (the paper's factored multi-person value).
* ``policy.batch(B)`` (optional) — decisions for a batch ``B`` of shape (n, S) or (n, P, S).
* ``policy.reset(rng)`` (optional) — called before every episode with that episode's
  ``numpy.random.Generator``; a policy with ``reset`` keeps state between decisions of an
  episode (rotate's position, random's generator), and episodes are simulated one at a time.

Every policy's constructor is ``Policy(model, ...)`` and only stores parameters and the model's
action list. Ties are broken toward the lowest action index (for greedy, the lowest element
index, as Algorithm 1 of the paper), with a relative tolerance of 1e-12 so that rounding noise
in symmetric beliefs does not decide.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from apverify.beliefs import as_rng, update
from apverify.conventions import TIE_RTOL, admissible_elements, first_max, greedy_rank
from apverify.maximize import greedy_chain
from apverify.policy import Policy
from apverify.errors import UsageError
from apverify.kernel import is_sensor_model
from apverify.model import POMDP
from apverify.results import AlphaVectorPolicy, SolveResult

__all__ = ["coverage_matrix", "coverage_pomdp", "LookaheadPolicy", "MyopicExhaustive",
           "MyopicGreedy", "RotatePolicy", "CoveragePolicy", "RandomPolicy", "policy_from_result",
           "TIE_RTOL"]

def _as_batch(B) -> tuple[np.ndarray, int]:
    """(n, S) or (n, P, S) → (n·P, S) rows and P."""
    B = np.asarray(B, dtype=float)
    if B.ndim == 2:
        return B, 1
    if B.ndim == 3:
        return B.reshape(-1, B.shape[-1]), B.shape[1]
    raise ValueError(f"beliefs: expected shape (n, S) or (n, P, S), found {B.shape}")


def _decide_one(policy, b):
    b = np.asarray(b, dtype=float)
    if b.ndim not in (1, 2):
        raise ValueError(f"belief: expected shape (S,) or (P, S), found {b.shape}")
    return policy.batch(b[None])[0]


def _positive_reading_prob(model, sensors) -> np.ndarray:
    """Pr(some sensor of the set reports anything but its last reading | s'), shape (S,)."""
    miss = np.ones(model.n_states)
    for i in sensors:
        miss = miss * np.asarray(model.sensors[i], float)[:, -1]
    return 1.0 - miss


def coverage_matrix(model, weights=None) -> np.ndarray:
    """C[s', a] = Pr(action a observes the person | next state s'), times ``weights[s']``.

    The coverage reward of the paper's coverage baseline ("a POMDP that rewards the agent for
    observing the person"). Taken from ``model.coverage`` when the model carries it (the
    budget model does); for an active-perception model it is Pr(at least one selected sensor
    gives a positive reading), where every sensor's *last* reading means "not seen" (the
    convention of every built-in generator). ``weights`` (or ``model.coverage_weights``, e.g.
    the important cells) multiply the rows.
    """
    if getattr(model, "coverage", None) is not None:
        C = np.asarray(model.coverage, dtype=float)
    elif is_sensor_model(model):
        C = np.stack([_positive_reading_prob(model, model.split(a)[0]) for a in model.actions()], axis=1)
    else:
        raise UsageError("coverage: the model has no 'coverage' table and no sensors to derive it from")
    w = getattr(model, "coverage_weights", None) if weights is None else weights
    if w is not None:
        C = C * np.asarray(w, dtype=float)[:, None]
    return C


def _transitions(model) -> list[np.ndarray]:
    return [np.asarray(model.transition(a), float) for a in model.action_list()]


def coverage_pomdp(model, weights=None) -> POMDP:
    """The coverage POMDP: the model's dynamics with state reward R[s, a] = Σ_s' T_a[s, s'] C[s', a].

    C is :func:`coverage_matrix`. It has no belief reward, so a state-reward solver (V_0 = 0)
    can solve it; :class:`CoveragePolicy` is its one-step (h = 1) policy.
    """
    flat = model.to_pomdp() if is_sensor_model(model) else model
    C = coverage_matrix(model, weights)
    T = np.asarray(flat.T, float)
    R = np.einsum("ast,ta->sa", T, C)
    return POMDP(T, np.asarray(flat.O, float), R, discount=flat.discount,
                 initial_belief=np.asarray(flat.initial_belief, float), states=flat.states,
                 actions=flat.actions, observations=flat.observations,
                 name=f"coverage/{model.name}")


class _Policy(Policy, ABC):
    """Shared plumbing: the action list and single decisions through :meth:`batch`; an
    :class:`apverify.policy.Policy` of the belief alone, so every evaluator (the exact tree
    included) accepts it."""

    label = ""

    def __init__(self, model):
        self.model = model
        self.actions = model.action_list()

    @property
    def description(self) -> str:
        return f"{type(self).__name__}({self.model.name!r})"

    def action(self, belief, t=None, history=()):
        return _decide_one(self, belief)

    def __call__(self, b, history=()):
        return _decide_one(self, b)

    def batch(self, B, t=None, histories=None) -> list:
        X, P = _as_batch(B)
        scores = self.scores(X).reshape(-1, P, len(self.actions)).sum(axis=1)
        return [self.actions[i] for i in first_max(scores)]

    @abstractmethod
    def scores(self, X) -> np.ndarray:
        """Score of every action at each belief row of ``X``, shape (rows, |A|)."""

    def __repr__(self):
        return f"{type(self).__name__}({self.model.name!r})"


class LookaheadPolicy(_Policy):
    """One-step lookahead on a value function: argmax_𝔞 Σ_𝐳 Pr(𝐳 | b, 𝔞) V(b^{𝔞,𝐳}).

    This is argmax_𝔞 Q(b, 𝔞) with Q(b, 𝔞) = ρ(b) + γ Σ_𝐳 Pr(𝐳 | b, 𝔞) V(b^{𝔞,𝐳}) (the term ρ(b)
    and the factor γ > 0 do not change the argmax). With ``value=None``, V = ρ: the *myopic*
    (h = 1) policy, which maximises the expected next belief reward — for ρ = −H the expected
    entropy reduction. For a factored belief (P, S) the persons' Q are summed (the paper's
    V_t(b) = Σ_i V_t^i(b^i)).

    Parameters
    ----------
    model : ActivePerceptionPOMDP or POMDP
    value : callable or AlphaVectorPolicy, optional
        V on beliefs ``(..., S) -> (...)``; ``model.belief_reward`` by default.
    maximizer : {"exhaustive", "greedy"}
        ``"exhaustive"`` scores every action. ``"greedy"`` is Algorithm 1 of the paper on the
        ground set (sensors, then movements): start from ∅ and add, ``budget`` times for
        sensors and once for a movement (the partition matroid), the element of largest
        marginal gain among those that keep the set independent; ties go to the lowest
        element. Under submodularity and monotonicity it is within (1 − 1/e) of the best set
        (Nemhauser et al.; the paper's Theorem 3). A plain POMDP has no ground set: greedy
        falls back to exhaustive.
    """

    label = "lookahead"

    def __init__(self, model, value=None, maximizer: str = "exhaustive"):
        super().__init__(model)
        if maximizer not in ("exhaustive", "greedy"):
            raise UsageError(f"maximizer: expected 'exhaustive' or 'greedy', found {maximizer!r}")
        self.value = value
        self.maximizer = maximizer

    def _value_fn(self):
        v = self.value if self.value is not None else self.model.belief_reward
        if v is None:
            raise UsageError(f"{type(self).__name__}: the model has no belief reward to look ahead on")
        if isinstance(v, AlphaVectorPolicy):
            return v.values
        return getattr(v, "value", v)

    def _set_value(self, X, elements, V) -> np.ndarray:
        """Σ_z Pr(z | x, 𝔞) V(x^{𝔞,z}) for every row x of X, for the element set 𝔞."""
        T = np.asarray(self.model.transition(elements), float)
        O = np.asarray(self.model.observation(elements), float)
        post, probs = update(X, T, O)
        vals = np.where(probs > 0, V(post), 0.0)
        return (probs * vals).sum(axis=-1)

    def scores(self, X) -> np.ndarray:
        V = self._value_fn()
        return np.stack([self._set_value(X, a, V) for a in self.actions], axis=-1)

    def batch(self, B, t=None, histories=None) -> list:
        if self.maximizer == "exhaustive" or not is_sensor_model(self.model):
            return super().batch(B)
        X, P = _as_batch(B)
        n = X.shape[0] // P
        m = self.model
        V = self._value_fn()

        def value(rr, ee, st):
            # one update per (current set, element), over the rows holding that set (as the batch
            # of every row with that set: the same products, hence the same numbers, as before)
            out = np.empty(len(rr))
            sets = [tuple(np.flatnonzero(st.chosen[r]).tolist()) for r in rr.tolist()]
            groups: dict[tuple, list[int]] = {}
            for j, (g, e) in enumerate(zip(sets, ee.tolist())):
                groups.setdefault((g, e), []).append(j)
            for (g, e), js in groups.items():
                rows = rr[js]
                idx = (rows[:, None] * P + np.arange(P)).reshape(-1)
                out[js] = self._set_value(X[idx], tuple(sorted(g + (e,))), V).reshape(-1, P).sum(axis=1)
            return out

        def admissible(st):
            return admissible_elements(st.chosen, m.n_sensors, m.budget)

        st = greedy_chain(value, n, m.n_elements, greedy_rank(m.budget, m.has_movements), admissible=admissible)
        chosen = st.sets()
        if m.has_movements:  # a set without a movement uses the default one
            chosen = [g if any(e >= m.n_sensors for e in g) else g + (m.n_sensors + m.default_movement,)
                      for g in chosen]
        return chosen


class MyopicExhaustive(LookaheadPolicy):
    """The myopic (h = 1) policy: argmax over *every* action of E_𝐳[ρ(b^{𝔞,𝐳})]."""

    label = "myopic-exhaustive"

    def __init__(self, model):
        super().__init__(model, value=None, maximizer="exhaustive")


class MyopicGreedy(LookaheadPolicy):
    """The myopic (h = 1) policy with greedy maximization (Algorithm 1) of E_𝐳[ρ(b^{𝔞,𝐳})]."""

    label = "myopic-greedy"

    def __init__(self, model):
        super().__init__(model, value=None, maximizer="greedy")


class CoveragePolicy(_Policy):
    """The coverage baseline: look where the person most likely is (Spaan 2008, 2009).

    The paper's coverage policy solves a POMDP that rewards observing the person. This is its
    one-step (h = 1) rule: argmax_𝔞 Σ_s' (b T_𝔞)(s') C[s', 𝔞] with C = :func:`coverage_matrix`
    — the expected number of persons observed at the next step. On the ring (camera i sees cell
    i with probability p, no false positives) that is p · Σ_{i ∈ 𝔞} (b T)(i): the K cameras
    whose cells have the largest predicted belief mass. A non-myopic coverage policy is obtained
    by solving :func:`coverage_pomdp` with a state-reward solver.

    Parameters
    ----------
    model : ActivePerceptionPOMDP or POMDP
    weights : array_like, shape (S,), optional
        Reward observing only some states (default ``model.coverage_weights``, e.g. the
        important cells, or every state).
    """

    label = "coverage"

    def __init__(self, model, weights=None):
        super().__init__(model)
        self.weights = weights
        self._C = None

    def scores(self, X) -> np.ndarray:
        if self._C is None:
            self._C = coverage_matrix(self.model, self.weights)
        C = self._C
        out = np.empty((X.shape[0], len(self.actions)))
        ap = is_sensor_model(self.model)
        cache: dict[int, np.ndarray] = {}
        for ai, a in enumerate(self.actions):
            key = self.model.split(a)[1] if ap else ai  # predictions depend on the movement only
            if key not in cache:
                cache[key] = X @ np.asarray(self.model.transition(a), float)
            out[:, ai] = cache[key] @ C[:, ai]
        return out


class RotatePolicy:
    """The rotate baseline: switch between cameras turn by turn, ignoring the belief.

    Step t of an episode (t = 0, 1, ...) uses ``order[t mod len(order)]``. The default order for
    an active-perception model with N sensors and budget K uses sensors
    {(tK + j) mod N : j < K} at step t, so every sensor is on once every ⌈N/K⌉ steps (with
    the default movement for a mobile robot); for a plain POMDP it cycles through the action
    indices. :meth:`reset` restarts the cycle.
    """

    label = "rotate"

    def __init__(self, model, order=None):
        self.model = model
        self.order = list(order) if order is not None else self._default_order(model)
        if not self.order:
            raise UsageError("rotate: empty order")
        self.t = 0

    @staticmethod
    def _default_order(model) -> list:
        if not is_sensor_model(model):
            return list(model.action_list())
        N, K = model.n_sensors, model.budget
        move = (N + model.default_movement,) if model.has_movements else ()
        if K == 0:
            return [move]
        cycle = N // math.gcd(N, K)
        return [tuple(sorted({(t * K + j) % N for j in range(K)})) + move for t in range(cycle)]

    def reset(self, rng=None) -> None:
        self.t = 0

    def __call__(self, b=None):
        a = self.order[self.t % len(self.order)]
        self.t += 1
        return a

    def __repr__(self):
        return f"RotatePolicy({len(self.order)} actions in cycle)"


class RandomPolicy:
    """A uniformly random action of ``model.action_list()`` at each step.

    Its generator comes from ``seed`` and is replaced by the simulator's per-episode generator
    at :meth:`reset`, so simulations are reproducible from the simulation seed.
    """

    label = "random"

    def __init__(self, model, seed=None):
        self.model = model
        self.actions = model.action_list()
        self.rng = as_rng(seed)

    def reset(self, rng=None) -> None:
        if rng is not None:
            self.rng = as_rng(rng)

    def __call__(self, b=None):
        return self.actions[int(self.rng.integers(len(self.actions)))]

    def __repr__(self):
        return f"RandomPolicy({len(self.actions)} actions)"


def policy_from_result(model, result: SolveResult, horizon: int | None = None):
    """The policy of a solved value function, ready for simulation.

    For a single person: the action of the maximising α-vector of V_h (``result.policies[h]``,
    h = the solved horizon), used at every step (receding horizon). For a multi-person model
    (``model.people`` set): one-step lookahead on the factored value Σ_i V_{h−1}(b^i). With
    h = 0 there are no decisions in V_0: the myopic lookahead on V_0 is used.
    """
    if not result.policies:
        raise UsageError(f"{result.solver}: the result holds no alpha-vector policies to simulate")
    h = result.horizon if horizon is None else int(horizon)
    if not 0 <= h < len(result.policies):
        raise UsageError(f"horizon: expected 0..{len(result.policies) - 1}, found {h}")
    if getattr(model, "people", None) is not None or h == 0:
        return LookaheadPolicy(model, value=result.policies[max(h - 1, 0)])
    return result.policies[h]
