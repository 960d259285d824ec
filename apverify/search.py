"""Counterexample search: generate instances, keep violations, shrink them, save them.

For each family (``ring``, ``random``, ``xor``) a hypothesis strategy draws a generator spec and
a horizon; :func:`hypothesis.find` looks for one on which the claim's verdict is ``violated``
(or, with ``include_vacuous``, any instance whose *conclusion* fails) and shrinks it toward the
fewest states, sensors and the shortest horizon. Each counterexample is saved as an
``apverify/model@1`` file with the exact command that replays it.

The search is seeded (``seed``) and bounded in wall time (``budget_seconds``, split evenly
between families): each check runs under its family's deadline (:func:`apverify.resources.time_limit`,
polled by the engines), so one large instance cannot overrun it — a check stopped there counts as
tried (``per_family[f]["stopped"]``), not as a counterexample; shrinking a found example stops at
the same deadline (the example found so far is kept). An instance that cannot be built is
skipped, a check that raises is reported, never hidden. A ``--max-seconds`` of the command
around the search is obeyed too (the earlier deadline wins) and stops the whole search.
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass, field
from pathlib import Path

from hypothesis import HealthCheck, Phase, find, settings, strategies as st
from hypothesis.errors import NoSuchExample, Unsatisfiable

from apverify import resources
from apverify.errors import TimeLimitExceeded, UsageError

__all__ = ["FAMILIES", "family_strategy", "Counterexample", "SearchResult", "search"]

_P = [0.6, 0.7, 0.8, 0.9, 1.0]


def _ring():
    return st.integers(2, 6).flatmap(lambda n: st.tuples(
        st.just(n), st.integers(1, min(3, n)), st.sampled_from(_P), st.sampled_from([0.5, 0.7, 0.9, 1.0]),
        st.sampled_from([0.0, 0.1, 0.3]), st.sampled_from(["at_most", "exactly"]))).map(
        lambda t: f"ring:cells={t[0]},k={t[1]},p={t[2]},stay={t[3]},false_positive={t[4]},mode={t[5]}")


def _static_ring():
    """Rings in a static world (stay = 1, T = I): Theorem 5's z^{t:k} ⊥ given s^k holds exactly there."""
    return st.integers(2, 5).flatmap(lambda n: st.tuples(
        st.just(n), st.integers(1, min(3, n)), st.sampled_from(_P), st.sampled_from([0.0, 0.1, 0.3]),
        st.sampled_from(["at_most", "exactly"]))).map(
        lambda t: f"ring:cells={t[0]},k={t[1]},p={t[2]},stay=1.0,false_positive={t[3]},mode={t[4]}")


def _random():
    return st.integers(2, 4).flatmap(lambda n: st.tuples(
        st.just(n), st.integers(2, 4), st.integers(0, 10_000), st.sampled_from([0.3, 1.0, 3.0]))).flatmap(
        lambda t: st.integers(1, t[1]).map(
            lambda k: f"random:states={t[0]},sensors={t[1]},k={k},seed={t[2]},concentration={t[3]}"))


def _xor():
    return st.tuples(st.integers(2, 4), st.sampled_from([0.0, 0.05, 0.2]), st.integers(1, 3)).map(
        lambda t: f"xor:states={t[0]},noise={t[1]},k={min(t[2], 3)}")


#: Family name → strategy of generator specs.
FAMILIES = {"ring": _ring, "random": _random, "xor": _xor, "static-ring": _static_ring}


def family_strategy(name: str, max_horizon: int = 3):
    """Strategy of ``(spec, horizon)`` pairs for family ``name``."""
    if name not in FAMILIES:
        raise UsageError(f"unknown family {name!r}; known: {', '.join(FAMILIES)}")
    return st.tuples(FAMILIES[name](), st.integers(1, max_horizon))


@dataclass
class Counterexample:
    claim: str
    family: str
    spec: str
    horizon: int
    verdict: str
    result: dict
    model_file: str | None = None
    replay: str | None = None


@dataclass
class SearchResult:
    claim: str
    seed: int
    budget_seconds: float
    examples_tried: int = 0
    counterexamples: list[Counterexample] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    per_family: dict = field(default_factory=dict)


class _OutOfTime(BaseException):
    """A family's share is spent: raised through :func:`hypothesis.find` (which re-raises
    exceptions that are not ``Exception`` subclasses at once, instead of drawing up to ``max_examples``)."""


def search(claim_id: str, families=("ring", "random", "xor"), *, budget_seconds: float = 30.0,
           seed: int = 0, max_horizon: int = 3, out_dir=None, include_vacuous: bool = False,
           check_seed: int = 0, options: dict | None = None) -> SearchResult:
    """Look for instances on which ``claim_id`` fails; see the module docstring.

    The steps are :class:`_Search`'s: per family, :meth:`_Search.find_in` (hypothesis's find under
    the family's deadline, its predicate :meth:`_Search.fails`, each check by
    :meth:`_Search.evaluate`), then :meth:`_Search.record` (the counterexample, saved and with its
    replay command).

    Parameters
    ----------
    claim_id : str
        A registered claim.
    families : sequence of str
        Instance families (:data:`FAMILIES`).
    budget_seconds : float
        Wall-time budget, split between families: generation, the checks and shrinking stop at
        each family's deadline (a check is stopped inside its engine; module docstring).
    seed : int
        Seeds the search (hypothesis's random source).
    max_horizon : int
    out_dir : path, optional
        Where counterexample model files go (not written when None).
    include_vacuous : bool
        Also keep instances whose conclusion fails while a hypothesis fails (``vacuous``).
    check_seed : int
        The ``seed`` passed to each check.
    """
    from apverify.registry import load_claim

    claim = load_claim(claim_id)
    families = list(families)
    for f in families:
        family_strategy(f)
    run = _Search(claim, SearchResult(claim_id, seed, budget_seconds), dict(options or {}), include_vacuous,
                  check_seed)
    share = budget_seconds / max(1, len(families))
    rng = random.Random(seed)
    for fam in families:
        tried_before = run.res.examples_tried
        found = run.find_in(fam, max_horizon, time.time() + share, random.Random(rng.random()))
        if found is None:
            run.res.per_family[fam] = {"found": False, "tried": run.res.examples_tried - tried_before,
                                       "stopped": run.stopped_in(fam)}
            continue
        run.record(fam, *found, tried_before, out_dir)
    return run.res


class _Search:
    """The state of one :func:`search`: the claim and its options, the result being filled, the
    checks' cache, and the stops (a family's checks stopped at its deadline; the command's
    ``--max-seconds``, which stops the whole search)."""

    def __init__(self, claim, res: SearchResult, options: dict, include_vacuous: bool, check_seed: int):
        self.claim, self.res, self.options = claim, res, options
        self.include_vacuous, self.check_seed = include_vacuous, check_seed
        self.cache: dict = {}
        self.outer = None                   # the command's TimeLimitExceeded, raised again after find()
        self.by_family: dict = {}           # checks stopped at a family's deadline

    def stopped_in(self, fam) -> int:
        return self.by_family.get(fam, 0)

    def evaluate(self, item, fam=None, deadline=None):
        """The claim's result on ``(spec, horizon)`` (cached), or None: not buildable, stopped at the
        family's deadline, or raised (reported in ``res.errors``)."""
        from apverify.io import load_model

        if item in self.cache:
            return self.cache[item]
        spec, h = item
        try:
            model = load_model(spec)
        except Exception:  # noqa: BLE001 - e.g. a budget larger than the sensor count
            self.cache[item] = None
            return None
        left = None if deadline is None else max(deadline - time.time(), 1e-3)
        try:
            with resources.time_limit(left, "--budget-seconds"):
                out = self.claim.check(model, horizon=h, seed=self.check_seed, **self.options)
        except TimeLimitExceeded as exc:
            if getattr(exc, "flag", None) != "--budget-seconds":
                raise                       # the command's --max-seconds: the whole search stops
            self.by_family[fam] = self.by_family.get(fam, 0) + 1
            out = None                      # the family's share ran out inside this check
        except Exception as exc:  # noqa: BLE001 - reported, not hidden
            self.res.errors.append(f"{spec} h={h}: {type(exc).__name__}: {exc}")
            out = None
        self.res.examples_tried += 1
        self.cache[item] = out
        return out

    def fails(self, item, fam, deadline, found_during: list) -> bool:
        """hypothesis's predicate: the claim is violated on ``item`` (or, with ``include_vacuous``,
        its conclusion fails); past the deadline or after a ``--max-seconds`` stop, find() is stopped."""
        if self.outer is not None or time.time() > deadline:
            raise _OutOfTime()   # hypothesis would go on drawing up to max_examples: stop find()
        try:
            out = self.evaluate(item, fam, deadline)
        except TimeLimitExceeded as exc:   # --max-seconds: stop, raised again after find()
            self.outer = exc
            return False
        if out is None:
            return False
        bad = out.verdict == "violated" or (self.include_vacuous and out.conclusion is False)
        if bad:
            found_during.append(item)
        return bad

    def find_in(self, fam, max_horizon: int, deadline: float, rnd: random.Random):
        """The smallest failing ``(spec, horizon)`` of family ``fam`` found by its deadline, or None."""
        found_during: list = []
        cfg = settings(max_examples=10_000, deadline=None, database=None,
                       phases=[Phase.generate, Phase.shrink],
                       suppress_health_check=list(HealthCheck))
        try:
            found = find(family_strategy(fam, max_horizon), lambda item: self.fails(item, fam, deadline, found_during),
                         settings=cfg, random=rnd)
        except _OutOfTime:
            if self.outer is not None:
                raise self.outer from None
            # the share ended while shrinking: the smallest example so far
            return found_during[-1] if found_during else None
        except (NoSuchExample, Unsatisfiable):
            if self.outer is not None:
                raise self.outer
            return None
        if self.outer is not None:
            raise self.outer
        return found

    def record(self, fam, spec, h, tried_before: int, out_dir) -> None:
        """The counterexample on ``(spec, h)``: saved under ``out_dir`` (when given) with its replay command."""
        from apverify.io import load_model, save_model

        claim_id, check_seed = self.res.claim, self.check_seed
        out = self.evaluate((spec, h))
        cx = Counterexample(claim_id, fam, spec, h, out.verdict, out.to_json())
        if out_dir is not None:
            d = Path(out_dir)
            d.mkdir(parents=True, exist_ok=True)
            path = d / f"{claim_id}-{fam}-{len(self.res.counterexamples)}.json"
            save_model(load_model(spec), path)
            cx.model_file = str(path)
            opt = "".join(f" -o {k}={v}" for k, v in self.options.items())
            cx.replay = f"apverify check {claim_id} {path} --horizon {h} --seed {check_seed}{opt}"
        else:
            cx.replay = f"apverify check {claim_id} {spec} --horizon {h} --seed {check_seed}"
        self.res.counterexamples.append(cx)
        self.res.per_family[fam] = {"found": True, "tried": self.res.examples_tried - tried_before, "spec": spec,
                                    "horizon": h, "stopped": self.stopped_in(fam)}
