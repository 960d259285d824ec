"""The resource model: what a request will need, estimated before anything is allocated.

Every command estimates the memory and the work of its request from declared sizes — the
``.pomdp`` header (``states:``, ``actions:``, ``observations:``), the parameters of a generator
spec, the arrays of a JSON file, the number of sensor sets C(N, ≤K) that a maximiser enumerates,
the nodes of a belief tree, |B|·|Γ| of a point-based backup, episodes × steps of a simulation —
and refuses a request whose estimate exceeds a limit with :class:`ResourceLimitExceeded` (exit 2,
one line giving the estimate and the limit). Nothing is attempted that is known to exceed them.

The limits (:class:`Limits`) are the command's options ``--max-memory`` (bytes, ``4G``, ``500M``;
default :data:`DEFAULT_MEMORY_FRACTION` of the machine's RAM, and at most that fraction of an
address-space limit ``ulimit -v`` when one is set) and ``--max-nodes`` (belief-tree nodes and
enumerated sensor sets; default :data:`DEFAULT_MAX_NODES`). Library code reads the limits in
force with :func:`current`; a command sets them with :func:`using`.

The estimates are deliberately simple (stated per function): the arrays a request must hold at
once, times a small factor for the temporaries of validation (:data:`COPIES`). They are
estimates of *need*, not bounds on what numpy may do, so a request just under a limit can still
fail; a request over it is never started.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
from contextlib import contextmanager
from dataclasses import dataclass

from apverify.errors import ResourceLimitExceeded


#: The environment variables that size numpy's BLAS and OpenMP thread pools.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def blas_threads(n: int | None = 1, environ=None):
    """Run the block with numpy's BLAS (and OpenMP) pools at ``n`` threads.

    apverify's products are many and small to medium (|B| x S by S x |Γ|); a pool as wide as the
    machine gains nothing on them and, when the cores are shared, its spinning threads cost
    5-10x (measured on 2 cores: lazy PBVI at ring (20, 4) 0.06 s with one thread, 0.3-0.8 s
    with two). The command line therefore runs with one thread unless told otherwise:
    ``n=None`` leaves the pools as they are, and so does any variable of
    :data:`BLAS_THREAD_VARIABLES` set in ``environ`` (``os.environ``) — the user's choice wins.
    """
    env = os.environ if environ is None else environ
    if n is None or any(v in env for v in BLAS_THREAD_VARIABLES):
        yield
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=int(n)):
        yield

__all__ = ["BLAS_THREAD_VARIABLES", "blas_threads", "Limits", "DEFAULT_MAX_NODES", "DEFAULT_MEMORY_FRACTION", "COPIES", "default_limits",
           "current", "using", "parse_bytes", "format_bytes", "require", "sensor_set_count",
           "observation_columns", "model_bytes", "pomdp_file_bytes", "spec_shape", "tree_request",
           "pbvi_request", "simulate_request", "check_model", "maximizer_sets"]

#: Default ``--max-nodes``: nodes of a belief tree (all levels before deduplication) and
#: sensor sets a maximiser enumerates.
DEFAULT_MAX_NODES = 5_000_000
#: Default ``--max-memory`` as a fraction of the machine's RAM (and of ``ulimit -v`` if set).
DEFAULT_MEMORY_FRACTION = 0.5
#: Copies of a model's arrays held at once while it is read and validated (the parsed values,
#: the float array, validation temporaries).
COPIES = 3
_FLOAT = 8
#: Multiply-add equivalents per entry of a belief-tree child (prediction, posterior,
#: normalisation, rounding and the sort of deduplication); the engine spends several
#: microseconds per child, so 10 under-states its cost rather than over-stating it.
TREE_CHILD_COST = 10
#: Largest magnitude accepted for a number of a model or an option (rewards, offsets): values
#: add up to about |r| / (1 - γ) and must stay finite and meaningful in float64.
MAX_MAGNITUDE = 1e15


#: Default ``--max-work``: multiply-adds of a point-based solve (minutes of one core; greedy PBVI on
#: ring:cells=640,k=3 with 200 beliefs and horizon 4, about 45 s, is estimated at 9e11).
DEFAULT_MAX_WORK = 10**12


@dataclass(frozen=True)
class Limits:
    """``max_memory`` in bytes; ``max_nodes`` tree nodes / enumerated sensor sets; ``max_work``
    multiply-adds of a point-based solve."""

    max_memory: int
    max_nodes: int = DEFAULT_MAX_NODES
    max_work: int = DEFAULT_MAX_WORK


def _physical_memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _address_space_limit() -> int | None:
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, ValueError, OSError):
        return None
    return None if soft in (resource.RLIM_INFINITY, -1) else int(soft)


def default_limits() -> Limits:
    """:data:`DEFAULT_MEMORY_FRACTION` of RAM (and of an address-space limit), :data:`DEFAULT_MAX_NODES`."""
    candidates = [m for m in (_physical_memory(), _address_space_limit()) if m]
    mem = int(DEFAULT_MEMORY_FRACTION * min(candidates)) if candidates else 4 << 30
    return Limits(max_memory=mem, max_nodes=DEFAULT_MAX_NODES)


_CURRENT: list[Limits] = []


def current() -> Limits:
    """The limits in force (the innermost :func:`using`, else :func:`default_limits`)."""
    return _CURRENT[-1] if _CURRENT else default_limits()


@contextmanager
def using(limits: Limits):
    """Make ``limits`` the ones :func:`current` returns inside the ``with`` block."""
    _CURRENT.append(limits)
    try:
        yield limits
    finally:
        _CURRENT.pop()


_UNITS = {"": 1, "B": 1, "K": 1 << 10, "KB": 1 << 10, "KIB": 1 << 10, "M": 1 << 20, "MB": 1 << 20,
          "MIB": 1 << 20, "G": 1 << 30, "GB": 1 << 30, "GIB": 1 << 30, "T": 1 << 40, "TB": 1 << 40,
          "TIB": 1 << 40}


def parse_bytes(text: str) -> int:
    """``"4G"``, ``"512M"``, ``"1.5GiB"``, ``"1e9"`` → bytes (binary units); ValueError otherwise."""
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?(?:[eE][+]?[0-9]+)?)\s*([A-Za-z]*)\s*", str(text))
    if not m or m.group(2).upper() not in _UNITS:
        raise ValueError(f"expected a size such as 4G, 500M or 1e9 (bytes), found {text!r}")
    value = float(m.group(1)) * _UNITS[m.group(2).upper()]
    if not math.isfinite(value) or value < 1:
        raise ValueError(f"expected a positive finite size, found {text!r}")
    return int(value)


def format_bytes(n: float) -> str:
    """``3.2 GiB``-style text."""
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def _fmt_count(n) -> str:
    n = int(n)
    return f"{n:,}" if n < 10**15 else f"{float(n):.3g}"


def require(what: str, *, memory: float = 0, nodes: float = 0, work: float = 0,
            limits: Limits | None = None) -> None:
    """Refuse (:class:`ResourceLimitExceeded`) when ``memory`` bytes, ``nodes`` or ``work``
    (multiply-adds) exceed the limits."""
    lim = current() if limits is None else limits
    if work > lim.max_work:
        raise ResourceLimitExceeded(f"{what} needs about {float(work):.3g} multiply-adds, more than the limit "
                                    f"--max-work {float(lim.max_work):.3g}")
    if memory > lim.max_memory:
        raise ResourceLimitExceeded(f"{what} needs about {format_bytes(memory)}, more than the limit "
                                    f"--max-memory {format_bytes(lim.max_memory)}")
    if nodes > lim.max_nodes:
        raise ResourceLimitExceeded(f"{what} needs about {_fmt_count(nodes)} nodes, more than the limit "
                                    f"--max-nodes {_fmt_count(lim.max_nodes)}")


# -- counting ---------------------------------------------------------------------------------

def sensor_set_count(n: int, k: int, mode: str = "at_most") -> int:
    """|{𝔞 ⊆ N : |𝔞| ≤ K}| = Σ_{j≤K} C(N, j) (``at_most``) or C(N, K) (``exactly``), exactly."""
    if mode == "exactly":
        return math.comb(n, k)
    return sum(math.comb(n, j) for j in range(min(k, n) + 1))


def observation_columns(n: int, k: int, readings: int, mode: str = "at_most") -> int:
    """Σ_𝔞 |Z_𝔞| over the feasible sets, with ``readings`` outcomes per sensor (the largest one
    when they differ): Σ_j C(N, j)·r^j."""
    sizes = [k] if mode == "exactly" else range(min(k, n) + 1)
    return sum(math.comb(n, j) * readings ** j for j in sizes)


def maximizer_sets(n: int, k: int, mode: str, maximizer: str, movements: int = 0) -> int:
    """Sensor sets a maximiser evaluates per belief: all feasible sets (``exhaustive``), or the
    greedy chain's ≤ (K + [movements])·(N + movements) candidates (``greedy``, ``lazy``)."""
    if maximizer in ("greedy", "lazy"):
        steps = k + (1 if movements else 0)
        return max(1, steps * (n + movements))
    return sensor_set_count(n, k, mode) * max(movements, 1)


# -- model arrays -----------------------------------------------------------------------------

def model_bytes(states: int, *, actions: int = 1, observations: int = 0, sensors: int = 0,
                readings: int = 2, movements: int = 1, joint: bool = False, flat: bool = False) -> int:
    """Bytes of a model's arrays × :data:`COPIES`: ``T`` (A·S² or M·S²), ``O`` (A·S·Z) and ``R``
    for a flat POMDP; sensors N·S·r, or the joint table S·r^N, for an active-perception model."""
    S = int(states)
    if flat:
        entries = actions * S * S + actions * S * observations + S * actions + S * S * observations
    else:
        entries = max(movements, 1) * S * S + (S * readings ** sensors if joint else sensors * S * readings)
    return COPIES * _FLOAT * entries


def pomdp_file_bytes(states: int, actions: int, observations: int) -> int:
    """Memory of reading a ``.pomdp`` with these declared sizes: T, O, R and the (S, S, Z) reward
    scratch of one action (``formats/cassandra.py``)."""
    return model_bytes(states, actions=actions, observations=observations, flat=True)


def spec_shape(name: str, kwargs: dict) -> dict | None:
    """The declared sizes of generator ``name`` with ``kwargs`` — every parameter, defaults
    included (:func:`apverify.problems.with_defaults`) — or None for a generator it does not
    know: states, sensors, readings, budget, mode, movements, joint, people, and for the flat
    POMDP of ``budget`` its actions and observations."""
    kw = dict(kwargs)
    ints = {k: v for k, v in kw.items() if isinstance(v, int) and not isinstance(v, bool)}
    k = ints.get("k", 1)
    mode = kw.get("mode", "at_most")
    if name in ("ring", "important", "multi"):
        return dict(states=ints["cells"], sensors=ints["cells"], readings=2, budget=k, mode=mode,
                    movements=0, people=ints.get("people", 1))
    if name == "random":
        return dict(states=ints["states"], sensors=ints["sensors"], readings=ints["readings"], budget=k,
                    mode=mode, movements=0)
    if name == "xor":
        return dict(states=ints["states"], sensors=3, readings=2, budget=k, mode=mode, movements=0, joint=True)
    if name == "parity":
        return dict(states=4, sensors=2, readings=2, budget=k, mode=mode, movements=0)
    if name == "robot":
        c = ints["cells"]
        return dict(states=c * c, sensors=c + 1, readings=2, budget=k, mode=mode, movements=3)
    if name == "mall":
        return dict(states=ints["rows"] * ints["cols"] + 1, sensors=ints["cameras"], readings=7, budget=k,
                    mode=mode, movements=0)
    if name == "budget":
        c = ints["cells"]
        sets = math.comb(c, k) if 0 <= k <= c else 0
        return dict(states=c * (ints["uses"] + 2), sensors=c, readings=2, budget=k, mode="exactly",
                    movements=0, flat_actions=1 + sets, flat_observations=2 ** max(k, 0) + 1)
    return None


def check_shape(shape: dict, what: str, limits: Limits | None = None) -> None:
    """Refuse a model whose declared ``shape`` (:func:`spec_shape`) exceeds the limits."""
    S = shape["states"]
    if "flat_actions" in shape:
        mem = model_bytes(S, actions=shape["flat_actions"], observations=shape["flat_observations"], flat=True)
        require(f"{what}: {S:,} states x {shape['flat_actions']:,} actions", memory=mem, limits=limits)
        require(f"{what}: the {shape['flat_actions']:,} actions", nodes=shape["flat_actions"], limits=limits)
        return
    mem = model_bytes(S, sensors=shape["sensors"], readings=shape["readings"],
                      movements=shape.get("movements") or 1, joint=shape.get("joint", False))
    require(f"{what}: {S:,} states, {shape['sensors']:,} sensors", memory=mem, limits=limits)


def _ap_shape(model) -> dict:
    return dict(states=model.n_states, sensors=model.n_sensors, readings=max(model.sensor_sizes),
                budget=model.budget, mode=model.budget_mode, movements=model.n_movements)


# -- requests ---------------------------------------------------------------------------------

def _actions_and_columns(model, maximizer: str = "exhaustive"):
    """(sets enumerated, Σ_𝔞 |Z_𝔞|) of ``model`` under ``maximizer``; flat POMDPs: (A, A·Z)."""
    from apverify.model import ActivePerceptionPOMDP

    if isinstance(model, ActivePerceptionPOMDP):
        sh = _ap_shape(model)
        m = max(sh["movements"], 1)
        sets = sensor_set_count(sh["sensors"], sh["budget"], sh["mode"]) * m
        cols = observation_columns(sh["sensors"], sh["budget"], sh["readings"], sh["mode"]) * m
        return sets, cols
    return model.n_actions, model.n_actions * model.n_observations


def check_model(model, what: str = "the model", limits: Limits | None = None) -> None:
    """Refuse a model whose action set alone (C(N, ≤K) sensor sets) exceeds ``--max-nodes``."""
    sets, _ = _actions_and_columns(model)
    require(f"{what}: enumerating its {_fmt_count(sets)} sensor sets", nodes=sets, limits=limits)


def tree_request(model, horizon: int, *, roots: int = 1, what: str = "the belief tree",
                 limits: Limits | None = None) -> None:
    """A belief tree of ``horizon`` decisions below ``roots`` beliefs (``solvers/tree.py``).

    It enumerates every feasible set (both maximisers: greedy consults the Q of every subset
    on its chain), caches each set's observation matrix (S·|Z_𝔞| floats), and each of its
    ``horizon − 1`` expanded levels holds at least roots·Σ_𝔞|Z_𝔞| children before
    deduplication (one live node per level at least): nodes ≥ (h − 1)·roots·Σ_𝔞|Z_𝔞|, each a
    belief of S floats (posterior, probabilities and the sort of deduplication: 4 copies).
    From horizon 3 on, the second level is counted exactly (:func:`_second_level`) and the work
    of expanding it, :data:`TREE_CHILD_COST`·(its size)·Σ_𝔞|Z_𝔞|·S multiply-adds, is bounded by
    ``--max-work``. Deeper
    levels are checked by the engine itself before each is built (``TreeTooLarge``).
    """
    sets, cols = _actions_and_columns(model)
    S = model.n_states
    require(f"{what}: enumerating {_fmt_count(sets)} sensor sets", nodes=sets, limits=limits)
    require(f"{what}: the observation matrices of {_fmt_count(sets)} sensor sets",
            memory=_FLOAT * S * cols, limits=limits)
    level = roots * cols
    require(f"{what}: one level of {_fmt_count(level)} beliefs", memory=4 * _FLOAT * S * level, limits=limits)
    nodes = max(int(horizon) - 1, 1) * level
    require(f"{what} of horizon {horizon}", nodes=nodes, limits=limits)
    if int(horizon) >= 3 and roots == 1:
        lim = current() if limits is None else limits
        second = _second_level(model, lim.max_nodes)
        require(f"{what} of horizon {horizon}: its second level", nodes=second, limits=limits)
        # expanding (or, at horizon 3, scoring) the second level: every belief under every
        # action, S multiply-adds per child (an estimate: deduplication may shrink the level)
        require(f"{what} of horizon {horizon}: expanding its second level of {second:,} beliefs",
                work=TREE_CHILD_COST * second * cols * S, limits=limits)


def _kernels(model):
    from apverify.model import ActivePerceptionPOMDP

    if isinstance(model, ActivePerceptionPOMDP):
        for a in model.actions():
            yield (np.asarray(model.transition(a), float), np.asarray(model.observation_matrix(a), float))
    else:
        for a in range(model.n_actions):
            yield np.asarray(model.T[a], float), np.asarray(model.O[a], float)


def _second_level(model, stop: int, decimals: int = 12) -> int:
    """Children before deduplication of the tree's second level, exactly as the engine counts
    them: the live observations of every distinct first-level belief under every action.
    Counting stops once it passes ``stop``. Costs one first level (already within the limits)
    and the observation probabilities (not posteriors) of the second."""
    b0 = np.asarray(model.initial_belief, float)
    kern = list(_kernels(model))
    firsts = []
    for T, O in kern:
        joint = (b0 @ T)[:, None] * O
        p = joint.sum(axis=0)
        live = p > 0
        firsts.append((joint[:, live] / p[live]).T)
    level1 = np.unique(np.round(np.concatenate(firsts), decimals), axis=0)
    total = 0
    for T, O in kern:
        total += int(np.count_nonzero((level1 @ T) @ O > 0))
        if total > stop:
            break
    return total


def pbvi_request(model, horizon: int, beliefs: int, maximizer: str, *, limits: Limits | None = None) -> None:
    """A point-based solve: each backup holds, per candidate set, |B|·|Z_𝔞|·|Γ| products
    (|Γ| ≤ |B|), the Q values of the candidates of every belief, and the horizon's |Γ|·S
    α-vectors per step; ``exhaustive`` enumerates C(N, ≤K) sets, ``greedy``/``lazy`` about N·K."""
    from apverify.model import ActivePerceptionPOMDP

    S, B = model.n_states, int(beliefs)
    if isinstance(model, ActivePerceptionPOMDP):
        sh = _ap_shape(model)
        cand = maximizer_sets(sh["sensors"], sh["budget"], sh["mode"], maximizer, sh["movements"])
        zmax = sh["readings"] ** min(sh["budget"], sh["sensors"])
    else:
        cand, zmax = model.n_actions, model.n_observations
    require(f"{maximizer} backups: {_fmt_count(cand)} candidate sensor sets per belief", nodes=cand,
            limits=limits)
    per_backup = _FLOAT * (2 * B * B * zmax + B * cand + B * S)
    require(f"a backup of |B| = {B:,} beliefs x |Gamma| <= {B:,} vectors", memory=per_backup, limits=limits)
    if isinstance(model, ActivePerceptionPOMDP):
        n, k, r = sh["sensors"], sh["budget"], sh["readings"]
        if maximizer in ("greedy", "lazy"):   # step j scores <= N sets of j + 1 sensors
            cols = n * sum(r ** j for j in range(1, k + 1)) * max(sh["movements"], 1)
        else:
            cols = observation_columns(n, k, r, sh["mode"]) * max(sh["movements"], 1)
    else:
        cols = model.n_actions * model.n_observations
    work = int(horizon) * B * B * S * cols
    require(f"{horizon} {maximizer} backups of {B:,} beliefs ({_fmt_count(cols)} observation columns per belief)",
            work=work, limits=limits)
    require(f"{horizon} steps of {B:,} alpha-vectors", memory=_FLOAT * (int(horizon) + 1) * B * S,
            limits=limits)


def simulate_request(model, episodes: int, steps: int, people: int = 1, *, limits: Limits | None = None) -> None:
    """Simulation arrays: per episode, step and person about eight recorded figures (state,
    action, rewards, predictions), plus the current beliefs of every episode (people·S floats)."""
    S, E, P = model.n_states, int(episodes), max(int(people), 1)
    mem = _FLOAT * E * P * (8 * (int(steps) + 1) + 2 * S)
    require(f"simulating {E:,} episodes x {int(steps):,} steps", memory=mem, limits=limits)


def subsets_request(model, what: str = "a Q table over every subset", limits: Limits | None = None) -> None:
    """2^|ground set| subsets (``qtable``, set-function checks over all subsets)."""
    n = model.n_elements if hasattr(model, "n_elements") else model.n_actions
    require(f"{what} of {n} elements", nodes=2 ** n, limits=limits)


def check_request(model, horizon: int, limits: Limits | None = None) -> None:
    """A claim check at horizons 1..H: the belief tree of horizon H (:func:`tree_request`)."""
    tree_request(model, horizon, what=f"checking at horizon {horizon}: the belief tree", limits=limits)
