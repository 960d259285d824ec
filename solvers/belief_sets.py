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

from apverify.beliefs import as_rng, sample_reachable, update

__all__ = ["EXPANSIONS", "belief_set", "reachable_beliefs", "simulated_beliefs"]

EXPANSIONS = ("reachable", "simulate", "fixed")


def _unique_rows(B: np.ndarray, decimals: int = 12) -> np.ndarray:
    """B without repeated rows (equal to ``decimals`` digits), first occurrences in order."""
    _, first = np.unique(np.round(B, decimals), axis=0, return_index=True)
    return B[np.sort(first)]


def reachable_beliefs(model, n: int, depth: int, seed=0, b0=None) -> np.ndarray:
    """b0 followed by distinct beliefs of random walks of uniformly random actions, at most n.

    Each walk has a depth uniform in 0..``depth`` (:func:`apverify.beliefs.sample_reachable`).
    """
    rng = as_rng(seed)
    b0 = np.asarray(model.initial_belief if b0 is None else b0, float)
    B = b0[None]
    for _ in range(4):                           # top up after removing repeats
        if len(B) >= n:
            break
        more = sample_reachable(model, 2 * (n - len(B)), depth, seed=rng, b0=b0)
        B = _unique_rows(np.vstack([B, more]))
    return B[:n]


def simulated_beliefs(model, n: int, seed=0, b0=None, max_actions: int = 64) -> np.ndarray:
    """Pineau, Gordon & Thrun (2003), stochastic simulation with explorative action (SSEA).

    From B = {b0}, each round simulates from every b ∈ B one step for each action a
    (s ~ b, s' ~ T_a(s, ·), z ~ O_a(s', ·)) and adds the successor b^{a,z} farthest from B in
    L1 distance (when it is new), until |B| ≥ n; rounds at most double |B|. With more than
    ``max_actions`` actions a seeded random subset of that size is tried per round.
    """
    rng = as_rng(seed)
    acts = model.action_list()
    B = np.asarray(model.initial_belief if b0 is None else b0, float)[None]
    while len(B) < n:
        pick = (np.arange(len(acts)) if len(acts) <= max_actions
                else np.sort(rng.choice(len(acts), max_actions, replace=False)))
        best_d = np.full(len(B), -1.0)
        best_b = np.zeros_like(B)
        for ai in pick:
            a = acts[ai]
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
