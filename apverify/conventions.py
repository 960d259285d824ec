"""Conventions every solver, check and command shares, defined once.

Tie-breaking
------------
Greedy maximization is Algorithm 1 of the paper with ties to the lowest index, so results are
deterministic. In floating point two scores that are equal in exact arithmetic (e.g. the cameras of a
symmetric ring at the uniform belief) differ by rounding noise; they count as tied when

    q_i ≥ max_j q_j − TIE_RTOL · max(1, |max_j q_j|),

and then the lowest index among the tied wins. ``TIE_RTOL = 1e-9`` sits far above the rounding noise
of the sums apverify forms (a few ulps times the number of terms, ~1e-13 relative for the trees and
backups here) and far below the gaps that decide anything reported (the checks' tolerances are 1e-7 or
larger). In exact (Fraction) arithmetic the tolerance is zero.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TIE_RTOL", "tie_tolerance", "first_max"]

#: Relative tolerance under which two floating-point scores tie (the lower index then wins).
TIE_RTOL = 1e-9


def tie_tolerance(top, rtol: float = TIE_RTOL):
    """Absolute tie tolerance ``rtol · max(1, |top|)`` for a maximum ``top`` (array or scalar).

    Non-finite maxima (−inf for an all-infeasible row, NaN) get tolerance 0.
    """
    top = np.asarray(top, dtype=float)
    finite = np.where(np.isfinite(top), np.abs(top), 0.0)
    return rtol * np.maximum(1.0, finite)


def first_max(scores, axis: int = -1, rtol: float = TIE_RTOL) -> np.ndarray:
    """Index of the first score within the tie tolerance of the maximum along ``axis``.

    NaN never wins (it is read as −inf). For a 1-D input the result is a 0-d integer array.
    """
    q = np.asarray(scores, dtype=float)
    q = np.where(np.isnan(q), -np.inf, q)
    top = q.max(axis=axis, keepdims=True)
    return np.argmax(q >= top - tie_tolerance(top, rtol), axis=axis)
