"""The interface of a claim check and its verdict (``DESIGN.md`` §3).

A :class:`Claim` states one result of the paper, decides its hypotheses on an instance, measures
its conclusion and returns a :class:`CheckResult`. Each :class:`Hypothesis` is three-valued —
``holds``, ``fails`` or ``undecided`` — with the ``method`` that decided it (``exact``: by exact
arithmetic, exhaustive enumeration or a structural theorem; ``certified``: a proof-carrying bound;
``bounded``: decided from sound value intervals (:mod:`solvers.value_bounds`), like ``certified``;
``sampled``: a random sample, which can refute but never prove, so a sampled ``holds`` is stored
as ``undecided``; ``assumed``: taken as given by the caller) and its ``scope`` (which policies,
beliefs and t it was decided on). The verdict (:func:`decide`):

``vacuous``
    some hypothesis fails (the conclusion is still measured and reported);
``inconclusive``
    no hypothesis fails but one is undecided, or the conclusion could not be decided (a float within
    the tolerance band of :mod:`apverify.setfun`), or not measured at all (e.g. a
    tree too large, :class:`apverify.errors.TreeTooLarge`); the reason is in the result;
``holds``
    every hypothesis holds — decided exactly or certified, or assumed by the caller — and the
    conclusion was measured true *on the checked domain*, which the result states
    (``CheckResult.domain``, and in the reason): the horizons, beliefs and value functions measured,
    not "for all b" or "for all π" unless the check enumerates or proves them;
``violated``
    the same, every hypothesis decided (none assumed), and the conclusion was measured false: a
    counterexample to the theorem as the paper states it, with a witness;
``violated-if-assumed``
    the conclusion was measured false and every hypothesis holds, but one or more only because the
    caller assumed it (``method="assumed"``): a conditional statement ("if the assumption held, this
    would be a counterexample"), never a counterexample to the paper. It is counted apart in every
    report, exits 0, and its reason shows the tool's own measurement of each assumed hypothesis
    next to it (:func:`assumption_text`), which may refute the assumption.

A ``holds`` reached with an assumed hypothesis says so in its reason ("holds if the assumed ...").

The conclusion is measured whatever the hypotheses give, and reported with the tolerance that
judged it (``CheckResult.tolerance``).

Each check has a ``source`` (:data:`SOURCES`): ``paper`` when its statement is one the paper makes, so that
``violated`` reads "the paper is wrong here"; ``diagnostic`` when apverify formulates the statement (about
the paper's hypotheses, models or algorithms), so that ``violated`` means only that statement fails on the
instance. Every result carries it, and every count of verdicts (suite summary and report, sweeps) separates
the two. A :class:`Claim` subclass is a diagnostic unless it sets ``source = "paper"`` deliberately.

Claims are registered under the entry-point group ``apverify.checks`` with their id
(``thm1-rho-to-ir``, ``thm4-greedy-bound``, ...) and run by ``apverify check CLAIM MODEL``. Two
outcomes are handled for every claim by :class:`Claim` itself: a model without sensors (a plain
POMDP) given to a claim about sensor sets is ``vacuous`` with the failed hypothesis "the model has
sensors", and a :class:`~apverify.errors.TreeTooLarge` raised while checking is ``inconclusive``
with its message.
"""

from __future__ import annotations

import math

import json
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

__all__ = ["VERDICTS", "CONDITIONAL", "assumption_text", "Option", "COMMON_OPTIONS", "RESERVED_OPTIONS", "STATUSES", "METHODS", "SOURCES", "SOURCE_LABELS", "Hypothesis", "CheckResult", "Claim",
           "decide", "instance_info", "assert_claim", "source_label", "source_of", "source_tag"]

VERDICTS = ("holds", "violated", "vacuous", "inconclusive", "violated-if-assumed")
#: The verdict of a measured failure whose hypotheses hold only because some were assumed (module docstring).
CONDITIONAL = "violated-if-assumed"
#: What a check's statement is (``Claim.source``, ``CheckResult.source``, ``"source"`` in the JSON):
#: ``paper`` — a theorem, lemma or stated equality of the paper, as the paper states it, so that its
#: ``violated`` is a counterexample to the paper; ``diagnostic`` — a statement apverify formulates about the
#: paper's hypotheses, models or algorithms (e.g. "eq. 16 implies Theorem 5's hypothesis"), so that its
#: ``violated`` says that statement is false on the instance, not that the paper is wrong. The classification
#: of every built-in check, with the paper's text behind it, is in ``docs/claims.md``.
SOURCES = ("paper", "diagnostic")
#: How counts and lines name each source.
SOURCE_LABELS = {"paper": "claims of the paper", "diagnostic": "diagnostics (not claims of the paper)"}


def source_label(source: str) -> str:
    """``"claims of the paper"`` or ``"diagnostics (not claims of the paper)"``."""
    return SOURCE_LABELS[source]


def source_of(claim_id: str) -> str:
    """``"paper"`` or ``"diagnostic"``: the ``source`` of the check registered as ``claim_id``; an object
    without one, or an id no longer registered (an old report's), is a diagnostic (never counted with the
    paper's claims). A check that is registered but fails to load is an error, never filed as a
    diagnostic: :class:`ImportError` naming the check, chained to the cause."""
    from apverify import registry
    from apverify.errors import UsageError

    try:
        obj = registry.get("check", claim_id)
    except UsageError:         # not registered (any more): not counted with the paper's claims
        return "diagnostic"
    except Exception as exc:   # registered, but its module does not load: loud
        raise ImportError(f"check {claim_id!r} is registered but fails to load: "
                          f"{type(exc).__name__}: {exc}") from exc
    source = getattr(obj, "source", "diagnostic")
    return source if source in SOURCES else "diagnostic"
#: The values of a hypothesis.
STATUSES = ("holds", "fails", "undecided")
#: How a hypothesis was decided (module docstring).
METHODS = ("exact", "certified", "bounded", "sampled", "assumed")


@dataclass
class Hypothesis:
    """One hypothesis of a claim, decided on the instance.

    ``status`` is one of :data:`STATUSES` (``True``/``False`` are read as ``holds``/``fails``);
    ``method`` one of :data:`METHODS`; ``scope`` says what it was decided on (keys such as
    ``policies``, ``beliefs``, ``t``). A ``holds`` reached by sampling is stored as ``undecided``:
    a sample that does not refute a statement does not prove it.
    """

    name: str
    status: str | bool
    reason: str
    method: str = "exact"
    scope: dict = field(default_factory=dict)

    def __post_init__(self):
        if isinstance(self.status, (bool, np.bool_)):
            self.status = "holds" if self.status else "fails"
        if self.status not in STATUSES:
            raise ValueError(f"Hypothesis.status: expected one of {STATUSES}, found {self.status!r}")
        if self.method not in METHODS:
            raise ValueError(f"Hypothesis.method: expected one of {METHODS}, found {self.method!r}")
        if self.status == "holds" and self.method == "sampled":
            self.status = "undecided"
            self.reason += " (not refuted by the sample, which cannot prove it: undecided)"
        self.scope = dict(self.scope or {})

    @property
    def holds(self) -> bool:
        """Decided true (exactly, certified, or assumed by the caller)."""
        return self.status == "holds"

    @property
    def fails(self) -> bool:
        return self.status == "fails"

    def line(self) -> str:
        """``name: status (method; scope) — reason`` for terminals and reports."""
        scope = "; ".join(f"{k}: {v}" for k, v in self.scope.items())
        how = self.method + (f"; {scope}" if scope else "")
        return f"{self.name}: {self.status.upper() if self.status != 'holds' else 'holds'} ({how}) — {self.reason}"


def decide(hypotheses: list[Hypothesis], conclusion: bool | None) -> str:
    """The verdict: any hypothesis fails → ``vacuous``; else any undecided (or no conclusion) →
    ``inconclusive``; else ``holds`` from a true conclusion, and from a false one ``violated`` — or
    ``violated-if-assumed`` when some hypothesis holds only because it was assumed."""
    if any(h.status == "fails" for h in hypotheses):
        return "vacuous"
    if conclusion is None or any(h.status != "holds" for h in hypotheses):
        return "inconclusive"
    if conclusion:
        return "holds"
    return CONDITIONAL if any(h.method == "assumed" for h in hypotheses) else "violated"


def assumption_text(hypotheses) -> str:
    """``"assumed: NAME (measured: fails — reason)"`` for each assumed hypothesis, the tool's own
    measurement of it shown next to the assumption (``""`` when none was assumed)."""
    parts = []
    for h in hypotheses:
        if h.method != "assumed":
            continue
        measured = h.scope.get("measured")
        why = h.scope.get("measured_reason", "")
        m = f"measured: {measured.upper() if measured == 'fails' else measured}" if measured else "not measured"
        refuted = " — the assumption is refuted by the tool's own measurement" if measured == "fails" else ""
        parts.append(f"{h.name} ({m}{': ' + why if why else ''}{refuted})")
    return ("assumed: " + "; ".join(parts)) if parts else ""


def instance_info(model, **extra) -> dict:
    """A JSON-ready description of the instance a check ran on."""
    info = {"model": model.name, "states": model.n_states, "discount": float(model.discount)}
    for attr in ("n_sensors", "budget", "budget_mode", "n_movements"):
        if hasattr(model, attr):
            info[attr.removeprefix("n_")] = getattr(model, attr)
    info["actions"] = model.n_actions if hasattr(model, "n_actions") else len(model.action_list())
    if model.belief_reward is not None:
        info["belief_reward"] = model.belief_reward.to_json()
    info.update(extra)
    return info


@dataclass
class CheckResult:
    """The outcome of a claim check.

    Attributes
    ----------
    claim : str
        The claim id.
    verdict : str
        One of :data:`VERDICTS`.
    statement : str
        The claim as the paper states it (with its equation).
    hypotheses : list of Hypothesis
    conclusion : bool or None
        Whether the conclusion was measured true (regardless of the hypotheses).
    figures : dict
        Measured numbers: worst ratio, largest difference, ε found vs allowed, counts.
    instance : dict
        The model and parameters (see :func:`instance_info`).
    seed : int or None
    witness : dict or None
        For a failed conclusion: the beliefs, sets and numbers that show it.
    notes : list of str
        What was measured and how (sampling, tolerances), in words.
    tolerance : dict
        How the conclusion was judged: ``value``, ``kind`` (relative/absolute) and ``applies_to``.
    reason : str
        One line: why this verdict (the failed or undecided hypothesis, the limit hit, or the
        conclusion's worst figure).
    domain : str
        What the conclusion was measured on (horizons, beliefs, value functions): a ``holds`` covers
        this domain only.
    source : str
        ``"paper"`` or ``"diagnostic"`` (:data:`SOURCES`): whether the statement is the paper's.
    """

    claim: str
    verdict: str
    statement: str
    hypotheses: list[Hypothesis]
    conclusion: bool | None
    figures: dict = field(default_factory=dict)
    instance: dict = field(default_factory=dict)
    seed: int | None = None
    witness: dict | None = None
    notes: list[str] = field(default_factory=list)
    tolerance: dict = field(default_factory=dict)
    reason: str = ""
    domain: str = ""
    source: str = "diagnostic"

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict: expected one of {VERDICTS}, found {self.verdict!r}")
        if self.source not in SOURCES:
            raise ValueError(f"source: expected one of {SOURCES}, found {self.source!r}")
        if not self.reason:
            self.reason = verdict_reason(self.verdict, self.hypotheses, self.conclusion)

    @property
    def exit_code(self) -> int:
        """1 for a violation, 0 otherwise — ``violated-if-assumed`` included, a conditional statement
        and not a counterexample (``apverify check`` exits with it)."""
        return 1 if self.verdict == "violated" else 0

    def to_json(self) -> dict:
        from apverify.results import to_jsonable

        d = asdict(self)
        d["hypotheses"] = [dict(asdict(h), holds=h.holds) for h in self.hypotheses]
        return to_jsonable(d)

    def summary(self) -> str:
        """A few lines for the terminal."""
        lines = [f"{self.claim}{source_tag(self.source)}: {self.verdict.upper()} — {self.reason}",
                 f"  {'claim' if self.source == 'paper' else 'diagnostic'}: {self.statement}"]
        for h in self.hypotheses:
            lines.append(f"  hypothesis {h.line()}")
        concl = {True: "true", False: "FALSE", None: "undecided (not measured, or within the tolerance band)"}[self.conclusion]
        tol = f" (judged with {_tol_text(self.tolerance)})" if self.tolerance else ""
        lines.append(f"  conclusion: {concl}{tol}")
        if self.domain:
            lines.append(f"  domain: {self.domain}")
        for k, v in self.figures.items():
            lines.append(f"  {k}: {json.dumps(_short(v))}")
        if self.witness:
            lines.append(f"  witness: {json.dumps(_short(self.witness))}")
        for n in self.notes:
            lines.append(f"  note: {n}")
        return "\n".join(lines)


def source_tag(source: str) -> str:
    """``""`` for a claim of the paper, ``" (diagnostic, not a claim of the paper)"`` otherwise."""
    return "" if source == "paper" else " (diagnostic, not a claim of the paper)"


def _tol_text(tol: dict) -> str:
    parts = [f"{tol.get('kind', '')} tolerance {tol.get('value')}".strip()]
    if tol.get("applies_to"):
        parts.append(str(tol["applies_to"]))
    if tol.get("floor"):
        parts.append("never below the " + str(tol["floor"]))
    return ", ".join(parts)


def verdict_reason(verdict: str, hypotheses, conclusion) -> str:
    """A one-line reason for a verdict from its hypotheses and conclusion."""
    failed = [h for h in hypotheses if h.status == "fails"]
    if verdict == "vacuous" and failed:
        return "hypothesis fails: " + "; ".join(f"{h.name} ({h.method})" for h in failed)
    undecided = [h for h in hypotheses if h.status == "undecided"]
    if verdict == "inconclusive":
        if undecided:
            return "hypothesis undecided: " + "; ".join(f"{h.name} ({h.method})" for h in undecided)
        return "the conclusion could not be decided (not measured, or within the tolerance band)"
    assumed = assumption_text(hypotheses)
    if verdict == CONDITIONAL:
        return f"conclusion measured false, a counterexample only if the assumed hypotheses hold; {assumed}"
    if verdict == "violated":
        return "every hypothesis decided true, conclusion measured false"
    if assumed:
        return f"conclusion measured true, with hypotheses assumed; {assumed}"
    return "every hypothesis decided true, conclusion measured true"


def _short(v):
    from apverify.results import to_jsonable

    v = to_jsonable(v)
    if isinstance(v, float):
        return round(v, 10)
    if isinstance(v, list) and len(v) > 12:
        return v[:12] + ["..."]
    if isinstance(v, dict):
        return {k: _short(x) for k, x in v.items()}
    return v


# --------------------------------------------------------------------------- options of a check

def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


@dataclass(frozen=True)
class Option:
    """One option of a check: its ``kind``, range and meaning (listed by ``apverify check --options CLAIM``).

    ``kind`` is ``"int"`` (an integer ≥ ``minimum``), ``"tol"`` (a number ≥ 0; 0 only with ``exact=True``),
    ``"number"``, ``"bool"``, ``"choice"`` (one of ``choices``), ``"choice-or-number"``, ``"str-or-number"``,
    ``"families"`` (a string or a list), ``"names"`` (a list of strings), ``"python"`` (a callable: the
    Python API only, never a command-line value) or ``"any"``.
    """

    name: str
    kind: str
    meaning: str = ""
    minimum: float | None = None
    choices: tuple = ()

    def describe(self) -> str:
        rng = {"int": f"integer >= {self.minimum:g}" if self.minimum is not None else "integer",
               "tol": "number >= 0 (0: exact arithmetic only)", "number": "number", "bool": "true or false",
               "choice": "one of " + ", ".join(map(str, self.choices)),
               "choice-or-number": "one of " + ", ".join(map(str, self.choices)) + " or a number",
               "str-or-number": "a name or a number", "families": "a string (families joined by +) or a list",
               "names": "a list of hypothesis names", "python": "a Python callable (Python API only)",
               "positive": "number > 0", "any": "a JSON value"}.get(self.kind, self.kind)
        return f"{self.name:18s} {rng:44s} {self.meaning}"

    def check(self, value, claim_id: str, options: dict) -> None:
        """Raise a one-line :class:`~apverify.errors.UsageError` unless ``value`` fits this option."""
        from apverify.errors import UsageError

        def bad(expected):
            raise UsageError(f"{claim_id}: option {self.name}: expected {expected}, found {value!r}")

        k = self.kind
        if value is None and k not in ("int", "bool"):
            return
        if k == "int":
            if not _is_int(value) or (self.minimum is not None and value < self.minimum):
                bad(f"an integer >= {self.minimum:g}" if self.minimum is not None else "an integer")
        elif k == "tol":
            if not _is_number(value) or not value >= 0:
                bad("a number >= 0 (a relative tolerance)")
            if value == 0 and options.get("exact") is not True:
                raise UsageError(f"{claim_id}: option tol=0 means exact comparison, allowed only in exact (Fraction) "
                                 "arithmetic (-o exact=true where the check offers it); give tol > 0")
        elif k == "number":
            if not _is_number(value):
                bad("a number")
        elif k == "positive":
            if not _is_number(value) or not value > 0 or not math.isfinite(value):
                bad("a number > 0")
        elif k == "bool":
            if not isinstance(value, (bool, np.bool_)):
                bad("true or false")
        elif k == "choice":
            if value not in self.choices:
                bad("one of " + ", ".join(map(repr, self.choices)) + _suggest(value, self.choices))
        elif k == "choice-or-number":
            if not _is_number(value) and value not in self.choices:
                bad("one of " + ", ".join(map(repr, self.choices)) + " or a number" + _suggest(value, self.choices))
        elif k == "str-or-number":
            if not (_is_number(value) or isinstance(value, str)):
                bad("a name or a number")
        elif k == "families":
            if not isinstance(value, (str, list, tuple)):
                bad("a string (families joined by +) or a list")
        elif k == "names":
            if isinstance(value, str) or not isinstance(value, (list, tuple, set, frozenset)) \
                    or not all(isinstance(x, str) for x in value):
                bad("a list of hypothesis names (strings)")
        elif k == "python":
            if not callable(value):
                bad("a Python callable (Python API only; there is no command-line form)")


def _suggest(word, candidates) -> str:
    import difflib

    near = difflib.get_close_matches(str(word), [str(c) for c in candidates], n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


#: Options shared by many checks, declared once (a check's own ``options`` add to or override them).
COMMON_OPTIONS = {o.name: o for o in (
    Option("tol", "tol", "relative tolerance of the conclusion's comparisons (never below their rounding floor)"),
    Option("beliefs", "int", "beliefs sampled besides the initial one (nested: more never drops one)", 0),
    Option("n_open_loop", "int", "sampled open-loop policies", 0),
    Option("n_adaptive", "int", "sampled adaptive policies", 0),
    Option("n_pairs", "int", "sampled chords per value function and t (convexity)", 0),
    Option("max_nodes", "int", "largest belief-tree level built", 1),
    Option("terminal", "choice", "terminal value V_0: rho (the paper) or zero (pomdp-solve)", choices=("rho", "zero")),
    Option("shift", "choice-or-number", "constant added to rho", choices=("none", "paper", "corrected")),
    Option("assume", "names", "hypotheses taken as given (the verdict becomes conditional: violated-if-assumed)"),
    Option("inject", "python", "inject(name, t, policy, table) -> table, for negative controls"),
    Option("naive", "python", "a naive evaluator to compare with"),
    Option("exact", "bool", "exact (Fraction) arithmetic"),
    Option("roundtrip", "bool", "also check the reduction's round trip"),
    Option("method", "choice", "tree: the exhaustive tree; bounds: certified value intervals; auto: the tree where it fits",
           choices=("auto", "tree", "bounds")),
    Option("budget_seconds", "positive", "time budget of the bounds (also --budget-seconds); default 120"),
    Option("quiet", "bool", "no progress bar on stderr (also --quiet)"),
    Option("k_prime", "int", "bounds: the lattice family is every set of at most k_prime sensors", 1),
)}
#: Keywords of ``check`` that are not ``-o`` options (they have their own command-line flags).
RESERVED_OPTIONS = {"horizon": "--horizon", "seed": "--seed", "model": "the MODEL argument"}


class Claim(ABC):
    """A claim of the paper (or a diagnostic about it) as an executable check.

    Subclasses set ``id``, ``title``, ``statement`` (quoting the paper's equation),
    ``reference`` (section / theorem / equation) and ``source``, and implement :meth:`check`.
    ``source = "paper"`` only for a statement the paper makes, as it makes it; the default,
    ``"diagnostic"``, keeps an unclassified check out of the paper's counts.
    """

    id: str = ""
    title: str = ""
    statement: str = ""
    reference: str = ""
    #: ``"paper"`` or ``"diagnostic"`` (:data:`SOURCES`, module docstring).
    source: str = "diagnostic"
    #: Whether the claim is about sensor sets (an :class:`~apverify.model.ActivePerceptionPOMDP`).
    requires_sensors: bool = True
    #: How the conclusion is judged by default (``CheckResult.tolerance``).
    tolerance: dict = {}
    #: The check's own :class:`Option` declarations, added to :data:`COMMON_OPTIONS` (same name: this one).
    #: Every keyword of :meth:`check` is an option; one declared nowhere is typed from its default.
    options: dict = {}
    #: Whether a keyword outside the declared options is refused even when :meth:`check` takes ``**options``
    #: (the built-in checks refuse them; a plug-in that reads its own ``**options`` may set ``False``).
    strict_options: bool = True

    @classmethod
    def option_specs(cls) -> dict:
        """``{name: Option}``: every keyword option of :meth:`check` (not ``horizon``/``seed``), declared in
        :attr:`options` or :data:`COMMON_OPTIONS`, or typed from its default (an int → an integer ≥ 0,
        a bool → a boolean, a string → a name or a number, an int ``policies`` → an integer ≥ 0, a
        string ``policies`` → families)."""
        import inspect

        out = {}
        for i, (name, p) in enumerate(inspect.signature(cls.check).parameters.items()):
            if i < 2 or p.kind not in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD) or name in RESERVED_OPTIONS:
                continue   # self, model
            d = p.default
            if name in cls.options:
                out[name] = cls.options[name]
            elif name == "policies":
                out[name] = Option(name, "int", "policies sampled", 0) if _is_int(d) else \
                    Option(name, "families", "value functions measured: all, proof, or families joined by +")
            elif name in COMMON_OPTIONS:
                out[name] = COMMON_OPTIONS[name]
            elif isinstance(d, bool):
                out[name] = Option(name, "bool")
            elif _is_int(d):
                out[name] = Option(name, "int", "", 0)
            elif isinstance(d, str):
                out[name] = Option(name, "str-or-number")
            else:
                out[name] = Option(name, "any")
        return out

    @classmethod
    def validate_options(cls, options: dict, *, command_line: bool = False) -> None:
        """Refuse, before any work, an option the check does not declare ("did you mean") or a value
        outside its range, with a one-line :class:`~apverify.errors.UsageError`. ``command_line``:
        ``horizon`` and ``seed`` are flags, not ``-o`` options."""
        from apverify.errors import UsageError

        import inspect

        specs = cls.option_specs()
        open_ended = not cls.strict_options and any(
            p.kind == p.VAR_KEYWORD for p in inspect.signature(cls.check).parameters.values())
        for name, value in options.items():
            if command_line and name in RESERVED_OPTIONS:
                raise UsageError(f"{cls.id}: option {name}: give it as {RESERVED_OPTIONS[name]}, not -o {name}=...")
            if name not in specs and open_ended:
                continue
            if name not in specs:
                raise UsageError(f"{cls.id}: unknown option {name!r}{_suggest(name, specs)}; its options: "
                                 f"{', '.join(sorted(specs))} (apverify check --options {cls.id})")
            specs[name].check(value, cls.id, options)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if cls.source not in SOURCES:
            raise TypeError(f"{cls.__name__}.source: expected one of {SOURCES}, found {cls.source!r}")
        if "check" in cls.__dict__:
            cls.check = _guarded(cls.__dict__["check"])

    @abstractmethod
    def check(self, model, *, horizon: int = 2, seed: int | None = 0, **options: Any) -> CheckResult:
        """Test the hypotheses on ``model``, measure the conclusion at t = 1..horizon."""

    def default_instances(self) -> list[str]:
        """Generator specs this claim is checked on by default (for suites)."""
        return ["ring:cells=3,k=1", "ring:cells=4,k=2"]

    def result(self, model, hypotheses, conclusion, *, horizon, seed, figures=None,
               witness=None, notes=None, tolerance=None, reason="", conclusion_text="", domain=None,
               belief_set=None, **instance_extra) -> CheckResult:
        """Assemble a :class:`CheckResult` with the verdict decided by :func:`decide`.

        ``conclusion_text`` (e.g. "Q*_2 not submodular by 0.0079 at b1") is appended to the
        one-line reason of every verdict. ``domain`` says what the conclusion was measured on; by
        default t = 1..horizon, the ``beliefs`` of ``instance_extra`` and the ``policies`` of
        ``figures``. A ``holds`` reason names it. ``belief_set`` (the beliefs measured, ``b0`` first)
        is recorded as ``instance["belief_set"]``, so that a result names every belief it used."""
        verdict = decide(hypotheses, conclusion)
        if belief_set is not None:
            instance_extra["belief_set"] = [[round(float(x), 12) for x in b] for b in np.asarray(belief_set, float)]
        if domain is None:
            domain = default_domain(horizon, seed, instance_extra.get("beliefs"), (figures or {}).get("policies"))
        if not reason:
            reason = verdict_reason(verdict, hypotheses, conclusion)
            if verdict == "holds" and domain:
                reason += f" on the checked domain ({domain})"
            assumed = assumption_text(hypotheses)
            if conclusion_text and (verdict == CONDITIONAL or (verdict == "holds" and assumed)):
                word = {True: "true", False: "false"}[conclusion]
                reason = (f"conclusion {word}: {conclusion_text}; "
                          + ("a counterexample only if the assumed hypotheses hold; " if verdict == CONDITIONAL else
                             "holds if the assumed hypotheses hold; ") + assumed)
            elif conclusion_text:
                word = {True: "true", False: "false", None: "undecided"}[conclusion]
                if verdict == "holds":
                    reason = f"every hypothesis decided true; conclusion true on the checked domain ({domain}): " \
                             f"{conclusion_text}" if domain else f"every hypothesis decided true; conclusion true: " \
                             f"{conclusion_text}"
                elif verdict == "violated":
                    reason = f"every hypothesis decided true; conclusion {word}: {conclusion_text}"
                else:
                    reason += f"; conclusion {word}: {conclusion_text}"
        tolerance = dict(self.tolerance if tolerance is None else tolerance)
        if tolerance.get("kind") == "relative" and "floor" not in tolerance:
            # the floor below which no float comparison is judged (apverify.setfun.rounding_floor)
            tolerance["floor"] = "rounding floor (k*gamma_n + gamma_(k-1))*k*max|value|, n = 256 float operations"
        return CheckResult(
            claim=self.id, verdict=verdict, statement=self.statement,
            hypotheses=list(hypotheses), conclusion=conclusion, figures=dict(figures or {}),
            instance=instance_info(model, horizon=horizon, **instance_extra), seed=seed,
            witness=witness if conclusion is False else None, notes=list(notes or []),
            tolerance=tolerance, reason=reason, domain=domain, source=self.source)


def default_domain(horizon, seed, beliefs=None, policies=None) -> str:
    """``"t = 1..h; n beliefs (...); value functions ..."``: what a check measured its conclusion on."""
    parts = [f"t = 1..{horizon}"]
    if isinstance(beliefs, (int, np.integer)):
        n = int(beliefs)
        parts.append(f"{n} belief{'s' if n != 1 else ''} (the initial belief"
                     + (f" and {n - 1} reachable, drawn with seed {seed})" if n > 1 else ")"))
    if policies:
        parts.append("value functions " + ", ".join(str(p) for p in policies))
    return "; ".join(parts)


def _guarded(check):
    """Wrap a claim's ``check``: a model without sensors → ``vacuous``; ``TreeTooLarge`` → ``inconclusive``."""
    import functools

    @functools.wraps(check)
    def run(self, model, *args, **options):
        from apverify.errors import TreeTooLarge

        horizon, seed = options.get("horizon", 2), options.get("seed", 0)  # for the result only
        type(self).validate_options({k: v for k, v in options.items() if k not in RESERVED_OPTIONS})

        if self.requires_sensors and not hasattr(model, "n_sensors"):
            hyp = Hypothesis("the model has sensors", "fails",
                             f"{type(model).__name__} {getattr(model, 'name', '') or ''} has no sensor set to choose "
                             "(not an active-perception POMDP); the claim is about Q(b, ·) over sensor subsets",
                             scope={"model": "the whole model"})
            return CheckResult(claim=self.id, verdict="vacuous", statement=self.statement, hypotheses=[hyp],
                               conclusion=None, instance=_plain_info(model, horizon=horizon), seed=seed,
                               notes=["the conclusion is about sensor sets and cannot be measured on this model"],
                               tolerance=dict(self.tolerance), source=self.source)
        try:
            return check(self, model, *args, **options)
        except TreeTooLarge as exc:
            return limit_result(self, model, exc, horizon=horizon, seed=seed, what="tree too large")

    return run


def limit_result(claim, model, exc, *, horizon, seed, what: str = "resource limit") -> CheckResult:
    """The ``inconclusive`` result of a check stopped by a resource limit (``exc``): nothing was
    decided, and the reason names the limit (a tree too large here; in a suite, any limit a task meets)."""
    return CheckResult(claim=claim.id, verdict="inconclusive", statement=claim.statement, hypotheses=[],
                       conclusion=None, figures={"resource_limit": str(exc)},
                       instance=_plain_info(model, horizon=horizon), seed=seed,
                       notes=[f"stopped: {exc}"], tolerance=dict(claim.tolerance),
                       reason=f"{what}: {exc}", source=claim.source)


def _plain_info(model, **extra) -> dict:
    try:
        return instance_info(model, **extra)
    except Exception:  # noqa: BLE001 - a model without the usual attributes still gets a row
        return {"model": getattr(model, "name", None) or type(model).__name__, **extra}


def assert_claim(claim, model, *, horizon: int = 2, seed: int | None = 0,
                 allow=("holds", "vacuous"), **options) -> CheckResult:
    """Run a claim check and fail (``AssertionError``) unless its verdict is in ``allow``.

    For users' CI: ``assert_claim("thm5-submodular", my_model, horizon=3)``. ``claim`` is a
    registered id or a :class:`Claim`; ``model`` an object or anything
    :func:`apverify.io.load_model` accepts. The message carries the verdict, hypotheses,
    figures and witness. Returns the :class:`CheckResult`.
    """
    from apverify import registry
    from apverify.io import load_model

    if isinstance(claim, str):
        obj = registry.get("check", claim)
        claim = obj() if isinstance(obj, type) else obj
    if isinstance(model, (str, bytes)) or hasattr(model, "__fspath__"):
        model = load_model(model)
    result = claim.check(model, horizon=horizon, seed=seed, **options)
    if result.verdict not in allow:
        raise AssertionError(f"claim {result.claim} is {result.verdict} on {model.name or model!r} "
                             f"(allowed: {', '.join(allow)})\n{result.summary()}")
    return result
