"""Belief rewards ρ(b) (paper Section 4).

A :class:`BeliefReward` has a value and a gradient, both vectorised over any leading axes of a
belief array ``B[..., S]``. Logarithms are natural and ``0 ln 0 = 0``.

* :class:`NegativeEntropy` — ρ(b) = Σ_s b(s) ln b(s) (+ an optional constant ``offset``; the
  paper's Theorem 6 uses ``log(1/|S|)``).
* :class:`PWLCReward` — ρ(b) = max_{α ∈ Γρ} b·α (a ρPOMDP's piecewise-linear convex reward,
  e.g. tangents of −H, or the paper's unit vectors α_i(s) = [s = i]).

Rewards serialise to JSON objects with a ``"kind"`` key; :func:`reward_from_json` dispatches on
it through :data:`REWARD_KINDS`, to which other modules add their kinds.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from fractions import Fraction
from typing import Callable

import numpy as np

__all__ = [
    "BeliefReward",
    "NegativeEntropy",
    "PWLCReward",
    "REWARD_KINDS",
    "register_reward_kind",
    "reward_from_json",
]


class BeliefReward(ABC):
    """A reward on beliefs ρ : Δ(S) → ℝ."""

    #: The JSON ``kind`` of this reward.
    kind: str = ""
    #: Whether ρ is piecewise-linear and convex (a finite max of linear functions).
    is_pwlc: bool = False

    @abstractmethod
    def value(self, B) -> np.ndarray:
        """ρ at each belief of ``B[..., S]``; returns shape ``B.shape[:-1]``."""

    def gradient(self, B) -> np.ndarray:
        """∇ρ at each belief, shape ``B.shape`` (a subgradient where ρ is not differentiable)."""
        raise NotImplementedError(f"{type(self).__name__} has no gradient")

    @abstractmethod
    def to_json(self) -> dict:
        """A JSON object with ``"kind"`` that :func:`reward_from_json` reads back."""

    def __call__(self, b):
        return self.value(b)


class NegativeEntropy(BeliefReward):
    """ρ(b) = Σ_s b(s) ln b(s) + offset, with 0 ln 0 = 0 (natural logarithm).

    The gradient is ∇ρ(b)_s = ln b(s) + 1; on the simplex the constant 1 cancels, so the tangent
    of ρ at c is the vector α_c(s) = ln c(s) (``DESIGN.md`` §2). It is −∞ where b(s) = 0.
    """

    kind = "neg-entropy"
    is_pwlc = False

    def __init__(self, offset: float = 0.0):
        self.offset = float(offset)

    def value(self, B) -> np.ndarray:
        B = np.asarray(B, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            terms = np.where(B > 0, B * np.log(np.where(B > 0, B, 1.0)), 0.0)
        return terms.sum(axis=-1) + self.offset

    def gradient(self, B) -> np.ndarray:
        B = np.asarray(B, dtype=float)
        with np.errstate(divide="ignore"):
            return np.log(B) + 1.0

    def to_json(self) -> dict:
        return {"kind": self.kind, "offset": self.offset}

    def __eq__(self, other):
        return isinstance(other, NegativeEntropy) and other.offset == self.offset

    def __repr__(self):
        return "NegativeEntropy()" if not self.offset else f"NegativeEntropy(offset={self.offset})"


class PWLCReward(BeliefReward):
    """ρ(b) = max_{α ∈ Γρ} Σ_s b(s) α(s).

    Parameters
    ----------
    vectors : array_like, shape (m, S)
        Γρ. ``Fraction`` entries are kept (``dtype=object``) for exact evaluation.
    points : array_like, shape (m, S), optional
        Beliefs at which each vector was made (a tangent point), for reports.
    """

    kind = "pwlc"
    is_pwlc = True

    def __init__(self, vectors, points=None):
        V = np.asarray(vectors)
        if V.dtype != object:
            V = V.astype(float)
        if V.ndim != 2 or V.shape[0] == 0:
            raise ValueError(f"PWLCReward.vectors: expected shape (m, S) with m >= 1, found {V.shape}")
        if V.dtype != object and not np.all(np.isfinite(V)):
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(V))[0])
            raise ValueError(f"PWLCReward.vectors[{bad[0]}, {bad[1]}]: expected a finite number, found {V[bad]}")
        self.vectors = V
        self.points = None if points is None else np.asarray(points, dtype=float)

    @property
    def n_vectors(self) -> int:
        return self.vectors.shape[0]

    def value(self, B) -> np.ndarray:
        B = np.asarray(B)
        if B.dtype == object or self.vectors.dtype == object:
            vals = B @ self.vectors.T
            return np.max(vals, axis=-1) if vals.ndim else vals
        return (np.asarray(B, float) @ self.vectors.T).max(axis=-1)

    def argmax(self, B) -> np.ndarray:
        """Index of the maximising vector at each belief (ties to the lowest index)."""
        return np.argmax(np.asarray(B) @ self.vectors.T, axis=-1)

    def gradient(self, B) -> np.ndarray:
        return self.vectors[self.argmax(B)]

    def to_json(self) -> dict:
        out = {"kind": self.kind, "vectors": _to_jsonable(self.vectors)}
        if self.points is not None:
            out["points"] = self.points.tolist()
        return out

    def __eq__(self, other):
        return (isinstance(other, PWLCReward) and other.vectors.shape == self.vectors.shape
                and bool(np.all(other.vectors == self.vectors)))

    def __repr__(self):
        return f"PWLCReward({self.n_vectors} vectors over {self.vectors.shape[1]} states)"


def _to_jsonable(arr: np.ndarray):
    if arr.dtype == object:
        return [[str(v) if isinstance(v, Fraction) else v for v in row] for row in arr.tolist()]
    return arr.tolist()


def _pwlc_from_json(d: dict) -> PWLCReward:
    vectors = d["vectors"]
    if any(isinstance(v, str) for row in vectors for v in row):
        vectors = np.array([[Fraction(v) for v in row] for row in vectors], dtype=object)
    return PWLCReward(vectors, d.get("points"))


#: JSON ``kind`` → constructor from the JSON object.
REWARD_KINDS: dict[str, Callable[[dict], BeliefReward]] = {
    NegativeEntropy.kind: lambda d: NegativeEntropy(d.get("offset", 0.0)),
    PWLCReward.kind: _pwlc_from_json,
}


def register_reward_kind(kind: str, from_json: Callable[[dict], BeliefReward]) -> None:
    """Make :func:`reward_from_json` read objects of ``kind`` with ``from_json``."""
    REWARD_KINDS[kind] = from_json


def reward_from_json(d: dict) -> BeliefReward:
    """Read a reward written by :meth:`BeliefReward.to_json`."""
    if not isinstance(d, dict) or "kind" not in d:
        raise ValueError(f"belief reward: expected an object with 'kind', found {d!r}")
    try:
        make = REWARD_KINDS[d["kind"]]
    except KeyError:
        raise ValueError(f"belief reward: unknown kind {d['kind']!r}; known: {sorted(REWARD_KINDS)}") from None
    return make(d)
