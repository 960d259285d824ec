"""Beliefs: prediction, observation likelihoods, Bayes update, reachable trees, sampling.

Every function is batched over leading axes of a belief array ``B[..., S]``; none loops over
states. A model is anything with ``transition(action) -> (S, S)``, ``observation(action) ->
(S, Z)`` and ``action_list()`` — :class:`~apverify.model.POMDP` (actions are indices) and
:class:`~apverify.model.ActivePerceptionPOMDP` (actions are sorted tuples of sensors).

For an action with transition ``T`` and observation matrix ``O``::

    b'      = b T                          (prediction)
    u_z     = b' ∘ O[:, z]                 (unnormalised posterior)
    Pr(z|b) = Σ_s u_z(s)
    b^{a,z} = u_z / Pr(z|b)                (Bayes update)

Exact models (``Fraction`` entries) give exact beliefs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import numpy as np

from apverify.kernel import bayes_update, compile_model, normalize_posteriors

__all__ = [
    "predict",
    "unnormalized_posteriors",
    "observation_probabilities",
    "update",
    "update_one",
    "BeliefTree",
    "belief_tree",
    "sample_uniform",
    "sample_reachable",
    "as_rng",
]


def as_rng(seed) -> np.random.Generator:
    """Normalise ``seed`` (int, None or Generator) to a ``numpy.random.Generator``."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def predict(B, T) -> np.ndarray:
    """b' = b T for every belief of ``B[..., S]``."""
    return np.asarray(B) @ T


def unnormalized_posteriors(B, T, O) -> np.ndarray:
    """u[..., z, s'] = (b T)(s') · O[s', z]; shape ``B.shape[:-1] + (Z, S)``."""
    P = predict(B, T)
    return P[..., None, :] * O.T


def observation_probabilities(B, T, O) -> np.ndarray:
    """Pr(z | b, a) = Σ_s' (b T)(s') O[s', z]; shape ``B.shape[:-1] + (Z,)``."""
    return predict(B, T) @ O


def update(B, T, O) -> tuple[np.ndarray, np.ndarray]:
    """Bayes update of every belief for every observation.

    Returns
    -------
    posteriors : ndarray, shape ``B.shape[:-1] + (Z, S)``
        ``b^{a,z}``. Where Pr(z | b, a) = 0 the posterior is undefined; it is set to the
        prediction ``b T`` so that every row is a distribution.
    probs : ndarray, shape ``B.shape[:-1] + (Z,)``
        Pr(z | b, a).
    """
    return bayes_update(B, T, O)


def update_one(b, T, O, z: int) -> np.ndarray:
    """b^{a,z} for one belief and one observation; raises if Pr(z | b, a) = 0."""
    pred = predict(b, T)
    post, p = normalize_posteriors(pred * O[:, z], pred)
    if p == 0:
        raise ValueError(f"observation {z} has probability 0 under this belief and action")
    return post


@dataclass
class BeliefTree:
    """The reachable belief tree, level by level.

    Level ``d`` holds the beliefs after ``d`` decisions. Node ``i`` of level ``d > 0`` was
    reached from node ``parent[d][i]`` of level ``d-1`` by action ``action[d][i]`` (an index into
    ``actions``) and observation ``observation[d][i]``, with probability ``prob[d][i]`` =
    Pr(z | parent belief, action) > 0. ``reach[d][i]`` is the product of those probabilities
    along the path (the probability of the observation sequence given the action sequence).
    """

    actions: list
    beliefs: list[np.ndarray] = field(default_factory=list)
    parent: list[np.ndarray] = field(default_factory=list)
    action: list[np.ndarray] = field(default_factory=list)
    observation: list[np.ndarray] = field(default_factory=list)
    prob: list[np.ndarray] = field(default_factory=list)
    reach: list[np.ndarray] = field(default_factory=list)

    @property
    def depth(self) -> int:
        return len(self.beliefs) - 1

    def n_nodes(self) -> int:
        return sum(len(b) for b in self.beliefs)

    def all_beliefs(self, max_depth: int | None = None) -> np.ndarray:
        """The beliefs of levels ``0..max_depth`` stacked, shape (n, S)."""
        d = self.depth if max_depth is None else max_depth
        return np.concatenate(self.beliefs[: d + 1], axis=0)


def belief_tree(model, depth: int, b0=None, actions=None, min_prob: float = 0.0,
                max_nodes: int | None = None) -> BeliefTree:
    """Every belief reachable from ``b0`` in at most ``depth`` decisions, node by node (no merging:
    a node is a history).

    Parameters
    ----------
    model : any object :func:`apverify.kernel.compile_model` reads
    depth : int
        Number of decisions (levels ``0..depth``).
    b0 : array_like, optional
        Root belief; the model's initial belief by default.
    actions : list, optional
        Actions to expand (all of ``model.action_list()`` by default).
    min_prob : float
        Branches with Pr(z | b, a) ≤ ``min_prob`` are not expanded (0 keeps every branch of
        positive probability).
    max_nodes : int, optional
        Largest level; beyond it :class:`apverify.errors.TreeTooLarge` is raised.

    Each level is one :meth:`apverify.kernel.Kernel.expand` (the levels of the exact engine,
    without its merging of equal beliefs), in the model's own arithmetic.
    """
    if depth < 0:
        raise ValueError(f"depth: expected >= 0, found {depth}")
    kernel = compile_model(model, exact=bool(getattr(model, "exact", False)), views=True)
    acts = list(model.action_list() if actions is None else actions)
    keys = acts if kernel.is_sensor_model else [kernel.index_of(a) for a in acts]
    root = np.asarray(model.initial_belief if b0 is None else b0)[None, :]
    tree = BeliefTree(actions=acts, beliefs=[root], parent=[np.zeros(0, int)],
                      action=[np.zeros(0, int)], observation=[np.zeros(0, int)],
                      prob=[np.ones(1)], reach=[np.ones(1)])
    for d in range(depth):
        cur = tree.beliefs[-1]
        kids, children = kernel.expand(cur, keys, max_nodes=max_nodes, min_prob=min_prob, depth=d)
        levels = {k: [] for k in ("beliefs", "parent", "action", "observation", "prob", "reach")}
        for ai, (idx, probs) in enumerate(children):
            par, zz = np.nonzero(idx >= 0)
            if par.size == 0:
                continue
            levels["beliefs"].append(kids[idx[par, zz]])
            levels["parent"].append(par)
            levels["action"].append(np.full(len(par), ai))
            levels["observation"].append(zz)
            levels["prob"].append(probs[par, zz])
            levels["reach"].append(tree.reach[-1][par] * probs[par, zz])
        for k, v in levels.items():
            empty = np.zeros((0, cur.shape[1]) if k == "beliefs" else 0)
            getattr(tree, k).append(np.concatenate(v) if v else empty)
    return tree


def sample_uniform(n: int, n_states: int, seed=None) -> np.ndarray:
    """``n`` beliefs drawn uniformly from the simplex (Dirichlet(1, ..., 1)); shape (n, S)."""
    return as_rng(seed).dirichlet(np.ones(n_states), size=n)


class _ActionsAt:
    """``model.action_list()`` read by index (``len`` and ``[i]``), never built."""

    def __init__(self, model):
        self.model, self.n = model, model.n_actions

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i):
        return self.model.action_at(int(i))


def sample_reachable(model, n: int, depth: int, seed=None, b0=None, policy=None) -> np.ndarray:
    """``n`` beliefs reached by random walks of a policy from ``b0``.

    Walk ``j`` takes a depth ``d_j`` uniform in ``0..depth``; at each step the action is drawn
    uniformly from ``model.action_list()`` (or given by ``policy(belief, rng)`` returning an
    index into that list) and the observation from Pr(z | b, a). Shape (n, S).
    """
    rng = as_rng(seed)
    # an active-perception model names its i-th action without listing C(N, <=K) of them
    acts = _ActionsAt(model) if hasattr(model, "action_at") else model.action_list()
    start = np.asarray(model.initial_belief if b0 is None else b0, dtype=float)
    B = np.tile(start, (n, 1))
    steps = rng.integers(0, depth + 1, size=n)
    for t in range(depth):
        live = np.flatnonzero(steps > t)
        if live.size == 0:
            break
        if policy is None:
            choice = rng.integers(0, len(acts), size=live.size)
        else:
            choice = np.array([policy(B[j], rng) for j in live])
        for ai in np.unique(choice):
            rows = live[choice == ai]
            a = acts[ai]
            post, probs = update(B[rows], np.asarray(model.transition(a), float),
                                 np.asarray(model.observation(a), float))
            cum = np.cumsum(probs, axis=1)
            u = rng.random(rows.size)[:, None] * cum[:, -1:]
            z = np.minimum((u >= cum).sum(axis=1), probs.shape[1] - 1)
            B[rows] = post[np.arange(rows.size), z]
    return B

