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
    from apverify.io import load_model, save_model

    claim = load_claim(claim_id)
    options = dict(options or {})
    families = list(families)
    for f in families:
        family_strategy(f)
    res = SearchResult(claim_id, seed, budget_seconds)
    share = budget_seconds / max(1, len(families))
    rng = random.Random(seed)
    cache: dict = {}

    stopped = {"outer": None, "by_family": {}}

    def evaluate(item, fam=None, deadline=None):
        if item in cache:
            return cache[item]
        spec, h = item
        try:
            model = load_model(spec)
        except Exception:  # noqa: BLE001 - e.g. a budget larger than the sensor count
            cache[item] = None
            return None
        left = None if deadline is None else max(deadline - time.time(), 1e-3)
        try:
            with resources.time_limit(left, "--budget-seconds"):
                out = claim.check(model, horizon=h, seed=check_seed, **options)
        except TimeLimitExceeded as exc:
            if getattr(exc, "flag", None) != "--budget-seconds":
                raise                       # the command's --max-seconds: the whole search stops
            stopped["by_family"][fam] = stopped["by_family"].get(fam, 0) + 1
            out = None                      # the family's share ran out inside this check
        except Exception as exc:  # noqa: BLE001 - reported, not hidden
            res.errors.append(f"{spec} h={h}: {type(exc).__name__}: {exc}")
            out = None
        res.examples_tried += 1
        cache[item] = out
        return out

    for fam in families:
        deadline = time.time() + share
        found_during: list = []

        def failing(item, deadline=deadline, found_during=found_during, fam=fam):
            if stopped["outer"] is not None or time.time() > deadline:
                raise _OutOfTime()   # hypothesis would go on drawing up to max_examples: stop find()
            try:
                out = evaluate(item, fam, deadline)
            except TimeLimitExceeded as exc:   # --max-seconds: stop, raised again after find()
                stopped["outer"] = exc
                return False
            if out is None:
                return False
            bad = out.verdict == "violated" or (include_vacuous and out.conclusion is False)
            if bad:
                found_during.append(item)
            return bad

        cfg = settings(max_examples=10_000, deadline=None, database=None,
                       phases=[Phase.generate, Phase.shrink],
                       suppress_health_check=list(HealthCheck))
        tried_before = res.examples_tried
        try:
            spec, h = find(family_strategy(fam, max_horizon), failing, settings=cfg,
                           random=random.Random(rng.random()))
        except _OutOfTime:
            if stopped["outer"] is not None:
                raise stopped["outer"] from None
            if found_during:            # the share ended while shrinking: the smallest example so far
                spec, h = found_during[-1]
            else:
                res.per_family[fam] = {"found": False, "tried": res.examples_tried - tried_before,
                                       "stopped": stopped["by_family"].get(fam, 0)}
                continue
        except (NoSuchExample, Unsatisfiable):
            if stopped["outer"] is not None:
                raise stopped["outer"]
            res.per_family[fam] = {"found": False, "tried": res.examples_tried - tried_before,
                                   "stopped": stopped["by_family"].get(fam, 0)}
            continue
        if stopped["outer"] is not None:
            raise stopped["outer"]
        out = evaluate((spec, h))
        cx = Counterexample(claim_id, fam, spec, h, out.verdict, out.to_json())
        if out_dir is not None:
            d = Path(out_dir)
            d.mkdir(parents=True, exist_ok=True)
            path = d / f"{claim_id}-{fam}-{len(res.counterexamples)}.json"
            save_model(load_model(spec), path)
            cx.model_file = str(path)
            opt = "".join(f" -o {k}={v}" for k, v in options.items())
            cx.replay = f"apverify check {claim_id} {path} --horizon {h} --seed {check_seed}{opt}"
        else:
            cx.replay = f"apverify check {claim_id} {spec} --horizon {h} --seed {check_seed}"
        res.counterexamples.append(cx)
        res.per_family[fam] = {"found": True, "tried": res.examples_tried - tried_before, "spec": spec,
                               "horizon": h, "stopped": stopped["by_family"].get(fam, 0)}
    return res
