r"""What a maximizer of a point-based backup is given and gives back (``solvers.backup``).

A maximizer is an object with ``name`` and ``select(ctx) -> Selection``: for every belief (or
unit of beliefs) of ``ctx`` it picks a feasible action — a sensor set that the budget rule (and,
with movements, the partition matroid "at most K sensors, exactly one movement") admits — and
returns the posteriors of the picks for the back-projection. ``Exhaustive`` (``solvers.backup``),
``Greedy`` and ``LazyGreedy`` (``solvers.greedy_backup``) implement it; a user's maximizer may be
passed to :func:`solvers.backup.pbvi_backup` and :class:`solvers.pbvi.PBVISolver` the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Protocol, runtime_checkable

import numpy as np

from solvers.backup_model import BackupModel

__all__ = ["BackupContext", "Selection", "Maximizer"]


@dataclass
class BackupContext:
    r"""One backup's inputs, shared by every maximizer.

    Attributes
    ----------
    bm : BackupModel
    B : ndarray (nB, S)
    Bp : ndarray (groups, nB, S)
        b' = b T_g for every transition g (read-only, like ``Rb`` and ``r``: kept by the
        BackupModel across the backups of one belief set).
    Gamma, M : ndarray
        Γ_{t−1} and its column-wise max (the closed form of single-state posteriors).
    Rb : ndarray (nB, |Γρ|)
        b·α for every reward vector (a column of zeros without Γρ); ``r`` its row max ρ̃(b).
    naive : bool
        Joint actions (𝔞, a_p): the future term is recomputed for every a_p.
    R_state : ndarray (nB, A) or None
        b·R(·, a) of a state-reward POMDP.
    gamma : float
    units : ndarray (nB,) or None
        Sorted unit ids (beliefs of a unit share one action chosen for the sum of their Q).
    rtol : float
        The relative tie tolerance (:func:`apverify.conventions.first_max`).
    stats : dict
        Counters the maximizer adds to (``candidate_evaluations``, ``branches``, ...).
    """

    bm: BackupModel
    B: np.ndarray
    Bp: np.ndarray
    Gamma: np.ndarray
    M: np.ndarray
    Rb: np.ndarray
    r: np.ndarray
    naive: bool
    R_state: np.ndarray | None
    gamma: float
    units: np.ndarray | None
    rtol: float
    stats: dict

    @property
    def n_beliefs(self) -> int:
        return self.B.shape[0]

    def q(self, b, future: Callable[[], np.ndarray]) -> np.ndarray:
        """Q(b, ·) = ρ̃(b) + γ F from ``future()`` = F, of shape (len(b),) or (len(b), candidates)
        (called once, or once per a_p when naive: joint actions recompute the future term)."""
        if not self.naive:
            F = future()
            return (self.r[b] if F.ndim == 1 else self.r[b][:, None]) + self.gamma * F
        q = None
        for p in range(self.Rb.shape[1]):
            F = future()
            qp = (self.Rb[b, p] if F.ndim == 1 else self.Rb[b, p][:, None]) + self.gamma * F
            q = qp if q is None else np.fmax(q, qp)
        return q


@dataclass
class Selection:
    """A maximizer's picks: ``groups`` yields (beliefs, U (n, Z, S), O rows, transition) for the
    back-projection; ``actions`` names each belief's pick; ``choice`` is the candidate index of each
    (exhaustive; None for element-wise maximizers); ``rows_sparse`` whether U may hold
    single-state rows."""

    groups: Iterable
    actions: list
    choice: np.ndarray | None
    rows_sparse: bool


@runtime_checkable
class Maximizer(Protocol):
    """The argmax over feasible actions inside a backup."""

    name: str

    def select(self, ctx: BackupContext) -> Selection: ...
