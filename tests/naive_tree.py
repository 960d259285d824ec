r"""The differential oracle: a deliberately naive, independent evaluator of exact finite-horizon
values of ρPOMDPs and POMDP-IRs on the belief tree (paper Sections 3–6).

Not a product path: the one engine is :mod:`solvers.tree`; this module (the former
``apverify/evaluation.py``) shares no code with it beyond the model classes and is what the
engine's tests compare it against. Policies are :class:`apverify.policy.Policy` objects, asked
``action(belief, None, history)`` (no merging of nodes, no steps to go).

Timing of rewards (the convention every function here follows). With t decisions to go,

* ρPOMDP (:class:`~apverify.frameworks.RhoPOMDP`):

  .. math:: V^\pi_t(b) = \rho(b) + \textstyle\sum_s b(s)R(s,\mathbf a) + \gamma \sum_{\mathbf z}
            \Pr(\mathbf z \mid b, \mathbf a)\, V^\pi_{t-1}(b^{\mathbf a, \mathbf z}),
            \quad \mathbf a = \pi(b);

* POMDP-IR (:class:`~apverify.frameworks.POMDPIR`), π(b) = ⟨𝐚_n, a_p⟩:

  .. math:: V^\pi_t(b) = \textstyle\sum_s b(s)[R(s,\mathbf a_n) + R(s,a_p)] + \gamma \sum_{\mathbf z}
            \Pr(\mathbf z \mid b, \mathbf a_n)\, V^\pi_{t-1}(b^{\mathbf a_n, \mathbf z}).

  The prediction reward is earned at the belief b where the prediction is made (it predicts the
  current state, before the transition), exactly where the ρPOMDP earns ρ(b); so the two match
  step by step when a_p is the myopic argmax (Theorems 1 and 2).

Terminal convention, explicit: ``terminal="rho"`` — V_0(b) = ρ(b) (the paper's Section 6; for a
POMDP-IR the terminal step takes the best prediction, V_0(b) = max_{a_p} Σ_s b(s) R(s, a_p)), so
horizon t means t decisions and t + 1 belief rewards; ``terminal="zero"`` — V_0 = 0 (pomdp-solve's
state-reward convention); or a callable ``B -> values``. The paper's theorems state values without
γ; here γ is the model's discount on both sides (the theorems hold for any γ).

Optimal values maximise over normal actions at each node; a POMDP-IR maximises prediction
actions either jointly over A_n × A_p (``method="naive"``, through
:meth:`~apverify.frameworks.POMDPIR.naive_pomdp`'s reward matrix) or apart
(``method="decomposed"``, Section 6). Identical beliefs at the same depth are merged (the optimal
value depends only on the belief and the steps to go).

Exact mode: with ``exact=True`` (or ``None`` on a rational model) every number is a
``fractions.Fraction`` — model arrays, rewards, beliefs, values — so equality is decided without
tolerance. Policies are functions of the belief and/or of the history; a history is the tuple of
(normal action, observation index) pairs from the root (prediction actions have no effect on
the dynamics and are not part of it).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Callable

import numpy as np

from apverify.frameworks import POMDPIR, RhoPOMDP
from apverify.errors import TreeTooLarge
from apverify.model import POMDP, ActivePerceptionPOMDP, is_exact
from apverify.policy import Decision, as_policy

__all__ = ["evaluate_policy", "optimal_value", "policy_values", "optimal_values", "TERMINALS"]

from apverify.conventions import TERMINALS  # noqa: E402  (the one definition)


def _too_large(depth: int, nodes: int, max_nodes: int) -> TreeTooLarge:
    return TreeTooLarge(f"belief tree: level {depth + 1} would hold {nodes} nodes (max_nodes={max_nodes})",
                        depth=depth, nodes=nodes, max_nodes=max_nodes)


# -- problem set-up -----------------------------------------------------------------------------

def _framework(problem):
    if isinstance(problem, (RhoPOMDP, POMDPIR)):
        return problem
    if isinstance(problem, (POMDP, ActivePerceptionPOMDP)):
        return RhoPOMDP(problem)
    raise TypeError(f"problem: expected a RhoPOMDP, POMDPIR, POMDP or ActivePerceptionPOMDP, "
                    f"found {type(problem).__name__}")


def _numeric(problem, exact):
    prob = _framework(problem)
    if exact is None:
        exact = prob.exact
    if exact:
        return (prob if prob.exact else prob.as_exact()), True
    return prob.as_float(), False


def _roots(prob, beliefs, exact) -> np.ndarray:
    B = np.asarray(prob.initial_belief if beliefs is None else beliefs)
    if B.ndim == 1:
        B = B[None, :]
    if B.shape[-1] != prob.n_states:
        raise ValueError(f"beliefs: expected rows of {prob.n_states} entries, found shape {B.shape}")
    if not exact:
        return B.astype(float)
    if not is_exact(B):
        raise ValueError("beliefs: exact mode needs Fraction entries (e.g. np.array([Fraction(1, 2), ...], dtype=object))")
    for i, row in enumerate(B):
        if sum(row) != 1 or any(v < 0 for v in row):
            raise ValueError(f"beliefs[{i}]: expected a distribution summing to 1 exactly")
    return B


def _terminal(prob, terminal) -> Callable:
    if callable(terminal):
        return terminal
    if terminal == "zero":
        return lambda B: _zero_vector(len(B), is_exact(np.asarray(B)))
    if terminal == "rho":
        return prob.prediction_value if isinstance(prob, POMDPIR) else prob.terminal_value
    raise ValueError(f"terminal: expected one of {TERMINALS} or a callable, found {terminal!r}")


def _children(prob, B, dyn_action, predicted=None):
    """Posteriors with Pr(z | b, a) > 0: (parent row, z, posterior, probability).

    ``predicted`` is b T when already known (sensor selections share one transition).
    """
    O = prob.observation(dyn_action)
    P = B @ prob.transition(dyn_action) if predicted is None else predicted
    U = P[:, None, :] * O.T[None, :, :]
    probs = U.sum(axis=-1)
    if probs.dtype == object:
        keep = np.argwhere(np.vectorize(lambda p: p > 0, otypes=[bool])(probs))
    else:
        keep = np.argwhere(probs > 0)
    pi, zi = keep[:, 0], keep[:, 1]
    pr = probs[pi, zi]
    return pi, zi, U[pi, zi] / pr[:, None], pr


def _transition_groups(prob, actions) -> list[list[int]]:
    """Indices of ``actions`` grouped by equal transition matrices."""
    groups: dict = {}
    for k, a in enumerate(actions):
        T = prob.transition(a)
        key = tuple(T.ravel().tolist()) if T.dtype == object else np.ascontiguousarray(T).tobytes()
        groups.setdefault(key, []).append(k)
    return list(groups.values())


def _zero_vector(n, exact):
    return np.array([Fraction(0)] * n, dtype=object) if exact else np.zeros(n)


def _back_up_levels(levels, horizons, terminal_value, backup) -> dict:
    """V_t at the level-0 beliefs for each t in ``horizons``, by backward induction on the tree.

    ``levels[d]`` holds the beliefs ``"B"`` at depth d; V_0 = ``terminal_value(levels[t]["B"])``
    and ``backup(levels[d], V)`` turns the values at depth d + 1 into those at depth d (a policy's
    expectation or the optimal max). Returns ``{t: V_t}``.
    """
    out = {}
    for t in horizons:
        V = np.asarray(terminal_value(levels[t]["B"]))
        for d in range(t - 1, -1, -1):
            V = backup(levels[d], V)
        out[t] = V
    return out


# -- policy evaluation --------------------------------------------------------------------------

def policy_values(problem, policy, horizons, *, beliefs=None, terminal="rho", exact=None,
                  max_nodes: int = 500_000, record: list | None = None) -> dict[int, np.ndarray]:
    """V^π_t at each root belief for every t in ``horizons`` (see the module docstring).

    Parameters
    ----------
    problem : RhoPOMDP, POMDPIR, POMDP or ActivePerceptionPOMDP
        A plain model is read as the ρPOMDP of its belief reward (ρ ≡ 0 when it has none).
    policy : Policy, dict, or callable
        See :func:`apverify.policy.as_policy`. For a POMDP-IR it returns (normal action, prediction index).
    horizons : iterable of int
        Decisions to go, each >= 0.
    beliefs : array_like, shape (S,) or (n, S), optional
        Root beliefs; the initial belief by default. Each root starts with the empty history.
    terminal : {"rho", "zero"} or callable
    exact : bool, optional
        Fraction arithmetic (default: when the problem is rational).
    max_nodes : int
        Raise :class:`TreeTooLarge` before a level of the tree would exceed this many nodes.
    record : list, optional
        Receives a :class:`Decision` for every decision node visited.

    Returns
    -------
    dict
        ``{t: array of shape (n,)}`` (object arrays of Fractions in exact mode).
    """
    prob, exact = _numeric(problem, exact)
    pol = as_policy(policy)
    is_ir = isinstance(prob, POMDPIR)
    horizons = sorted(set(int(t) for t in horizons))
    if not horizons or horizons[0] < 0:
        raise ValueError(f"horizons: expected integers >= 0, found {horizons}")
    H = horizons[-1]
    B = _roots(prob, beliefs, exact)
    n_roots = len(B)
    levels = [dict(B=B, hist=[()] * n_roots, root=np.arange(n_roots))]
    for d in range(H):
        lev = levels[-1]
        acts = [pol.action(lev["B"][i], None, lev["hist"][i]) for i in range(len(lev["B"]))]
        dyn = [prob.action_index(a[0] if is_ir else a) for a in acts]
        if record is not None:
            record.extend(Decision(int(lev["root"][i]), d, lev["B"][i], lev["hist"][i], acts[i])
                          for i in range(len(acts)))
        reward = _zero_vector(len(acts), exact)
        par, hist, Bn, pr = [], [], [], []
        for k in sorted(set(dyn)):
            rows = np.flatnonzero(np.array(dyn) == k)
            label = prob.action_list()[k]
            if is_ir:
                for r in rows:
                    reward[r] = prob.reward(lev["B"][r:r + 1], (label, acts[r][1]))[0]
            else:
                reward[rows] = prob.reward(lev["B"][rows], label)
            p_idx, z_idx, post, probs = _children(prob, lev["B"][rows], label)
            par.append(rows[p_idx])
            Bn.append(post)
            pr.append(probs)
            hist.extend(lev["hist"][rows[i]] + ((label, int(z)),) for i, z in zip(p_idx, z_idx))
        lev["reward"], lev["child_parent"], lev["child_prob"] = reward, np.concatenate(par), np.concatenate(pr)
        if len(lev["child_parent"]) > max_nodes:
            raise _too_large(d, len(lev["child_parent"]), max_nodes)
        levels.append(dict(B=np.concatenate(Bn), hist=hist, root=lev["root"][lev["child_parent"]]))
    gamma = prob.discount

    def backup(lev, V):
        cont = _zero_vector(len(lev["B"]), exact)
        np.add.at(cont, lev["child_parent"], lev["child_prob"] * V)
        return lev["reward"] + gamma * cont

    return _back_up_levels(levels, horizons, _terminal(prob, terminal), backup)


def evaluate_policy(problem, policy, horizon: int, *, belief=None, terminal="rho", exact=None,
                    max_nodes: int = 500_000):
    """V^π_h(b) at one belief (the initial belief by default); see :func:`policy_values`."""
    vals = policy_values(problem, policy, [horizon], beliefs=belief, terminal=terminal, exact=exact,
                         max_nodes=max_nodes)
    return vals[horizon][0]


# -- optimal values -------------------------------------------------------------------------------

def _choices(prob, method):
    """(reward matrix function B -> (n, C), dynamics action index of each choice)."""
    A = len(prob.action_list())
    if isinstance(prob, POMDPIR):
        if method == "naive":
            P = prob.n_predictions
            return prob.joint_reward_matrix, np.repeat(np.arange(A), P)
        if method == "decomposed":
            return prob.decomposed_reward, np.arange(A)
        raise ValueError(f"method: expected 'naive' or 'decomposed' for a POMDP-IR, found {method!r}")
    return prob.reward_matrix, np.arange(A)


def _key(row, exact):
    return tuple(row) if exact else np.ascontiguousarray(row).tobytes()


def optimal_values(problem, horizons, *, beliefs=None, terminal="rho", exact=None,
                   method: str = "decomposed", max_nodes: int = 500_000) -> dict[int, np.ndarray]:
    r"""V*_t at each root belief for every t in ``horizons``:

    .. math:: V^*_t(b) = \max_{\mathbf a}\Big[r(b, \mathbf a) + \gamma \sum_{\mathbf z}
              \Pr(\mathbf z \mid b, \mathbf a) V^*_{t-1}(b^{\mathbf a, \mathbf z})\Big],

    with r and V_0 as in the module docstring. For a POMDP-IR, ``method="naive"`` maximises over
    the |A_n||A_p| joint actions, ``"decomposed"`` takes max_{a_p} apart (Section 6). Parameters
    as in :func:`policy_values`.
    """
    prob, exact = _numeric(problem, exact)
    horizons = sorted(set(int(t) for t in horizons))
    if not horizons or horizons[0] < 0:
        raise ValueError(f"horizons: expected integers >= 0, found {horizons}")
    H = horizons[-1]
    reward_matrix, dyn_of_choice = _choices(prob, method)
    acts = prob.action_list()
    roots = _roots(prob, beliefs, exact)
    uniq: dict = {}
    root_index = np.array([uniq.setdefault(_key(r, exact), len(uniq)) for r in roots])
    first = {v: i for i, v in reversed(list(enumerate(root_index)))}
    levels = [dict(B=roots[[first[i] for i in range(len(uniq))]])]
    groups = _transition_groups(prob, acts)
    for d in range(H):
        B = levels[-1]["B"]
        nxt: dict = {}
        nxt_rows, par, dyn, prob_, child = [], [], [], [], []
        order = []
        for group in groups:
            P = B @ prob.transition(acts[group[0]])
            order += [(k, P) for k in group]
        for k, P in sorted(order, key=lambda kp: kp[0]):
            p_idx, _, post, probs = _children(prob, B, acts[k], P)
            for i in range(len(p_idx)):
                key = _key(post[i], exact)
                j = nxt.get(key)
                if j is None:
                    j = nxt[key] = len(nxt_rows)
                    nxt_rows.append(post[i])
                child.append(j)
            par.append(p_idx)
            dyn.append(np.full(len(p_idx), k))
            prob_.append(probs)
        if len(nxt_rows) > max_nodes:
            raise _too_large(d, len(nxt_rows), max_nodes)
        levels[-1].update(parent=np.concatenate(par), dyn=np.concatenate(dyn), prob=np.concatenate(prob_),
                          child=np.array(child, dtype=int))
        levels.append(dict(B=np.array(nxt_rows, dtype=B.dtype).reshape(len(nxt_rows), -1)))
    gamma = prob.discount

    def backup(lev, V):
        n = len(lev["B"])
        cont = np.empty((n, len(acts)), dtype=object) if exact else np.zeros((n, len(acts)))
        if exact:
            cont[...] = Fraction(0)
        np.add.at(cont, (lev["parent"], lev["dyn"]), lev["prob"] * V[lev["child"]])
        if "reward" not in lev:
            lev["reward"] = reward_matrix(lev["B"])
        Q = lev["reward"] + gamma * cont[:, dyn_of_choice]
        return Q.max(axis=1)

    values = _back_up_levels(levels, horizons, _terminal(prob, terminal), backup)
    return {t: V[root_index] for t, V in values.items()}


def optimal_value(problem, horizon: int, *, belief=None, terminal="rho", exact=None,
                  method: str = "decomposed", max_nodes: int = 500_000):
    """V*_h(b) at one belief (the initial belief by default); see :func:`optimal_values`."""
    return optimal_values(problem, [horizon], beliefs=belief, terminal=terminal, exact=exact,
                          method=method, max_nodes=max_nodes)[horizon][0]
