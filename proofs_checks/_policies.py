r"""The value functions and policies a claim check measures (the "for all π" of Theorems 4-7).

* :class:`PolicySpec`: a value function to measure (V*, V^G, or V^π of a policy).
* :func:`policy_set`: the optimal and greedy value functions the proofs use, and policies ``π``:
  *open-loop* ones (:class:`OpenLoopPolicy`, a fixed action for each number of steps to go) and
  *adaptive* ones (functions of the belief: :class:`MyopicPolicy`, the one-step entropy policy, and
  :class:`LinearBeliefPolicy`, random linear classifiers of the belief).

Every argmax over actions here breaks ties by the convention's rule
(:data:`apverify.conventions.TIE_RULE`), the one every maximizer of :mod:`apverify.maximize` owns.
"""


from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np

from apverify.beliefs import as_rng, predict
from apverify.kernel import normalize_posteriors
from apverify.errors import UsageError
from apverify.maximize import Exhaustive


FAMILIES = ("optimal", "greedy", "open-loop", "adaptive")
#: The value functions the appendix proofs actually use (V* and V^G).
PROOF_FAMILIES = ("optimal", "greedy")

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
    \rho(b^{\mathfrak a,\mathbf z})`: the exhaustive maximizer of :mod:`apverify.maximize` over the
    actions (its tie rule: the first action among those within the tie tolerance of the best)."""

    def __init__(self, model):
        self.model = model
        self.actions = model.action_list()
        self.maximizer = Exhaustive()

    def __call__(self, belief, steps_to_go):
        return self.batch(np.asarray(belief, float)[None], steps_to_go)[0]

    def _symmetry(self):
        """The model's transposition automorphisms (:mod:`solvers.symmetry`), or None."""
        if not hasattr(self, "_sym"):
            from apverify.kernel import compile_model
            from solvers.symmetry import SensorSymmetry

            try:
                self._sym = SensorSymmetry.of(compile_model(self.model))
            except Exception:       # a model the kernel does not compile here: no reduction
                self._sym = None
        return self._sym

    def batch(self, B, steps_to_go, check=None) -> list:
        """The actions at each belief of ``B``: E_z ρ(b^{a,z}) for every action, vectorised over
        beliefs, then the maximizer's tie rule; ``check()`` is called between actions (a deadline).

        With transposition automorphisms (:mod:`solvers.symmetry`) the one-step value is computed
        once per orbit of the sets under the automorphisms that fix the belief: its members have one
        value (the same number is given to each), and the tie rule then picks among them by index."""
        B = np.asarray(B, float)
        sym = self._symmetry()
        if sym is not None:
            V = self._orbit_values(B, sym, check)
            return [self.actions[int(j)] for j in self.maximizer.ties.first(V, axis=1)]
        V = np.empty((len(B), len(self.actions)))
        T_prev, P = None, None
        for j, a in enumerate(self.actions):
            T = np.asarray(self.model.transition(a), float)
            if T_prev is None or not np.array_equal(T, T_prev):   # b T once per distinct transition matrix
                T_prev, P = T, predict(B, T)
            post, probs = normalize_posteriors(P[:, None, :] * np.asarray(self.model.observation(a), float).T, P[:, None, :])
            V[:, j] = (probs * np.asarray(self.model.belief_reward.value(post), float)).sum(axis=1)
            if check is not None and j % 64 == 63:
                check()
        return [self.actions[int(j)] for j in self.maximizer.ties.first(V, axis=1)]

    def _orbit_values(self, B, sym, check=None) -> np.ndarray:
        from solvers.symmetry import masks_of, set_of

        n, m, N = len(B), len(self.actions), sym.n_sensors
        if getattr(self, "_masks", None) is None:
            self._masks = masks_of(self.actions)
        masks = self._masks
        P = predict(B, np.asarray(self.model.transition(()), float))
        lab, pos = sym.classes(B)
        V = np.empty((n, m))
        chunk = max(1, 2 ** 22 // max(1, m * N))
        done = 0
        for lo in range(0, n, chunk):
            rows = np.arange(lo, min(n, lo + chunk))
            r = np.repeat(rows, m)
            canon = sym.canonical_masks(lab, pos, r, np.tile(masks, len(rows)))
            uniq, inv = np.unique(np.stack([canon, r], axis=1), axis=0, return_inverse=True)
            vals = np.empty(len(uniq))
            um, first = np.unique(uniq[:, 0], return_index=True)
            ends = list(first[1:]) + [len(uniq)]
            for c, a, b in zip(um.tolist(), first, ends):
                rr = uniq[a:b, 1]
                O = np.asarray(self.model.observation(set_of(c, N)), float)
                post, probs = normalize_posteriors(P[rr][:, None, :] * O.T, P[rr][:, None, :])
                vals[a:b] = (probs * np.asarray(self.model.belief_reward.value(post), float)).sum(axis=1)
                done += 1
                if check is not None and done % 64 == 0:
                    check()
            V[rows] = vals[inv.reshape(-1)].reshape(len(rows), m)
        return V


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
