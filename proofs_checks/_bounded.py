r"""Claim checks on certified value intervals (``-o method=bounds``), where the exhaustive tree cannot go.

* :func:`choose_method`: ``method`` ∈ {"tree", "bounds", "auto"}; ``auto`` takes the tree when its
  request fits the resource limits (:func:`apverify.resources.check_request`) and the Q tables over
  the 2^N subsets fit (:data:`solvers.tree.MAX_QTABLE_ELEMENTS`), the bounds otherwise.
* :class:`BoundedRun`: one :class:`solvers.value_bounds.BoundsEngine` per check, with the check's
  time budget (``budget_seconds``), a tqdm progress bar on stderr (off when stderr is not a
  terminal or with ``quiet``) that shows the current widest interval, and Ctrl-C: the intervals
  completed so far are kept and the verdict they support is returned (``interrupted`` in the
  figures).
* :func:`checked_family`: the down-closed family of sensor sets the lattice checks use, all sets of
  at most K′ sensors, implicit in size (counted before it is built); stated in the result.

Every decision made from intervals carries the method ``bounded``: a hypothesis or conclusion is
decided true only when it holds for every value inside the intervals, false only when it fails for
every value inside them (:mod:`apverify.interval_setfun`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from apverify.errors import ResourceLimitExceeded, UsageError
from apverify.kernel import n_sets_up_to, readings_sum, sets_up_to
from solvers.tree import MAX_QTABLE_ELEMENTS
from solvers.value_bounds import BoundsEngine, BoundsTooLarge

__all__ = ["METHODS", "choose_method", "BoundedRun", "checked_family", "IntervalCase", "DEFAULT_BUDGET_SECONDS"]

METHODS = ("tree", "bounds", "auto")
#: The default time budget of one check's bounds (seconds).
DEFAULT_BUDGET_SECONDS = 120.0
#: The largest lattice family the bounded checks build by default.
DEFAULT_MAX_SETS = 1500


#: ``auto`` takes the tree up to this many belief nodes per root (about 10 s of tree on 2 cores).
AUTO_TREE_NODES = 2e5


def tree_nodes(model, horizon: int) -> float:
    """(Σ_𝔞 |Z_𝔞|)^(h-1): the nodes of the exhaustive tree below one root before merging, with the
    sum over the feasible sets computed from the sensors' reading counts (elementary symmetric
    polynomials), never by listing the sets."""
    sizes = getattr(model, "sensor_sizes", None)
    if sizes is None:
        n_obs = getattr(model, "n_observations", 1)
        return float(getattr(model, "n_actions", 1) * n_obs) ** max(horizon - 1, 0)
    from apverify.conventions import feasible_sizes

    total = readings_sum(sizes, model.budget, feasible_sizes(model.budget, getattr(model, "budget_mode", "at_most")))
    total *= max(1, getattr(model, "n_movements", 0) or 1)
    return float(total) ** max(horizon - 1, 0)


def children_up_to(model, k: int, sizes=None) -> int:
    """Σ_𝔞 |Z_𝔞| over the sensor sets of at most k sensors (or of the sizes in ``sizes``): the beliefs
    one exact level creates below one belief, from the reading counts (never listing the sets)."""
    return readings_sum(getattr(model, "sensor_sizes", None) or [], k, sizes)


def require_one_level(run, model, n_beliefs: int, k: int, what: str, sizes=None) -> None:
    """Refuse (exit 2, one line naming the estimate, the limit and the flag) a bounded check whose first
    exact level below its beliefs alone exceeds the engine's node budget: neither method can run it."""
    need = n_beliefs * children_up_to(model, k, sizes)
    if need > run.engine.max_nodes:
        raise ResourceLimitExceeded(
            f"bounds: {what}: one exact level below {n_beliefs} belief(s) creates about {need:.3g} beliefs, "
            f"more than the {run.engine.max_nodes:,} the bounds engine keeps (--max-nodes, --max-memory); "
            "the exhaustive tree is larger still")


def choose_method(model, horizon: int, method: str = "auto", *, lattice: bool = True) -> str:
    """``"tree"`` or ``"bounds"`` for ``method`` (module docstring)."""
    if method not in METHODS:
        raise UsageError(f"option method: expected one of {', '.join(METHODS)}, found {method!r}")
    if method != "auto":
        return method
    from apverify import resources

    n = getattr(model, "n_elements", None)
    if lattice and n is not None and n > MAX_QTABLE_ELEMENTS:
        return "bounds"
    try:
        resources.check_request(model, horizon)
    except ResourceLimitExceeded:
        return "bounds"
    if tree_nodes(model, horizon) > AUTO_TREE_NODES:
        return "bounds"
    return "tree"


def checked_family(model, k_prime=None, max_sets: int = DEFAULT_MAX_SETS) -> tuple[list, int]:
    """``(sets, K′)``: every sensor set of at most K′ sensors. Default K′: the largest k ≤
    min(N, K + 2) whose family has at most ``max_sets`` sets (at least min(N, K), so the feasible
    sets themselves are always in)."""
    N, K = model.n_sensors, model.budget
    if k_prime is None:
        k_prime = min(N, K)
        for k in range(min(N, K + 2), min(N, K), -1):
            if n_sets_up_to(N, k) <= max_sets:
                k_prime = k
                break
    k_prime = int(k_prime)
    if not 1 <= k_prime <= N:
        raise UsageError(f"option k_prime: expected an integer in [1, {N}], found {k_prime}")
    count = n_sets_up_to(N, k_prime)
    from apverify import resources

    resources.require(f"the lattice family of {count:,} sensor sets (|a| <= {k_prime})", nodes=count)
    return [s for block in sets_up_to(N, k_prime) for s in block], k_prime


@dataclass
class IntervalCase:
    """Q_t(b, ·) on a family of sets, known up to intervals."""

    t: int
    index: int
    belief: np.ndarray
    policy: object
    lower: np.ndarray
    upper: np.ndarray
    depth: int
    #: the exact expansion reached the horizon: the widths are rounding allowances only
    complete: bool = False

    @property
    def label(self) -> str:
        return f"{self.policy.q_label}_{self.t}(b{self.index})"


class BoundedRun:
    """The bounds of one check: engine, time budget, progress and interruption (module docstring)."""

    def __init__(self, model, *, terminal=None, budget_seconds=None, quiet: bool = False, max_nodes=None,
                 n_tasks: float = 1):
        from apverify import resources

        if budget_seconds is None:
            budget_seconds = DEFAULT_BUDGET_SECONDS
        if not (isinstance(budget_seconds, (int, float)) and not isinstance(budget_seconds, bool)
                and budget_seconds > 0):
            raise UsageError(f"option budget_seconds: expected a number > 0, found {budget_seconds!r}")
        self.start = time.monotonic()
        self.budget = float(budget_seconds)
        self.deadline = self.start + self.budget
        lim = resources.current()
        self.max_nodes = int(max_nodes or min(getattr(lim, "max_nodes", 3_000_000), 3_000_000))
        self.model = model
        self.terminal = terminal
        self.engine = BoundsEngine(model, terminal=terminal, max_nodes=self.max_nodes, deadline=None,
                                   max_memory=getattr(lim, "max_memory", None))
        self.interrupted = False
        self.notes: list = []
        self.n_tasks = max(1.0, float(n_tasks))   # total weight of the tasks announced
        self.done = 0.0
        self._bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=self.n_tasks, file=sys.stderr, desc="bounds", leave=False)

    def _task_deadline(self, weight: float) -> float:
        """The task's share of the time left: its weight over the weight of the tasks still to run."""
        left = self.deadline - time.monotonic()
        return time.monotonic() + max(left * weight / max(self.n_tasks - self.done, weight), 0.05)

    def _run(self, fn, weight: float = 1.0):
        eng = self.engine
        if self.interrupted or time.monotonic() > self.deadline:
            self.done += weight
            return None
        eng.deadline = self._task_deadline(weight)
        try:
            out = fn()
        except KeyboardInterrupt:
            self.interrupted = True
            self.notes.append("interrupted (Ctrl-C): the verdict rests on the intervals completed before it")
            return None
        except BoundsTooLarge as exc:
            self.notes.append(str(exc))
            return None
        finally:
            self.done += weight
            if self._bar is not None:
                self._bar.update(weight)
        if out is not None and out.interrupted:
            self.interrupted = True
            self.notes.append("interrupted (Ctrl-C): the verdict rests on the intervals completed before it")
        if self._bar is not None and out is not None:
            self._bar.set_postfix(width=f"{float(np.max(out.width)):.3g}", depth=out.depth)
        return out

    def again(self, fn):
        """A second attempt at a task with all the time left (after every task had its share), or None."""
        if self.interrupted or time.monotonic() > self.deadline - 0.05:
            return None
        saved, n_notes = (self.n_tasks, self.done), len(self.notes)
        self.n_tasks, self.done = 1.0, 0.0          # the task's share is then the whole time left
        bar, self._bar = self._bar, None
        try:
            out = self._run(fn, 1.0)
        finally:
            (self.n_tasks, self.done), self._bar = saved, bar
        if out is None and not self.interrupted:
            del self.notes[n_notes:]                # the first attempt's intervals stand: nothing to report
        return out

    def values(self, B, t: int, kind: str, policy=None, weight: float = 1.0):
        """:class:`solvers.value_bounds.Bounds` of V_t at B, or None (out of time, too large, interrupted)."""
        return self._run(lambda: self.engine.values(B, t, kind, policy=policy), weight)

    def q_values(self, B, t: int, sets, kind: str, policy=None, weight: float = 1.0):
        """Bounds of Q_t(b, 𝔞) for the sets, or None."""
        return self._run(lambda: self.engine.q_values(B, t, sets, kind, policy=policy), weight)

    def close(self) -> dict:
        if self._bar is not None:
            self._bar.close()
        return {"method": "bounded", "budget_seconds": self.budget,
                "seconds": round(time.monotonic() - self.start, 3), "nodes": int(self.engine.nodes),
                "greedy_fallbacks": int(self.engine.greedy_fallbacks), "interrupted": self.interrupted,
                "notes": list(dict.fromkeys(self.notes))}


def kind_of(spec) -> tuple[str, object]:
    """The engine's kind and policy for a check's :class:`~proofs_checks._common.PolicySpec`."""
    if spec.kind in ("optimal", "greedy"):
        return spec.kind, None
    return "policy", spec.fn


def interval_cases(run: BoundedRun, beliefs, horizon: int, specs, sets) -> tuple[list, list]:
    """Every (t, belief, value function) case of Q_t on ``sets`` as an :class:`IntervalCase`;
    and the cases that could not be bounded (out of time or too large), as ``(t, spec)`` pairs."""
    B = np.asarray(beliefs, float)
    done: dict = {}
    for t in range(1, horizon + 1):
        for j, spec in enumerate(specs):
            kind, pol = kind_of(spec)
            done[t, j] = run.q_values(B, t, sets, kind, pol, weight=len(B))
    # every task had its share of the time; the time the quick ones left goes to the others, the
    # smallest t first (the intersection of two sound intervals is sound)
    for (t, j), bd in sorted(done.items()):
        if bd is not None and bd.complete:
            continue
        kind, pol = kind_of(specs[j])
        nb = run.again(lambda: run.engine.q_values(B, t, sets, kind, policy=pol))
        if nb is None:
            continue
        if bd is not None:
            nb.lower, nb.upper = np.maximum(bd.lower, nb.lower), np.minimum(bd.upper, nb.upper)
            nb.depth, nb.complete = max(bd.depth, nb.depth), bool(bd.complete or nb.complete)
        done[t, j] = nb
    if all(bd is not None for bd in done.values()):
        # a first attempt that got nothing in its share was bounded by the second: nothing is missing
        run.notes[:] = [x for x in run.notes if not x.startswith("bounds: not even one exact level")]
    cases, missing = [], []
    for (t, j), bd in sorted(done.items()):
        spec = specs[j]
        if bd is None:
            missing.extend((t, spec.name, i) for i in range(len(B)))
            continue
        cases.extend(IntervalCase(t, i, b, spec, bd.lower[i], bd.upper[i], bd.depth, bool(bd.complete))
                     for i, b in enumerate(B))
    return cases, missing


def lattice_family(model, k_prime=None) -> tuple[list, int, bool]:
    """``(sets, K′, full)`` for a check whose *hypotheses* are lattice properties over every subset
    of A⁺ (the paper's domain of Q(b, ·)): K′ = N by default when all 2^N sets fit
    :data:`DEFAULT_MAX_SETS`, else :func:`checked_family`'s default; ``full`` tells whether the family
    is the whole lattice. On a smaller family a property can be refuted (a failing inequality among
    its sets fails on the lattice) but not established (:func:`on_family`)."""
    N = model.n_sensors
    if k_prime is None and 2 ** N <= DEFAULT_MAX_SETS:
        k_prime = N
    sets, kp = checked_family(model, k_prime)
    return sets, kp, kp == N


def on_family(status: str, full: bool) -> str:
    """A lattice property decided on a family of sets, as a status of the property on the whole
    lattice: ``holds`` only when the family is the lattice; ``fails`` and ``undecided`` as they are."""
    return status if (status != "holds" or full) else "undecided"


def feasible_sample(model, max_sets: int = 2000) -> tuple[list, int]:
    """``(sets, count)``: the feasible sensor sets (at most ``max_sets`` of them, by size then
    lexicographically) and how many there are, counted without listing them."""
    from math import comb

    from apverify.conventions import feasible_sizes
    from apverify.kernel import sets_of_size

    N = model.n_sensors
    sizes = list(feasible_sizes(model.budget, getattr(model, "budget_mode", "at_most")))
    count = sum(comb(N, k) for k in sizes if k <= N)
    out = []
    for k in sizes:
        for block in sets_of_size(N, k, block=max_sets):
            out.extend(block[: max_sets - len(out)])
            if len(out) >= max_sets:
                return out, count
    return out, count


def convexity_for_all_policies(run: BoundedRun, model, beliefs, horizon: int, *, tol: float = 1e-9):
    r"""":math:`V^\pi_t` convex for all t, π" (Theorems 6 and 7) decided from certified intervals,
    as :func:`proofs_checks._common.convexity_for_all_policies` decides it on the tree: holds
    (structural) with one feasible sensor set; otherwise a constructed policy — sensor set
    :math:`\mathfrak a_m` at the midpoint :math:`b_m` of b and c, :math:`\mathfrak a_1` at b and
    :math:`\mathfrak a_2` at c, then optimal — has :math:`V^\pi_1(b_m) - \tfrac12[V^\pi_1(b) +
    V^\pi_1(c)] = Q^*_1(b_m, \mathfrak a_m) - \tfrac12[Q^*_1(b, \mathfrak a_1) + Q^*_1(c, \mathfrak a_2)]`
    for any three sets; with the best lower end at :math:`b_m` and the smallest upper ends at b and
    c, a gap above the band for every value inside the intervals **fails, bounded**. The sets tried
    are the feasible ones (up to 2000 of them: any sets give a valid policy); t = 1, and t = 2 when
    the horizon allows it (with V_0 = 0, Q_1 does not depend on the set)."""
    from apverify import setfun
    from apverify.claims import Hypothesis
    from proofs_checks._common import fl, rho_convex

    name = "V^pi_t convex for all t, pi"
    status, why = rho_convex(model)
    if status != "holds":
        return Hypothesis(name, "undecided", why, "exact", {"policies": "every policy"})
    sets, count = feasible_sample(model)
    if count == 1:
        return Hypothesis(name, "holds",
                          f"one feasible sensor set, so every policy is the same open-loop policy; its V_t is convex "
                          f"by induction ({why}; each E_z V_(t-1)(b^z) is a perspective of a convex function at a "
                          "linear image of b)", "exact", {"policies": "every policy", "beliefs": "every belief"})
    B = np.asarray(beliefs, float)
    S = B.shape[1]
    u = np.full(S, 1.0 / S)
    near = -np.inf
    for t, i, eps, target in ((t, i, eps, target) for t in range(1, min(horizon, 2) + 1) for i in range(len(B))
                              for eps in (0.5, 0.1) for target in (u, *np.eye(S)[:3])):
        b = B[i]
        c = (1 - eps) * b + eps * target
        if np.allclose(c, b):
            continue
        pts = np.vstack([b, c, (b + c) / 2])
        bd = run.q_values(pts, t, sets, "optimal", weight=1.0)
        if bd is None:
            return Hypothesis(name, "undecided", "the constructed policy's values were not bounded within the "
                              "budget", "bounded", {"policies": "every policy"})
        gap = float(np.max(bd.lower[2]) - 0.5 * (np.min(bd.upper[0]) + np.min(bd.upper[1])))
        scale = float(np.max(np.abs(np.r_[bd.lower.ravel(), bd.upper.ravel()])))
        st = setfun.decide_at_most(gap, 0.0, scale, tol=tol)
        if st == "fails":
            d = "the uniform belief" if target is u else f"the vertex {model.states[int(np.argmax(target))]}"
            return Hypothesis(
                name, "fails",
                f"a policy that takes the best sensor set at b_m = (b{i} + c)/2 and the worst at b{i} and at "
                f"c = {1 - eps:g} b{i} + {eps:g} d, d {d} (then optimal) has V^pi_{t}(b_m) at least {gap:.4g} "
                f"above its chord (certified intervals over {len(sets)} of the {count} feasible sets)",
                "bounded", {"policies": "a constructed belief policy",
                            "beliefs": f"b{i} and c = {[fl(x, 6) for x in c]}", "t": str(t)})
        near = max(near, gap)
    return Hypothesis(name, "undecided",
                      f"no constructed switching policy shows a gap beyond the intervals' widths (largest certified "
                      f"gap {near:.3g}); 'for all pi' cannot be enumerated", "bounded", {"policies": "every policy"})
