r"""States that no backed-up α-vector tells apart, found once per solve, so that exact VI prunes in
fewer dimensions.

Two states s, s' are *twins* when they leave alike: the same rows T[a, s, :] = T[a, s', :] for every
action, the same rewards R[s, a] = R[s', a], and the same entry of every belief-reward vector
(Γρ, also Γ_0 under ``terminal="rho"``). Then every α-vector of a backup has α(s) = α(s'):

.. math:: α^{a,z}(s) = γ \sum_{s'} T[a,s,s']\, O[a,s',z]\, α(s')

reads s only through T[a, s, :] (O is indexed by the *arriving* state, which is summed over), and
R and Γρ are equal there. So Γ_t for t ≥ 1 lives on the C classes of twins: exact VI keeps each
vector as α_L (one entry per class, α = α_L[labels]), projects it with the full rows
(α^{a,z}_L(c) = γ Σ_{s'} T[a, s_c, s'] O[a, s', z] α_L([s'])), and prunes in C dimensions.
Pruning is unchanged by this: b·α = (Pb)·α_L with (Pb)(c) = Σ_{s∈c} b(s), and P maps the simplex
Δ_S onto Δ_C, so every δ(α, Q) and every kept set is the same (each LP has C + 1 rows instead of
S + 1). Equality is exact (no tolerance). aloha-10max's 30 states are 10 classes of 3 twins
(the three states of each backlog level leave alike and differ only in what is observed on
arrival).
"""

from __future__ import annotations

import numpy as np

__all__ = ["twin_classes"]


def twin_classes(T, R, rho=None) -> tuple[np.ndarray, np.ndarray]:
    """(labels (S,), representatives (C,)): the class of each state (numbered in order of its first
    state) and the first state of each class, for the twin relation of the module docstring."""
    T, R = np.asarray(T, float), np.asarray(R, float)
    A, S, _ = T.shape
    parts = [R.reshape(S, -1), T.transpose(1, 0, 2).reshape(S, -1)]
    if rho is not None:
        parts.append(np.asarray(rho, float).T)
    _, first, inv = np.unique(np.concatenate(parts, axis=1), axis=0, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.intp)
    rank[np.argsort(first)] = np.arange(len(first))
    labels = rank[inv.ravel()]
    return labels, np.sort(first)
