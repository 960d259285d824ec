"""The resource model: what a request will need, estimated before anything is allocated.

Every command estimates the memory and the work of its request from declared sizes — the
``.pomdp`` header (``states:``, ``actions:``, ``observations:``), the parameters of a generator
spec, the arrays of a JSON file, the number of sensor sets C(N, ≤K) that a maximiser enumerates,
the nodes of a belief tree, a point-based solve's belief expansion and backups
(:func:`pbvi_estimate`), episodes × steps of a simulation — and refuses a request whose
estimate exceeds a limit with :class:`ResourceLimitExceeded` (exit 2, one line giving the
estimate, the limit and its flag). Nothing is attempted that is known to exceed them.

The limits (:class:`Limits`) are the command's options ``--max-memory`` (bytes, ``4G``, ``500M``;
default :data:`DEFAULT_MEMORY_FRACTION` of the machine's RAM, and at most that fraction of an
address-space limit ``ulimit -v`` when one is set) and ``--max-nodes`` (belief-tree nodes and
enumerated sensor sets; default :data:`DEFAULT_MAX_NODES`). Library code reads the limits in
force with :func:`current`; a command sets them with :func:`using`.

The estimates are deliberately simple (stated per function): the arrays a request must hold at
once, times a small factor for the temporaries of validation (:data:`COPIES`). They are
estimates of *need*, not bounds on what numpy may do, so a request just under a limit can still
fail; a request over it is never started. :func:`pbvi_estimate`, :func:`tree_estimate` and
:func:`exact_vi_estimate` (from a pilot of the solve's own first horizons, which the solve then
continues: exact VI's vector counts do not follow from the sizes) are checked against the solvers'
own counts and peak memory, within 10x on a grid of sizes (``benchmarks/estimates.py``,
``tests/apverify/test_estimates.py``).
"""

from __future__ import annotations

import math
import os
import re
import time

import numpy as np
from contextlib import contextmanager
from dataclasses import dataclass

from apverify.conventions import feasible_set_count, feasible_sizes
from apverify.errors import ResourceLimitExceeded, TimeLimitExceeded, UsageError
from apverify.kernel import bayes_update, is_sensor_model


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

__all__ = ["BLAS_THREAD_VARIABLES", "blas_threads", "Limits", "with_deadline", "poll", "time_limit", "seconds_left",
           "time_message", "DEFAULT_MAX_NODES", "DEFAULT_MEMORY_FRACTION", "COPIES", "default_limits",
           "current", "using", "parse_bytes", "format_bytes", "require", "sensor_set_count",
           "observation_columns", "model_bytes", "pomdp_file_bytes", "spec_shape", "tree_request",
           "pbvi_request", "pbvi_estimate", "tree_estimate", "tangent_count", "simulate_request", "check_model",
           "maximizer_sets", "exact_vi_estimate", "exact_vi_request"]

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


#: Default ``--max-work``: multiply-adds of a solve, about ten minutes of one core at the rate
#: measured (issue 27: exhaustive PBVI on ring:cells=20,k=4 with 1000 beliefs and horizon 10 is
#: estimated at 1.1e12 and runs in about 110 s; greedy at ring:cells=1280,k=3, |B| = 200, h = 4 at
#: 3.3e9, about 2 s). Estimates are within 10x of the counted work (benchmarks/estimates.py).
DEFAULT_MAX_WORK = 10**13


@dataclass(frozen=True)
class Limits:
    """``max_memory`` in bytes; ``max_nodes`` tree nodes / enumerated sensor sets; ``max_work``
    multiply-adds of a point-based solve; ``max_seconds`` the wall-clock limit (None: none),
    ``started`` and ``deadline`` its start and end as ``time.time()`` values (absolute, so that
    they mean the same in a suite's worker processes; :func:`with_deadline` sets them)."""

    max_memory: int
    max_nodes: int = DEFAULT_MAX_NODES
    max_work: int = DEFAULT_MAX_WORK
    max_seconds: float | None = None
    started: float | None = None
    deadline: float | None = None
    #: the option that set the deadline, named in the message when it passes
    deadline_flag: str = "--max-seconds"


def with_deadline(limits: Limits, seconds: float | None, flag: str = "--max-seconds",
                  now: float | None = None) -> Limits:
    """``limits`` with a wall-clock limit of ``seconds`` from ``now`` (the earlier deadline wins
    when one is already set: a search's share inside a command's ``--max-seconds``)."""
    import dataclasses

    if seconds is None:
        return limits
    now = time.time() if now is None else now
    end = now + float(seconds)
    if limits.deadline is not None and limits.deadline <= end:
        return limits
    return dataclasses.replace(limits, max_seconds=float(seconds), started=now, deadline=end, deadline_flag=flag)


def poll(what: str = "the work", completed: str | None = None) -> None:
    """Stop the work where it happens once a limit is reached while it runs.

    The engines call it in their loops (the tree's expansion per action and level, its deepest
    level's blocks, PBVI's backups, exact VI's steps, the bounds' refinement): it raises
    :class:`~apverify.errors.TimeLimitExceeded` once the deadline in force (``--max-seconds``)
    has passed, and :class:`~apverify.errors.ResourceLimitExceeded` once the resident size added
    since the limits were set (:func:`using`) exceeds ``--max-memory`` (read at most every
    :data:`MEMORY_POLL_SECONDS`; a process that freed memory earlier can reuse it without its
    resident size growing, so the stop is exact for a command in its own process, and a lower
    bound of the work's memory in a long-lived one). ``what`` says where it stopped and
    ``completed`` what was done.
    Costs a list lookup and a clock read between the memory reads."""
    if not _CURRENT:
        return
    lim = _CURRENT[-1]
    now = time.time()
    if now - _MEMORY_POLL[0] >= MEMORY_POLL_SECONDS:
        _MEMORY_POLL[0] = now
        rss = resident_bytes()
        if rss is not None and rss - _BASE_RSS[-1] > lim.max_memory:
            raise ResourceLimitExceeded(
                f"--max-memory {format_bytes(lim.max_memory)}: stopped in {what}, the work holding "
                f"{format_bytes(rss - _BASE_RSS[-1])} (resident, beyond the {format_bytes(_BASE_RSS[-1])} held "
                f"before it)" + (f"; completed: {completed}" if completed else "")
                + "; use a smaller request or raise --max-memory")
    if lim.deadline is None or now <= lim.deadline:
        return
    exc = TimeLimitExceeded(time_message(lim, what, completed, now), seconds=lim.max_seconds, completed=completed)
    exc.flag = lim.deadline_flag
    raise exc


#: Seconds between two reads of the resident size by :func:`poll` (a read of /proc/self/statm).
MEMORY_POLL_SECONDS = 0.05
_MEMORY_POLL = [0.0]
_BASE_RSS: list[int] = [0]


def resident_bytes() -> int | None:
    """This process's resident set size in bytes (Linux ``/proc/self/statm``), or None."""
    try:
        with open("/proc/self/statm", "rb") as f:
            return int(f.read().split()[1]) * _PAGE
    except (OSError, ValueError, IndexError):
        return None


try:
    _PAGE = os.sysconf("SC_PAGE_SIZE")
except (ValueError, OSError, AttributeError):  # pragma: no cover
    _PAGE = 4096


def time_message(lim: Limits, what: str, completed: str | None = None, now: float | None = None) -> str:
    """``--max-seconds 5: stopped after 5.01 s in WHAT; completed: ...`` (one line)."""
    now = time.time() if now is None else now
    took = now - (lim.started or now)
    return (f"{lim.deadline_flag} {lim.max_seconds:g}: stopped after {took:.2f} s in {what}"
            + (f"; completed: {completed}" if completed else "; nothing completed"))


def seconds_left() -> float | None:
    """Seconds until the deadline in force (None when there is none; 0 once passed)."""
    lim = _CURRENT[-1] if _CURRENT else None
    if lim is None or lim.deadline is None:
        return None
    return max(0.0, lim.deadline - time.time())


@contextmanager
def time_limit(seconds: float | None, flag: str = "--max-seconds"):
    """Run the block with a wall-clock limit of ``seconds`` (nested in the limits in force; the
    earlier deadline wins): :func:`poll` inside it raises once it has passed."""
    with using(with_deadline(current(), seconds, flag)) as lim:
        yield lim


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
    _BASE_RSS.append(resident_bytes() or 0)   # poll() charges the work with what it adds
    try:
        yield limits
    finally:
        _CURRENT.pop()
        _BASE_RSS.pop()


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
    """|{𝔞 ⊆ N : |𝔞| ≤ K}| = Σ_{j≤K} C(N, j) (``at_most``) or C(N, K) (``exactly``), exactly
    (:func:`apverify.conventions.feasible_set_count`); an unknown ``mode`` is the user's error (one
    line, exit 2), checked here because the estimate runs before the model that would refuse it."""
    from apverify.conventions import BUDGET_MODES

    if mode not in BUDGET_MODES:
        raise UsageError(f"budget_mode: expected one of {', '.join(map(repr, BUDGET_MODES))}, found {mode!r}")
    return feasible_set_count(n, k, mode)


def observation_columns(n: int, k: int, readings: int, mode: str = "at_most") -> int:
    """Σ_𝔞 |Z_𝔞| over the feasible sets, with ``readings`` outcomes per sensor (the largest one
    when they differ): Σ_j C(N, j)·r^j over the sizes j of :func:`apverify.conventions.feasible_sizes`."""
    return sum(math.comb(n, j) * readings ** j for j in feasible_sizes(k, mode) if j <= n)


def maximizer_sets(n: int, k: int, mode: str, maximizer, movements: int = 0) -> int:
    """Sensor sets a maximiser evaluates per belief: the maximizer's own estimate
    (:meth:`apverify.maximize.SetMaximizer.set_evaluations`; ``maximizer`` a name or an object)."""
    return _set_maximizer(maximizer).set_evaluations(n, k, mode, movements)


def _set_maximizer(maximizer):
    """The protocol object of ``maximizer``; a user's object without an estimate (or an unknown
    name) is counted as the exhaustive one, the largest count."""
    from apverify.maximize import Exhaustive, as_set_maximizer

    try:
        return as_set_maximizer(maximizer)
    except ValueError:
        return Exhaustive()


def _elementwise(maximizer) -> bool:
    """Whether the maximizer builds its set element by element (greedy, lazy) or enumerates."""
    return bool(_set_maximizer(maximizer).elementwise)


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
    sizes = getattr(model, "sensor_sizes", None) or [np.shape(o)[1] for o in model.sensors]
    return dict(states=model.n_states, sensors=model.n_sensors, readings=max(sizes),
                budget=model.budget, mode=getattr(model, "budget_mode", "at_most"),
                movements=getattr(model, "n_movements", 0))


# -- requests ---------------------------------------------------------------------------------

def _actions_and_columns(model, maximizer: str = "exhaustive"):
    """(sets enumerated, Σ_𝔞 |Z_𝔞|) of ``model`` under ``maximizer``; flat POMDPs: (A, A·Z)."""
    if is_sensor_model(model):
        sh = _ap_shape(model)
        m = max(sh["movements"], 1)
        sets = sensor_set_count(sh["sensors"], sh["budget"], sh["mode"]) * m
        cols = observation_columns(sh["sensors"], sh["budget"], sh["readings"], sh["mode"]) * m
        return sets, cols
    A, Z = _flat_counts(model)
    return A, A * Z


def _flat_counts(model) -> tuple[int, int]:
    """(actions, observations) of a flat model (a protocol-only one: from its accessors)."""
    if hasattr(model, "n_actions") and hasattr(model, "n_observations"):
        return model.n_actions, model.n_observations
    acts = model.action_list()
    return len(acts), max(np.shape(model.observation(a))[1] for a in acts)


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
    ``--max-work``. Then the whole tree's :func:`tree_estimate` (every level, the deepest, scored
    one included) against ``--max-nodes``, ``--max-memory`` and ``--max-work`` (its work times
    :data:`TREE_CHILD_COST`): a tree known to be too large is refused before any level is built.
    Deeper levels are checked by the engine itself before each is built (``TreeTooLarge``; a level
    over ``--max-memory`` stops it, and it polls ``--max-seconds``' deadline, :func:`poll`).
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
    if roots == 1:
        # the whole tree from the estimate (every level, the deepest one scored included, as at
        # horizon 1 where the scored children are the nodes): refused before any level is built
        # (issue 24: horizon 6 of ring (8, 3) was refused after 8.9 s and 1.1 GB, the deepest level of
        # random:readings=100000 ran out of memory)
        est = tree_estimate(model, horizon)
        require(f"{what} of horizon {horizon} (estimate)", nodes=est["nodes"], memory=est["memory"],
                work=TREE_CHILD_COST * est["work"], limits=limits)


#: Floats of the posteriors :func:`tree_estimate` may build to count the tree's levels exactly.
TREE_COUNT_FLOATS = 4_000_000


def _level_counts(model, horizon: int, budget: int = TREE_COUNT_FLOATS, decimals: int = 12):
    """(children before deduplication of each level 1..h, distinct beliefs of each level built):
    levels are built exactly, as the engine does (live observations, rows rounded to ``decimals``
    then deduplicated), while a level's posteriors fit in ``budget`` floats."""
    kern = list(_kernels(model))
    S = model.n_states
    L = np.asarray(model.initial_belief, float)[None]
    children, distinct = [], [1]
    for _ in range(int(horizon)):
        counts = [_live_children(L, T, O, budget) for T, O in kern]
        children.append(sum(counts))
        if len(children) == int(horizon) or sum(counts) * S > budget:
            break
        nxt = []
        for T, O in kern:
            post, p = bayes_update(L, T, O)                     # (beliefs, Z, S), as the engine
            nxt.append(post[p > 0])
        L = np.unique(np.round(np.concatenate(nxt), decimals), axis=0)
        distinct.append(len(L))
    return children, distinct


def _live_children(L, T, O, budget: int) -> int:
    """Children of the beliefs ``L`` under one kernel with Pr(z | b) > 0: counted exactly when the
    (beliefs × readings) table fits in ``budget`` entries, else on the first rows that fit and
    scaled to all (``random:readings=100000``: 3·10^10 entries are never built)."""
    Z = O.shape[1]
    rows = max(1, budget // max(Z, 1))
    if len(L) <= rows:
        return int(np.count_nonzero((L @ T) @ O > 0))
    part = int(np.count_nonzero((L[:rows] @ T) @ O > 0))
    return int(round(part * len(L) / rows))


def tree_estimate(model, horizon: int) -> dict:
    r"""Nodes, work and memory of the exhaustive belief tree of ``horizon`` decisions from b0.

    Nodes are the children before deduplication summed over the levels (plus the root). Levels
    are counted exactly while their posteriors fit in :data:`TREE_COUNT_FLOATS` floats
    (:func:`_level_counts`); deeper ones are extrapolated as C_{l+1} = C_l·D_l/D_{l−1}, the growth
    of the distinct beliefs D of the last two levels built (deduplication can only slow it).
    Work: S multiply-adds per child (its posterior, the machine-independent unit the benchmark
    counts; the engine spends :data:`TREE_CHILD_COST` of them in time). Memory: the observation
    matrices of every set (S·Σ_𝔞|Z_𝔞| floats) and the largest level held, before deduplication
    (4 copies of S floats per node, as :func:`tree_request`; the children of the last level are
    scored in closed form, not held).
    """
    _, cols = _actions_and_columns(model)
    S, h = model.n_states, int(horizon)
    levels, distinct = _level_counts(model, h) if h else ([], [1])
    growth = distinct[-1] / distinct[-2] if len(distinct) >= 2 else max(cols, 1)
    while len(levels) < h:
        levels.append(levels[-1] * growth)
    nodes = 1 + sum(levels)
    built = levels[:-1] or [1]          # the last level is scored, never held
    memory = _FLOAT * S * cols + 4 * _FLOAT * S * max(built)
    return {"nodes": float(nodes), "work": float(nodes * S), "memory": float(memory)}


def _kernels(model):
    for a in model.action_list():
        yield np.asarray(model.transition(a), float), np.asarray(model.observation(a), float)


def _second_level(model, stop: int, decimals: int = 12) -> int:
    """Children before deduplication of the tree's second level, exactly as the engine counts
    them: the live observations of every distinct first-level belief under every action.
    Counting stops once it passes ``stop``. Costs one first level (already within the limits)
    and the observation probabilities (not posteriors) of the second."""
    b0 = np.asarray(model.initial_belief, float)
    kern = list(_kernels(model))
    firsts = []
    for T, O in kern:
        post, p = bayes_update(b0, T, O)
        firsts.append(post[p > 0])
    level1 = np.unique(np.round(np.concatenate(firsts), decimals), axis=0)
    total = 0
    for T, O in kern:
        total += int(np.count_nonzero((level1 @ T) @ O > 0))
        if total > stop:
            break
    return total


def tangent_count(spec, n_states: int) -> int | None:
    """|Γρ| of a ``--tangents`` spec (``per-state:K`` → K·S), None when there is none or it is not
    of that form (the model's own reward then decides)."""
    m = re.fullmatch(r"\s*per-state:(\d+)\s*", str(spec)) if spec else None
    return int(m.group(1)) * int(n_states) if m else None


def _reward_vector_count(model, given: int | None) -> int:
    if given is not None:
        return max(int(given), 1)
    rho = getattr(model, "belief_reward", None)
    vecs = getattr(rho, "vectors", None) if rho is not None else None
    if vecs is not None:
        return max(len(vecs), 1)
    return model.n_states if rho is not None else 1


def _low_rank_readings(model) -> bool:
    """Every reading column of every sensor has the form c·1 + δ with δ non-zero on at most two
    states (a sensor watching one or two cells): the greedy backup's rank-r evaluation applies
    (``solvers.backup_model``, from S >= :data:`LOW_RANK_MIN_STATES`)."""
    if getattr(model, "joint_observation", None) is not None or not getattr(model, "sensors", None):
        return False
    for O in model.sensors:
        O = np.asarray(O, float)
        mode = np.median(O, axis=0)
        if (np.count_nonzero(np.abs(O - mode) > 0, axis=0) > 2).any():
            return False
    return True


#: The greedy backup evaluates reading columns in rank-r form from this many states on.
LOW_RANK_MIN_STATES = 128
#: Multiply-adds per (belief, candidate, vector) of the rank-r evaluation: c·(Γu) plus δ terms on
#: r ≤ 2 states, two of each (``low_rank_ops`` counts n·Z·k·|Γ|·(2 + 2r)).
LOW_RANK_COST = 4
#: Multiply-adds per (belief, candidate) of the first backup's tangent form (Γ_0 = a·1 + d·e_s:
#: the posterior's sum and its r + 1 largest entries, no product).
TANGENT_FORM_COST = 9


def pbvi_estimate(model, horizon: int, beliefs: int, maximizer: str, *, reward_vectors: int | None = None) -> dict:
    r"""Work (multiply-adds) and memory (bytes) of a point-based solve (``solvers/pbvi.py``).

    With |B| beliefs, S states, h backups, g_1 = |Γ_0| (= |Γρ|, ``reward_vectors``, for V_0 = ρ)
    and g_t ≤ |B| for t ≥ 2 (pruned Γ_t has at most one vector per belief):

    * belief expansion: 2|B| walks of depth d = max(h − 1, 1), half of them live per step on
      average, each step b T (S²) and the joint readings (Z·S·K): |B|·d·(S² + K·Z·S);
    * exhaustive: per backup |B|·g_t·S·C(N, ≤K) — one dense posterior product per sensor set (the
      others are single-state closed forms);
    * greedy / lazy (lazy evaluates at most greedy's candidates): E = |B|·N·K evaluations per
      backup, each one dense product g_t·S; for S ≥ 128 with one-/two-cell sensors the rank-r form
      (K·|B|·g_t·S for Γu plus E·g_t·:data:`LOW_RANK_COST`) and, for the first backup from
      per-state tangents, the tangent form (E·:data:`TANGENT_FORM_COST`, no product);
    * flat POMDPs: per backup |B|·g_t·S·A·Z.

    Memory: the reward vectors and the h + 1 vector sets (g·S floats each), the expansion's
    readings array (2|B|·Z·S·K), and a backup's largest arrays: the posteriors of the evaluated
    candidates in blocks of ``_BLOCK_FLOATS``-sized products, |B|·(candidates)·Z floats of values
    and the products' (|B|·Z, g) outputs.
    """
    S, B, h = model.n_states, int(beliefs), int(horizon)
    g0 = _reward_vector_count(model, reward_vectors)
    gs = ([g0] + [B] * max(h - 1, 0))[:h]      # |Γ_{t-1}| of backups t = 1..h
    d = max(h - 1, 1)
    if is_sensor_model(model):
        sh = _ap_shape(model)
        n, k, r, mv = sh["sensors"], sh["budget"], sh["readings"], max(sh["movements"], 1)
        k = min(k, n)
        zmax = r ** k
        expansion = B * d * (S * S + k * zmax * S)
        if _elementwise(maximizer):
            evals = B * maximizer_sets(n, k, sh["mode"], maximizer, sh["movements"])
            cand = evals // B
            if S >= LOW_RANK_MIN_STATES and _low_rank_readings(model):
                tangent_first = reward_vectors is not None or g0 == 1     # Γ_0 rows a·1 + d·e_s
                work = [evals * TANGENT_FORM_COST if t == 0 and tangent_first
                        else k * B * g * S + evals * g * LOW_RANK_COST for t, g in enumerate(gs)]
            else:
                work = [evals * g * S for g in gs]
        else:
            cand = sensor_set_count(n, k, sh["mode"]) * mv
            work = [B * g * S * cand for g in gs]
    else:
        cand, zmax = _flat_counts(model)
        expansion = B * d * (S * S + zmax * S)
        work = [B * g * S * cand * zmax for g in gs]
    total = expansion + sum(work)
    gmax = max(gs, default=g0)
    memory = _FLOAT * (g0 * S + (h + 1) * B * S + 2 * B * zmax * S * max(1, int(math.log2(max(zmax, 2))))
                       + B * cand * zmax + min(B * cand * zmax * S, _BLOCK_FLOATS)
                       + min(B * zmax * gmax, _BLOCK_FLOATS))
    return {"work": float(total), "memory": float(memory), "expansion_work": float(expansion)}


#: Floats of one block of a backup's products (``solvers.backup_model._BLOCK_FLOATS`` is 2^22).
_BLOCK_FLOATS = 1 << 22


def pbvi_request(model, horizon: int, beliefs: int, maximizer: str, *, reward_vectors: int | None = None,
                 limits: Limits | None = None) -> None:
    """Refuse a point-based solve whose :func:`pbvi_estimate` exceeds the limits; ``exhaustive``
    enumerates C(N, ≤K) sets (``--max-nodes``), ``greedy``/``lazy`` about N·K."""
    B = int(beliefs)
    if is_sensor_model(model):
        sh = _ap_shape(model)
        cand = maximizer_sets(sh["sensors"], sh["budget"], sh["mode"], maximizer, sh["movements"])
    else:
        cand = _flat_counts(model)[0]
    require(f"{maximizer} backups: {_fmt_count(cand)} candidate sensor sets per belief", nodes=cand,
            limits=limits)
    est = pbvi_estimate(model, horizon, B, maximizer, reward_vectors=reward_vectors)
    require(f"{horizon} {maximizer} backups of |B| = {B:,} beliefs (estimate)", memory=est["memory"], limits=limits)
    require(f"{horizon} {maximizer} backups of |B| = {B:,} beliefs (estimate)", work=est["work"], limits=limits)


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


# -- exact value iteration ----------------------------------------------------------------------

#: Multiply-add equivalents of one region LP of exact VI per (S + 1)²: the batched simplex spends
#: ~0.1–0.3 ms a candidate at S ≈ 10 (aloha H = 4: 513k LPs in ~110 s CPU), about what numpy does in
#: 1–3e6 multiply-adds, so that ``--max-work`` means the same seconds for exact VI as for PBVI.
EXACT_VI_LP_COST = 1e4
#: LPs the pilot of :func:`exact_vi_request` may spend (cumulated over its horizons, each step's
#: predicted before it is run): at most a few tenths of a second, and not lost — the solve goes on
#: from the pilot's last horizon.
EXACT_VI_PILOT_LPS = 10_000
#: Floats per α-vector entry a step holds at once (Γ_{t−1}, its projections, the cross-sums'
#: candidates and the union's, the returned vectors) and bytes per cross-sum pair (its verdict, the
#: pair's vector while it is a candidate).
EXACT_VI_VECTOR_COPIES = 40
#: How fast the predicted growth of exact VI's vector sets decays per horizon beyond the pilot.
EXACT_VI_GROWTH_DECAY = 0.5


def exact_vi_estimate(pilot, horizon: int, n_states: int) -> dict:
    r"""Work (multiply-add equivalents), memory (bytes) and region LPs of exact VI to ``horizon``, from
    the first horizons of the solve itself (``pilot``: ``(t, |Γ_t|, LPs of step t)`` for t = 0..t₀, as
    :meth:`solvers.exact_vi.ExactVISolver.iterate` yields them; vector counts do not follow from the
    model's sizes — they depend on how many vectors the LPs prune).

    Beyond t₀, from the last growth g = |Γ_t₀| / |Γ_{t₀−1}| of the vector set:

    * the growth of step t₀ + k is g_k = 1 + (g − 1)·:data:`EXACT_VI_GROWTH_DECAY`^(k−1): a
      discounted model's value function converges and its vector sets stop growing (shuttle:
      ×4.1 at t = 6, ×1.5 at t = 9, 463 vectors at t = 30 against 2,550 at t = 10), while a set
      that grows by ×33 (aloha at t = 4) still grows by ×17 at the next step;
    * |Γ_t| = |Γ_{t−1}|·g_k and LPs_t = LPs_{t−1}·g_k^p, p the pilot's own exponent of LPs against
      vectors, p = log(LPs_t₀ / LPs_{t₀−1}) / log(|Γ_{t₀−1}| / |Γ_{t₀−2}|), clipped to [1, 1.25] (the
      pairs of a cross-sum grow as |acc|·|Γ^{a,z}|; the peer files' steps show 1–1.5, noisy from one
      step to the next: shuttle's 1.7 at t = 6 is 0.7 at t = 7; 1 without the history);
    * work = Σ_t LPs_t · :data:`EXACT_VI_LP_COST` · (S + 1)²;
    * memory = 8 · :data:`EXACT_VI_VECTOR_COPIES` · S · max_t |Γ_t| plus the union's final check (a
      mask and a start-column table over the kept vectors: 9 bytes · max_t |Γ_t|²).
    """
    rows = [(int(t), int(n), int(lps)) for t, n, lps in pilot]
    H, S = int(horizon), int(n_states)
    ns = [max(n, 1) for _, n, _ in rows]
    lps = [lp for _, _, lp in rows]
    t0 = rows[-1][0] if rows else 0
    g = max(ns[-1] / ns[-2], 1.0) if len(ns) >= 2 else 1.0
    p = 1.0
    if len(ns) >= 3 and lps[-1] > 0 and lps[-2] > 0 and ns[-2] > ns[-3]:
        p = min(1.25, max(1.0, math.log(lps[-1] / lps[-2]) / math.log(ns[-2] / ns[-3])))
    n, lp = float(ns[-1] if ns else 1), float(max(lps[-1] if lps else 1, 1))
    n_max, total = float(max(ns, default=1)), float(sum(lps))
    for k in range(H - t0):
        step = 1.0 + (g - 1.0) * EXACT_VI_GROWTH_DECAY ** k
        lp *= step ** p
        n *= step
        n_max = max(n_max, n)
        total += lp
    memory = _FLOAT * EXACT_VI_VECTOR_COPIES * S * n_max + 9 * n_max * n_max
    return {"work": total * EXACT_VI_LP_COST * (S + 1) ** 2, "memory": float(memory), "lps": total,
            "vectors": n_max, "pilot_horizon": t0}


def exact_vi_request(model, horizon: int, steps, *, limits: Limits | None = None) -> dict | None:
    """Refuse an exact-VI solve whose :func:`exact_vi_estimate` exceeds the limits, before the solve
    goes past its first horizons.

    ``steps`` yields ``(t, V_t, stats_t)`` for t = 0, 1, ... (``ExactVISolver.start(model)()``: the
    solve's own first horizons, which ``solve`` then continues rather than repeats); the pilot takes
    them while its LPs stay within :data:`EXACT_VI_PILOT_LPS`, the next step's predicted before it is
    run. Returns the estimate; None when the solver refuses the model itself (its own error is then
    raised by the solve, where the command reports it) or when a Ctrl-C ended the pilot (``steps``'
    ``interrupted``: the solve reports the completed horizons)."""
    H = int(horizon)
    check_model(model, "exact VI", limits)
    pilot: list = []
    spent = 0
    try:
        for t, pol, st in steps:
            pilot.append((t, len(pol), int(st.get("lps", 0))))
            spent += pilot[-1][2]
            if t >= H:
                break
            nxt = exact_vi_estimate(pilot, t + 1, model.n_states)["lps"] - spent
            if spent + nxt > EXACT_VI_PILOT_LPS:
                break
    except ResourceLimitExceeded:
        raise
    except ValueError:
        return None
    if getattr(steps, "interrupted", False):     # a Ctrl-C ended the pilot: the solve reports it
        return None
    est = exact_vi_estimate(pilot, H, model.n_states)
    what = f"exact VI to horizon {H} (estimate from its first {est['pilot_horizon']} horizons)"
    require(what, memory=est["memory"], limits=limits)
    require(what, work=est["work"], limits=limits)
    return est
