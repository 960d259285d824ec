"""Result types shared by every solver, so that any two solvers can be compared by one function.

* :class:`AlphaVectorPolicy` — a PWLC value function V(b) = max_i b·α_i with the action of each
  vector (POMDPs.jl's ``AlphaVectorPolicy``).
* :class:`ValueTable` — values of V_t at a set of beliefs, for t = 0..h.
* :class:`QTable` — Q_t(b, 𝔞) at a set of beliefs for *every* subset 𝔞 of the ground set,
  indexed by bitmask (bit i set ⇔ element i in 𝔞), with the feasible actions marked.
* :class:`SolveResult` — what ``solver.solve(model)`` returns: policies and/or tables per
  horizon, the solver's parameters, statistics and the seed.

A solver is an object whose constructor stores parameters and whose ``solve(model)`` does the
work (``STYLE.md``); :func:`compare_values` compares two results at the same beliefs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Sequence

import numpy as np

from apverify.conventions import first_max
from apverify.policy import AlphaVectorPolicy
from apverify.setfun import mask_to_set, set_to_mask

__all__ = ["AlphaVectorPolicy", "ValueTable", "QTable", "SolveResult", "compare_values",
           "mask_of", "subset_of", "to_jsonable"]


mask_of = set_to_mask      # bitmask of a set of element indices
subset_of = mask_to_set    # sorted tuple of the elements of a bitmask


@dataclass
class ValueTable:
    """V_t at fixed beliefs: ``values[t][i]`` = V_t(beliefs[i]), t = 0..h."""

    beliefs: np.ndarray
    values: list[np.ndarray]
    label: str = ""

    @property
    def horizon(self) -> int:
        return len(self.values) - 1

    def at(self, t: int) -> np.ndarray:
        return self.values[t]


@dataclass
class QTable:
    """Q_t(b, 𝔞) for every subset 𝔞 of a ground set of ``n_elements`` elements.

    ``values[i, m]`` is Q at belief ``beliefs[i]`` for the subset with bitmask ``m``;
    ``feasible[m]`` marks the model's actions. Subsets that are not actions still have a value
    (the one-step lookahead with that set of sensors), which the lattice checks need.
    """

    beliefs: np.ndarray
    values: np.ndarray
    n_elements: int
    horizon: int
    feasible: np.ndarray
    label: str = ""

    def q(self, i: int, subset: Sequence[int]) -> float:
        return float(self.values[i, mask_of(subset)])

    def best_feasible(self, i: int) -> tuple[tuple[int, ...], float]:
        """The feasible subset of largest Q at belief i; ties (:mod:`apverify.conventions`) to the
        lowest bitmask."""
        vals = np.where(self.feasible, self.values[i], -np.inf)
        m = int(first_max(vals))
        return subset_of(m), float(vals[m])


@dataclass
class SolveResult:
    """The outcome of ``solver.solve(model)``.

    Attributes
    ----------
    solver : str
        Registered solver name.
    params : dict
        The solver's parameters (horizon, maximizer, tolerances, ...).
    policies : list of AlphaVectorPolicy
        ``policies[t]`` represents V_t for t = 0..h when the solver produces vectors (empty
        otherwise).
    tables : dict
        Named :class:`ValueTable`/:class:`QTable` objects (e.g. ``"V*"``, ``"VG"``).
    stats : dict
        Timings, counts (vectors, backups, candidate evaluations), per horizon where relevant.
    seed : int or None
    """

    solver: str
    params: dict
    policies: list[AlphaVectorPolicy] = field(default_factory=list)
    tables: dict[str, Any] = field(default_factory=dict)
    stats: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    value_fn: Any = None

    @property
    def horizon(self) -> int:
        return int(self.params.get("horizon", len(self.policies) - 1))

    def value(self, b, t: int | None = None) -> float:
        """V_t(b) (t = the solved horizon by default)."""
        t = self.horizon if t is None else t
        if self.policies:
            return self.policies[t].value(b)
        if self.value_fn is not None:
            return float(self.value_fn(np.asarray(b), t))
        raise ValueError(f"{self.solver} result holds no value function for arbitrary beliefs")

    def values(self, B, t: int | None = None) -> np.ndarray:
        B = np.atleast_2d(np.asarray(B))
        t = self.horizon if t is None else t
        if self.policies:
            return self.policies[t].values(B)
        return np.array([self.value(b, t) for b in B])


def compare_values(a: SolveResult, b: SolveResult, beliefs, t: int | None = None,
                   atol: float = 1e-9) -> dict:
    """Compare V_t of two results at ``beliefs``.

    Returns a dict with ``max_abs_diff``, the belief index where it occurs, both values there,
    and ``agree`` (max_abs_diff <= atol).
    """
    B = np.atleast_2d(np.asarray(beliefs, float))
    va, vb = a.values(B, t), b.values(B, t)
    diff = np.abs(va - vb)
    i = int(np.argmax(diff))
    return {"max_abs_diff": float(diff[i]), "at": i, "belief": B[i].tolist(),
            "values": (float(va[i]), float(vb[i])), "agree": bool(diff[i] <= atol),
            "solvers": (a.solver, b.solver), "atol": atol}


def to_jsonable(obj):
    """Convert numpy scalars/arrays, Fractions, tuples and non-finite floats for ``json.dumps``."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Fraction):
        return str(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else str(f)
    return obj
