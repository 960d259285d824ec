r"""Instance generators for the claim checks (registered as generator specs on import).

``parity`` — :func:`parity_dynamics`: a counterexample to Theorem 5 with *conditionally
independent* (even noiseless) sensors. The state is two bits (u, v); sensor 0 reads u and sensor 1
reads v of the state after the transition. The transition maps (u, v) to (u ⊕ v, r) with a fresh
fair bit r, so the uniform belief stays uniform. One step ahead, each sensor alone says nothing about
the *next* state's first bit u ⊕ v, both together determine it: the second-step entropy term of
:math:`Q_2` is supermodular, and with budget K = 1 at the next step it is not washed out. At the
uniform belief, with γ = 0.9,

.. math:: Q^*_2(b, \{0, 1\}) - Q^*_2(b, \{1\}) - [Q^*_2(b, \{0\}) - Q^*_2(b, \emptyset)]
          = \gamma^2 \ln 2 \approx 0.5614 > 0.

Specs are available once :mod:`proofs_checks` is imported, which ``apverify check`` does before it
loads the model (``apverify check thm5-submodular parity:k=1``).
"""

from __future__ import annotations

import numpy as np

from apverify.errors import UsageError
from apverify.model import ActivePerceptionPOMDP
from apverify.problems import GENERATORS, register_generator

__all__ = ["parity_dynamics"]


def parity_dynamics(noise: float = 0.0, k: int = 1, discount: float = 0.9, mode: str = "at_most",
                    refresh: float = 0.5) -> ActivePerceptionPOMDP:
    """Two-bit state (u, v) → (u ⊕ v, r); sensor 0 reads u, sensor 1 reads v (module docstring).

    Parameters
    ----------
    noise : float
        Each sensor reports the wrong bit with this probability (still conditionally independent).
    k : int
        Budget K (1 or 2); with K = 2 the next step observes everything and the violation vanishes.
    discount : float
        γ.
    refresh : float
        Pr(r = 1) for the fresh bit (0.5 keeps the uniform belief stationary).
    """
    if not 0.0 <= noise <= 1.0 or not 0.0 <= refresh <= 1.0:
        raise UsageError("parity: noise and refresh must be probabilities in [0, 1]")
    if not 0 <= k <= 2:
        raise UsageError(f"parity: k must be 0, 1 or 2, found {k}")
    T = np.zeros((4, 4))
    for u in (0, 1):
        for v in (0, 1):
            x = u ^ v
            T[2 * u + v, 2 * x + 1] += refresh
            T[2 * u + v, 2 * x] += 1.0 - refresh
    bits = np.array([[0, 0], [0, 1], [1, 0], [1, 1]])
    sensors = []
    for i in (0, 1):
        right = np.eye(2)[bits[:, i]]
        sensors.append((1 - noise) * right + noise * right[:, ::-1])
    return ActivePerceptionPOMDP(T, sensors, budget=k, budget_mode=mode, discount=discount,
                                 states=["u0v0", "u0v1", "u1v0", "u1v1"], sensor_names=["read-u", "read-v"],
                                 name=f"parity:noise={noise},k={k},discount={discount}")


if "parity" not in GENERATORS:
    register_generator("parity", parity_dynamics)
