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
from apverify.kernel import compile_model, is_sensor_model, normalize_posteriors
from solvers.backup_kernels import first_distinct_rows
from solvers.backup_model import padded_sensors

__all__ = ["EXPANSIONS", "belief_set", "reachable_beliefs", "simulated_beliefs"]

EXPANSIONS = ("reachable", "simulate", "fixed")


def _unique_rows(B: np.ndarray, decimals: int = 12) -> np.ndarray:
    """B without repeated rows (equal to ``decimals`` digits), first occurrences in order."""
    return B[first_distinct_rows(np.round(B, decimals))]


def reachable_beliefs(model, n: int, depth: int, seed=0, b0=None, counts: dict | None = None) -> np.ndarray:
    """b0 followed by distinct beliefs of random walks of uniformly random actions, at most n.

    Each walk has a depth uniform in 0..``depth`` (:func:`apverify.beliefs.sample_reachable`).
    ``counts``: a dict whose ``"multiply_adds"`` receives the walks' products (factored models:
    b T, S² per walk and step, and the joint-reading columns, Z·S per walk, slot and step), the
    work proxy that :mod:`apverify.resources`' estimate is checked against.
    """
    rng = as_rng(seed)
    b0 = np.asarray(model.initial_belief if b0 is None else b0, float)
    B = b0[None]
    sample = _sample_factored if _factored(model) else sample_reachable
    for _ in range(4):                           # top up after removing repeats
        if len(B) >= n:
            break
        extra = {"counts": counts} if sample is _sample_factored else {}
        more = sample(model, 2 * (n - len(B)), depth, seed=rng, b0=b0, **extra)
        B = _unique_rows(np.vstack([B, more]))
    return B[:n]


def _factored(model) -> bool:
    """A sensor-selection model with conditionally independent sensors, in floats."""
    return (is_sensor_model(model) and getattr(model, "joint_observation", None) is None
            and not getattr(model, "exact", False))


def _sample_factored(model, n: int, depth: int, seed=None, b0=None, counts: dict | None = None) -> np.ndarray:
    """:func:`apverify.beliefs.sample_reachable` for a factored model, all walks of a step at once.

    The same random stream and the same arithmetic: actions drawn as indices into
    ``model.action_list()`` (unranked, never listed), one uniform per walk in the order of the
    action groups, the joint-observation columns built sensor by sensor in sensor order (slots
    past a set's size are the identity sensor, whose padded readings have probability 0 and so
    never change the cumulative sums that pick z), b T per action group (one ``matmul`` call per
    group size and transition, the call sample_reachable makes per group): the beliefs are
    ``sample_reachable``'s, bit for bit (a test checks it). The arrays of a step are laid out
    (readings, states, walks), walks innermost, so that every elementwise product and the
    in-order sums over states run over long contiguous rows.
    """
    rng = as_rng(seed)
    k = compile_model(model)
    space, S = k.sensor_set_space(), k.n_states
    n_sets, T = len(space), k.movement_transitions()
    sensors = k.sensor_matrices()
    sizes = np.array([o.shape[1] for o in sensors] + [1])
    OS = padded_sensors(sensors, S)
    n_actions = n_sets * max(1, k.n_movements)
    nz = OS.shape[2]
    OZ = np.ascontiguousarray(OS.transpose(2, 1, 0))    # OZ[z, s, slot]
    start = np.asarray(model.initial_belief if b0 is None else b0, dtype=float)
    B = np.tile(start, (n, 1))
    steps = rng.integers(0, depth + 1, size=n)
    for t in range(depth):
        live = np.flatnonzero(steps > t)
        if live.size == 0:
            break
        choice = rng.integers(0, n_actions, size=live.size)
        order = np.argsort(choice, kind="stable")       # sample_reachable's group order
        rows, acts = live[order], choice[order]
        m = rows.size
        u = rng.random(m)
        move, i = np.divmod(acts, n_sets)
        slots, _ = space.unrank(i)
        P = _predict(B, rows, acts, move, T)
        PT = np.ascontiguousarray(P.T)                    # (S, m)
        O = None                                          # O[z, s, walk], joint readings z-major
        for j in range(slots.shape[1]):                   # 1·O_1 is O_1: the first factor as is
            X = OZ.take(slots[:, j], axis=2)              # (nz, S, m)
            O = X if O is None else (O[:, None] * X[None]).reshape(-1, S, m)
        U = PT[None] if O is None else np.multiply(O, PT, out=O)     # (Z, S, m), in place
        if counts is not None:
            counts["multiply_adds"] = counts.get("multiply_adds", 0) + m * S * S + U.size * slots.shape[1]
        probs = _sum_states(U)                            # Σ_s in order, as sample_reachable
        radix = nz ** np.arange(slots.shape[1] - 1, -1, -1)
        last = ((sizes[slots] - 1) * radix).sum(axis=1)     # the last real joint reading
        one = np.flatnonzero(last == 0)      # one joint reading (no sensor, or one-reading sensors):
        if one.size:                         # sample_reachable's rows are contiguous, summed pairwise
            probs[0, one] = np.ascontiguousarray(U[0].T[one]).sum(axis=-1)
        cum = np.cumsum(probs, axis=0)       # in order along the readings
        z = ((u * cum[-1])[None] >= cum).sum(axis=0)
        z = np.minimum(z, last)
        k = np.arange(m)
        B[rows] = normalize_posteriors(U[z, :, k], P, probs[z, k])[0]
    return B


def _sum_states(U: np.ndarray) -> np.ndarray:
    """Σ over the states (axis 1) of U (Z, S, walks), left to right as ``sample_reachable`` sums its
    (walks, Z, S) array along the strided state axis: a loop over a short axis, else the last
    column of ``cumsum`` (``np.add.reduce`` would sum pairwise when there is a single walk)."""
    if U.shape[1] > 64:
        return np.cumsum(U, axis=1)[:, -1]
    acc = U[:, 0].copy()
    for s in range(1, U.shape[1]):
        acc += U[:, s]
    return acc


def _predict(B, rows, acts, move, T) -> np.ndarray:
    """b T for the walks ``rows`` (sorted by action ``acts``), as sample_reachable computes it: one
    (walks of the group, S)·(S, S) product per action group — here one stacked ``matmul`` per
    group size and transition, which makes that same product for each group."""
    m = rows.size
    P = np.empty((m, B.shape[1]))
    cuts = np.flatnonzero(acts[1:] != acts[:-1]) + 1
    starts = np.concatenate(([0], cuts))
    size = np.diff(np.concatenate((starts, [m])))
    key = size * len(T) + move[starts]
    for kk in np.flatnonzero(np.bincount(key)).tolist():          # the distinct keys, in order
        sz, g = divmod(kk, len(T))
        first = starts[key == kk]
        idx = first[:, None] + np.arange(sz)                # (groups, sz) positions in rows
        P[idx] = np.matmul(B[rows[idx]], T[g])
    return P


def simulated_beliefs(model, n: int, seed=0, b0=None, max_actions: int = 64) -> np.ndarray:
    """Pineau, Gordon & Thrun (2003), stochastic simulation with explorative action (SSEA).

    From B = {b0}, each round simulates from every b ∈ B one step for each action a
    (s ~ b, s' ~ T_a(s, ·), z ~ O_a(s', ·)) and adds the successor b^{a,z} farthest from B in
    L1 distance (when it is new), until |B| ≥ n; rounds at most double |B|. With more than
    ``max_actions`` actions a seeded random subset of that size is tried per round.
    """
    rng = as_rng(seed)
    n_acts = model.n_actions if hasattr(model, "n_actions") else len(model.action_list())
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
               beliefs=None, max_actions: int = 64, counts: dict | None = None) -> np.ndarray:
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
        return reachable_beliefs(model, n, max(horizon - 1, 1), seed, counts=counts)
    if expansion == "simulate":
        return simulated_beliefs(model, n, seed, max_actions=max_actions)
    raise ValueError(f"expansion: expected one of {', '.join(EXPANSIONS)}, found {expansion!r}")
