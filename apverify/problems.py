"""Built-in model generators and generator specs (``ring:cells=5,k=2,p=0.7``).

A *spec* is ``NAME`` or ``NAME:key=value,key=value``; :func:`from_spec` builds the model and
:data:`GENERATORS` lists the names. Every generator's keyword arguments are the spec's keys, with
the types of their defaults.
"""

from __future__ import annotations

import inspect
from typing import Callable

import numpy as np

from apverify.errors import UsageError
from apverify.keyvalue import did_you_mean, parse_assignments
from apverify.model import ActivePerceptionPOMDP

__all__ = ["ring_tracking", "random_active_perception", "xor_sensors", "parity_dynamics", "GENERATORS",
           "GENERATOR_MINIMUMS", "register_generator", "from_spec", "parse_spec", "is_spec"]


def ring_tracking(cells: int = 5, k: int = 2, p: float = 0.7, stay: float = 0.7,
                  false_positive: float = 0.0, mode: str = "at_most", discount: float = 0.99,
                  offset: float = 0.0, reward: str = "entropy", exact: bool = False) -> ActivePerceptionPOMDP:
    """The person-tracking problem of the paper's Section 7 (Figure 3), on a ring.

    A person walks on ``cells`` cells arranged in a ring. Each step she stays with probability
    ``stay`` or moves to one of the two neighbouring cells with probability ``(1 - stay) / 2``
    each (with 2 cells, the one neighbour gets ``1 - stay``; with 1 cell she stays). Camera ``i``
    watches cell ``i`` and reports ``detect`` / ``no-detect``: it detects the person in its
    cell with probability ``p`` and reports a false detection with probability
    ``false_positive`` when she is elsewhere. ``k`` cameras may be on at a time (the budget K,
    ``mode`` ``at_most`` or ``exactly``); γ = ``discount`` (the paper: 0.99); the reward is
    ρ = −H (``offset`` adds a constant, e.g. Theorem 6's shift). The initial belief is uniform.

    Parameters
    ----------
    cells : int
        N = |S|, number of cells and of cameras (>= 1).
    k : int
        Budget K (0 <= K <= N).
    p : float
        Detection probability Pr(detect | person in the camera's cell).
    stay : float
        Pr(stay in the same cell); the paper uses 0.9, 0.7 and 0.5.
    false_positive : float
        Pr(detect | person in another cell).
    reward : {"entropy", "max"}
        ρ = −H + offset (the paper), or the PWLC ρ(b) = max_s b(s) + offset (Γρ = the unit
        vectors: the probability of guessing the cell; ``ring:reward=max``).
    exact : bool
        Every number a ``Fraction``, floats read as the decimals they print as (0.7 → 7/10):
        the rational ring the exact tree values without rounding (``ring:reward=max,exact=1``;
        needs ``reward="max"``: −H is not rational). Equal to the float ring to float precision.
    """
    from apverify.rewards import NegativeEntropy, PWLCReward

    if cells < 1:
        raise UsageError(f"ring: cells must be >= 1, found {cells}")
    for key, val in (("p", p), ("stay", stay), ("false_positive", false_positive)):
        if not 0.0 <= val <= 1.0:
            raise UsageError(f"ring: {key} must be a probability in [0, 1], found {val}")
    if reward not in ("entropy", "max"):
        raise UsageError(f"ring: reward must be 'entropy' (rho = -H) or 'max' (rho = max_s b(s)), found {reward!r}")
    if exact and reward != "max":
        raise UsageError("ring: exact=1 needs reward=max (rho = -H is not rational)")
    name = (f"ring:cells={cells},k={k},p={p},stay={stay}"
            + (f",false_positive={false_positive}" if false_positive else "")
            + (f",mode={mode}" if mode != "at_most" else "")
            + (f",reward={reward}" if reward != "entropy" else "") + (",exact=1" if exact else ""))
    num = _decimal if exact else float
    n = cells
    if exact:
        stay, p, false_positive, offset, discount = map(_decimal, (stay, p, false_positive, offset, discount))
    T = np.full((n, n), num(0), dtype=object if exact else float)
    idx = np.arange(n)
    if n == 1:
        T[0, 0] = num(1)
    elif n == 2:
        T[idx, idx] = stay
        T[idx, 1 - idx] = 1 - stay
    else:
        T[idx, idx] = stay
        T[idx, (idx + 1) % n] += (1 - stay) / 2
        T[idx, (idx - 1) % n] += (1 - stay) / 2
    sensors = []
    for i in range(n):
        detect = np.where(idx == i, p, false_positive)
        sensors.append(np.stack([detect, 1 - detect], axis=1))
    if reward == "max":
        unit = np.array([[num(int(i == j)) for j in range(n)] for i in range(n)], dtype=object if exact else float)
        rho = PWLCReward(unit + offset)
    else:
        rho = NegativeEntropy(offset)
    extra = {"initial_belief": np.array([num(1) / n] * n, dtype=object)} if exact else {}
    return ActivePerceptionPOMDP(
        T, sensors, budget=k, budget_mode=mode, discount=discount, belief_reward=rho,
        states=[f"cell{i}" for i in range(n)], sensor_names=[f"cam{i}" for i in range(n)], name=name, **extra)


def _decimal(x):
    """A number as the Fraction of the decimal it prints as (0.7 → 7/10, 1 → 1)."""
    from apverify.kernel import to_fraction

    return to_fraction(x)


def random_active_perception(states: int = 4, sensors: int = 3, k: int = 1, readings: int = 2,
                             seed: int = 0, concentration: float = 1.0, mode: str = "at_most",
                             discount: float = 0.95) -> ActivePerceptionPOMDP:
    """A random active-perception POMDP with conditionally independent sensors.

    Transition rows and each sensor's observation rows ``O_i[s', ·]`` are drawn from a
    symmetric Dirichlet(``concentration``) with ``numpy.random.default_rng(seed)``; each sensor
    has ``readings`` outcomes; ρ = −H; uniform initial belief.
    """
    if states < 1 or sensors < 1 or readings < 1:
        raise UsageError("random: states, sensors and readings must be >= 1")
    if concentration <= 0:
        raise UsageError(f"random: concentration must be > 0, found {concentration}")
    rng = np.random.default_rng(seed)
    T = rng.dirichlet(np.full(states, concentration), size=states)
    obs = [rng.dirichlet(np.full(readings, concentration), size=states) for _ in range(sensors)]
    return ActivePerceptionPOMDP(T, obs, budget=k, budget_mode=mode, discount=discount,
                                 name=f"random:states={states},sensors={sensors},k={k},seed={seed}")


def xor_sensors(states: int = 2, k: int = 2, noise: float = 0.0, stay: float = 1.0,
                discount: float = 0.9, mode: str = "at_most") -> ActivePerceptionPOMDP:
    """Three binary sensors that are correlated given the state: z3 = z1 XOR z2 XOR parity(s).

    z1 and z2 are fair coins independent of the state, so each sensor alone, and each pair, is
    uninformative; all three together reveal the parity of the state. Sensors are therefore
    not conditionally independent (the hypothesis of the paper's Theorem 5, eq. 16), and the
    gain of the third sensor grows with the set it joins — Q is not submodular. ``noise``
    flips z3 with that probability. The state stays with probability ``stay`` and otherwise
    moves uniformly to another state. Expressed as a joint observation table.
    """
    if states < 1:
        raise UsageError(f"xor: states must be >= 1, found {states}")
    if not 0.0 <= noise <= 1.0 or not 0.0 <= stay <= 1.0:
        raise UsageError("xor: noise and stay must be probabilities")
    S = states
    J = np.zeros((S, 2, 2, 2))
    for s in range(S):
        for z1 in (0, 1):
            for z2 in (0, 1):
                z3 = z1 ^ z2 ^ (s % 2)
                J[s, z1, z2, z3] += 0.25 * (1 - noise)
                J[s, z1, z2, 1 - z3] += 0.25 * noise
    T = np.full((S, S), (1 - stay) / (S - 1)) if S > 1 else np.ones((1, 1))
    np.fill_diagonal(T, stay if S > 1 else 1.0)
    return ActivePerceptionPOMDP(T, joint_observation=J, budget=k, budget_mode=mode,
                                 discount=discount, sensor_names=["coin1", "coin2", "xor"],
                                 name=f"xor:states={states},k={k},noise={noise}")


def parity_dynamics(noise: float = 0.0, k: int = 1, discount: float = 0.9, mode: str = "at_most",
                    refresh: float = 0.5) -> ActivePerceptionPOMDP:
    r"""A counterexample to Theorem 5 with conditionally independent (even noiseless) sensors.

    The state is two bits (u, v); sensor 0 reads u and sensor 1
    reads v of the state after the transition. The transition maps (u, v) to (u ⊕ v, r) with a fresh
    fair bit r, so the uniform belief stays uniform. One step ahead, each sensor alone says nothing about
    the *next* state's first bit u ⊕ v, both together determine it: the second-step entropy term of
    :math:`Q_2` is supermodular, and with budget K = 1 at the next step it is not washed out. At the
    uniform belief, with γ = 0.9,
    
    .. math:: Q^*_2(b, \{0, 1\}) - Q^*_2(b, \{1\}) - [Q^*_2(b, \{0\}) - Q^*_2(b, \emptyset)]
              = \gamma^2 \ln 2 \approx 0.5614 > 0.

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



#: Generator name → function. Keyword arguments are the spec's keys.
GENERATORS: dict[str, Callable] = {
    "ring": ring_tracking,
    "random": random_active_perception,
    "xor": xor_sensors,
    "parity": parity_dynamics,
}


#: Generator name → the least value of each integer key that has one above 0 (a spec below it is
#: refused naming the true range; every other integer key must be >= 0).
GENERATOR_MINIMUMS: dict[str, dict[str, int]] = {
    "ring": {"cells": 1},
    "random": {"states": 1, "sensors": 1, "readings": 1},
    "xor": {"states": 1},
}


def register_generator(name: str, fn: Callable, minimums: dict[str, int] | None = None) -> None:
    """Add a generator so that ``name:key=value`` specs build models with ``fn(**kwargs)``.

    ``minimums`` gives the least value of integer keys whose range does not start at 0
    (``{"cells": 1}``), so that a spec below it is refused with the true range.
    """
    GENERATORS[name] = fn
    if minimums:
        GENERATOR_MINIMUMS[name] = dict(minimums)


def is_spec(text: str) -> bool:
    """Whether ``text`` names a built-in generator (``ring`` or ``ring:...``)."""
    return text.split(":", 1)[0] in GENERATORS


_did_you_mean = did_you_mean


def _typed(name: str, key: str, default, raw: str):
    """``raw`` as the type of ``default``; a UsageError names the key (non-finite floats refused)."""
    raw = raw.strip()
    try:
        if isinstance(default, bool):
            low = raw.lower()
            if low not in ("1", "true", "yes", "0", "false", "no"):
                raise ValueError
            return low in ("1", "true", "yes")
        if isinstance(default, int):
            return int(raw)
        if isinstance(default, float):
            value = float(raw)
        else:
            return raw
    except ValueError:
        raise UsageError(f"{name}: {key} expects a {type(default).__name__}, found {raw!r}") from None
    from apverify.resources import MAX_MAGNITUDE

    if not abs(value) <= MAX_MAGNITUDE:
        raise UsageError(f"{name}: {key} must be a finite number of magnitude at most "
                         f"{MAX_MAGNITUDE:g}, found {raw!r}")
    return value


def parse_spec(text: str) -> tuple[str, dict]:
    """Split ``NAME:k=v,...`` into the generator name and typed keyword arguments.

    Every key must be a parameter of the generator (a misspelt one is refused with the closest
    name), given once; integers must be non-negative where a negative value has no meaning
    (``seed``, sizes), floats finite.
    """
    name, _, rest = text.partition(":")
    if name not in GENERATORS:
        raise UsageError(f"unknown model generator {name!r}{_did_you_mean(name, GENERATORS)}; "
                         f"known: {', '.join(sorted(GENERATORS))}")
    fn = GENERATORS[name]
    params = inspect.signature(fn).parameters
    items = [x.strip() for x in rest.split(",")]
    if rest.strip() and not all(items):
        raise UsageError(f"{name}: empty item in spec {text!r}")

    def typed(key, raw):
        value = _typed(name, key, params[key].default, raw)
        low = GENERATOR_MINIMUMS.get(name, {}).get(key, 0)
        if isinstance(value, int) and not isinstance(value, bool) and value < low and key not in _SIGNED_INTS:
            raise UsageError(f"{name}: {key} must be >= {low}, found {value}")
        return value

    kwargs = parse_assignments([x for x in items if x], name, value=typed,
                               known=[k for k in params if k != "self"])
    return name, kwargs


def with_defaults(name: str, kwargs: dict) -> dict:
    """``kwargs`` of generator ``name`` completed with the defaults of its signature."""
    params = inspect.signature(GENERATORS[name]).parameters
    full = {k: p.default for k, p in params.items() if p.default is not inspect.Parameter.empty}
    return dict(full, **kwargs)


#: Integer parameters that may be negative (none of the built-in generators has one).
_SIGNED_INTS: frozenset = frozenset()


def from_spec(text: str):
    """Build the model named by a generator spec, after checking its declared size against the
    limits of :mod:`apverify.resources` (a refusal costs nothing)."""
    from apverify import resources

    name, kwargs = parse_spec(text)
    shape = resources.spec_shape(name, with_defaults(name, kwargs))
    if shape is not None:
        resources.check_shape(shape, text)
    return GENERATORS[name](**kwargs)

