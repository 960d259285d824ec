r"""Belief sets for point-based value iteration.

* :func:`reachable_beliefs` — b0 and beliefs of random walks of uniformly random actions
  (:func:`apverify.beliefs.sample_reachable`);
* :func:`simulated_beliefs` — Pineau, Gordon & Thrun's (2003) stochastic simulation with
  explorative action (SSEA);
* :func:`belief_set` — dispatch on the strategy name, or validate a fixed user set.

Every random function takes ``seed`` (int or ``numpy.random.Generator``). b0 is the first row.
"""

from __future__ import annotations

import numpy as np
import numpy.random  # noqa: F401  (numpy imports it lazily: at import time here, not inside a timed solve)

from apverify.beliefs import as_rng, sample_reachable, update
from apverify.model import ActivePerceptionPOMDP
from solvers.backup_kernels import first_distinct_rows
from solvers.backup_model import padded_sensors

__all__ = ["EXPANSIONS", "belief_set", "reachable_beliefs", "simulated_beliefs"]

EXPANSIONS = ("reachable", "simulate", "fixed")


def _unique_rows(B: np.ndarray, decimals: int = 12) -> np.ndarray:
    """B without repeated rows (equal to ``decimals`` digits), first occurrences in order."""
    return B[first_distinct_rows(np.round(B, decimals))]


def reachable_beliefs(model, n: int, depth: int, seed=0, b0=None) -> np.ndarray:
    """b0 followed by distinct beliefs of random walks of uniformly random actions, at most n.

    Each walk has a depth uniform in 0..``depth`` (:func:`apverify.beliefs.sample_reachable`).
    """
    rng = as_rng(seed)
    b0 = np.asarray(model.initial_belief if b0 is None else b0, float)
    B = b0[None]
    sample = _sample_factored if _factored(model) else sample_reachable
    for _ in range(4):                           # top up after removing repeats
        if len(B) >= n:
            break
        more = sample(model, 2 * (n - len(B)), depth, seed=rng, b0=b0)
        B = _unique_rows(np.vstack([B, more]))
    return B[:n]


def _factored(model) -> bool:
    """An active-perception model with conditionally independent sensors, in floats."""
    return (isinstance(model, ActivePerceptionPOMDP) and model.joint_observation is None
            and not model.exact)


def _sample_factored(model, n: int, depth: int, seed=None, b0=None) -> np.ndarray:
    """:func:`apverify.beliefs.sample_reachable` for a factored model, all walks of a step at once.

    The same random stream and the same arithmetic: actions drawn as indices into
    ``model.action_list()`` (unranked, never listed), one uniform per walk in the order of the
    action groups, the joint-observation columns built sensor by sensor in sensor order (slots
    past a set's size are the identity sensor, whose padded readings have probability 0 and so
    never change the cumulative sums that pick z), b T per action group: the beliefs are
    ``sample_reachable``'s, bit for bit (a test checks it).
    """
    rng = as_rng(seed)
    space, S = model.sensor_set_space(), model.n_states
    n_sets, T = len(space), np.asarray(model.T, float)
    sizes = np.array(model.sensor_sizes + [1])
    OS = padded_sensors(model)
    nz = OS.shape[2]
    OST = np.ascontiguousarray(OS.transpose(0, 2, 1))
    start = np.asarray(model.initial_belief if b0 is None else b0, dtype=float)
    B = np.tile(start, (n, 1))
    steps = rng.integers(0, depth + 1, size=n)
    for t in range(depth):
        live = np.flatnonzero(steps > t)
        if live.size == 0:
            break
        choice = rng.integers(0, model.n_actions, size=live.size)
        order = np.argsort(choice, kind="stable")       # sample_reachable's group order
        rows, acts = live[order], choice[order]
        u = rng.random(rows.size)
        move, i = np.divmod(acts, n_sets)
        slots, ksize = space.unrank(i)
        P = np.empty((rows.size, S))
        cuts = np.flatnonzero(np.diff(acts)) + 1          # b T per action group, as sample_reachable
        starts, ends = np.r_[0, cuts], np.r_[cuts, rows.size]
        one = starts[ends - starts == 1]                  # groups of one walk: a stack of (1, S)·(S, S)
        for g in range(len(T)):                           # products, the same call per row as alone
            r = one if len(T) == 1 else one[move[one] == g]
            if r.size:
                P[r] = np.matmul(B[rows[r]][:, None, :], T[g])[:, 0]
        for a, b in zip(starts[ends - starts > 1].tolist(), ends[ends - starts > 1].tolist()):
            P[a:b] = B[rows[a:b]] @ T[move[a]]
        O = np.ones((rows.size, 1, S))                    # O[b, z, s], joint readings z-major
        for j in range(slots.shape[1]):
            O = (O[:, :, None, :] * OST[slots[:, j]][:, None, :, :]).reshape(rows.size, -1, S)
        U = P[:, None, :] * O
        probs = _sum_in_order(U)                          # summed in order, as sample_reachable
        radix = nz ** np.arange(slots.shape[1] - 1, -1, -1)
        last = ((sizes[slots] - 1) * radix).sum(axis=1)     # the last real joint reading
        one = np.flatnonzero(last == 0)      # one joint reading (no sensor, or one-reading sensors):
        probs[one, 0] = U[one, 0].sum(axis=-1)   # sample_reachable's rows are contiguous, summed
        cum = np.cumsum(probs, axis=1)           # pairwise (others: in order)
        z = ((u[:, None] * cum[:, -1:]) >= cum).sum(axis=1)
        z = np.minimum(z, last)
        k = np.arange(rows.size)
        p = probs[k, z]
        safe = np.where(p > 0, p, 1.0)
        B[rows] = np.where((p > 0)[:, None], U[k, z] / safe[:, None], P)
    return B


def _sum_in_order(U: np.ndarray) -> np.ndarray:
    """Σ over the last axis of U (n, Z, S) as the former (n, S, Z) layout summed it: left to right
    (numpy's order along a strided axis, as in ``sample_reachable``) — a loop over a short axis,
    else the last column of ``cumsum`` —, and pairwise when Z = 1 (then the axis was contiguous)."""
    if U.shape[1] == 1:
        return U.sum(axis=-1)
    if U.shape[-1] > 64:
        return np.cumsum(U, axis=-1)[..., -1]
    acc = U[..., 0].copy()
    for s in range(1, U.shape[-1]):
        acc += U[..., s]
    return acc


def simulated_beliefs(model, n: int, seed=0, b0=None, max_actions: int = 64) -> np.ndarray:
    """Pineau, Gordon & Thrun (2003), stochastic simulation with explorative action (SSEA).

    From B = {b0}, each round simulates from every b ∈ B one step for each action a
    (s ~ b, s' ~ T_a(s, ·), z ~ O_a(s', ·)) and adds the successor b^{a,z} farthest from B in
    L1 distance (when it is new), until |B| ≥ n; rounds at most double |B|. With more than
    ``max_actions`` actions a seeded random subset of that size is tried per round.
    """
    rng = as_rng(seed)
    n_acts = model.n_actions
    action = model.action_at if hasattr(model, "action_at") else model.action_list().__getitem__
    B = np.asarray(model.initial_belief if b0 is None else b0, float)[None]
    while len(B) < n:
        pick = (np.arange(n_acts) if n_acts <= max_actions
                else np.sort(rng.choice(n_acts, max_actions, replace=False)))
        best_d = np.full(len(B), -1.0)
        best_b = np.zeros_like(B)
        for ai in pick:
            a = action(int(ai))
            T = np.asarray(model.transition(a), float)
            O = np.asarray(model.observation(a), float)
            s = _sample_rows(B, rng)
            s2 = _sample_rows(T[s], rng)
            z = _sample_rows(O[s2], rng)
            post, _ = update(B, T, O)
            succ = post[np.arange(len(B)), z]
            d = np.abs(succ[:, None, :] - B[None, :, :]).sum(axis=2).min(axis=1)
            better = d > best_d
            best_d[better], best_b[better] = d[better], succ[better]
        new = best_b[best_d > 1e-12]
        if len(new) == 0:
            break
        B = _unique_rows(np.vstack([B, new[np.argsort(-best_d[best_d > 1e-12], kind="stable")]]))
    return B[:n]


def _sample_rows(P: np.ndarray, rng) -> np.ndarray:
    """One index per row of the row-stochastic matrix P."""
    cum = np.cumsum(P, axis=1)
    u = rng.random(len(P))[:, None] * cum[:, -1:]
    return np.minimum((u >= cum).sum(axis=1), P.shape[1] - 1)


def belief_set(model, expansion: str = "reachable", n: int = 100, horizon: int = 3, seed=0,
               beliefs=None, max_actions: int = 64) -> np.ndarray:
    """The belief set B of a PBVI run (module docstring); b0 is always its first row."""
    if expansion == "fixed" or beliefs is not None:
        if beliefs is None:
            raise ValueError("expansion='fixed' needs beliefs= (an (n, S) array)")
        B = np.atleast_2d(np.asarray(beliefs, float))
        S = model.n_states
        if B.ndim != 2 or B.shape[1] != S or np.any(B < 0) or np.any(np.abs(B.sum(1) - 1) > 1e-6):
            raise ValueError(f"beliefs: expected distributions of shape (n, {S}), found shape {B.shape}")
        return B
    if expansion == "reachable":
        return reachable_beliefs(model, n, max(horizon - 1, 1), seed)
    if expansion == "simulate":
        return simulated_beliefs(model, n, seed, max_actions=max_actions)
    raise ValueError(f"expansion: expected one of {', '.join(EXPANSIONS)}, found {expansion!r}")
