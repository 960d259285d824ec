"""The interface of a claim check and its verdict (``DESIGN.md`` §3).

A :class:`Claim` states one result of the paper, tests its hypotheses on an instance, measures
its conclusion and returns a :class:`CheckResult` whose verdict is one of

``holds``
    the hypotheses hold and the conclusion was measured true;
``violated``
    the hypotheses hold and the conclusion fails — a counterexample, with a witness;
``vacuous``
    some hypothesis fails (the conclusion is still measured and reported);
``inconclusive``
    the instance was too large to decide; the result says what was sampled.

Claims are registered under the entry-point group ``apverify.checks`` with their id
(``thm1-rho-to-ir``, ``thm4-greedy-bound``, ...) and run by ``apverify check CLAIM MODEL``.
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["VERDICTS", "Hypothesis", "CheckResult", "Claim", "decide", "instance_info"]

VERDICTS = ("holds", "violated", "vacuous", "inconclusive")


@dataclass
class Hypothesis:
    """One hypothesis of a claim, tested on the instance."""

    name: str
    holds: bool
    reason: str


def decide(hypotheses: list[Hypothesis], conclusion: bool | None) -> str:
    """The verdict from the hypotheses and the measured conclusion (None: undecided)."""
    if conclusion is None:
        return "inconclusive"
    if not all(h.holds for h in hypotheses):
        return "vacuous"
    return "holds" if conclusion else "violated"


def instance_info(model, **extra) -> dict:
    """A JSON-ready description of the instance a check ran on."""
    info = {"model": model.name, "states": model.n_states, "discount": float(model.discount)}
    for attr in ("n_sensors", "budget", "budget_mode", "n_movements"):
        if hasattr(model, attr):
            info[attr.removeprefix("n_")] = getattr(model, attr)
    info["actions"] = model.n_actions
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

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict: expected one of {VERDICTS}, found {self.verdict!r}")

    @property
    def exit_code(self) -> int:
        """1 for a violation, 0 otherwise (``apverify check`` exits with it)."""
        return 1 if self.verdict == "violated" else 0

    def to_json(self) -> dict:
        from apverify.results import to_jsonable

        d = asdict(self)
        d["hypotheses"] = [asdict(h) for h in self.hypotheses]
        return to_jsonable(d)

    def summary(self) -> str:
        """A few lines for the terminal."""
        lines = [f"{self.claim}: {self.verdict.upper()}", f"  claim: {self.statement}"]
        for h in self.hypotheses:
            lines.append(f"  hypothesis {h.name}: {'yes' if h.holds else 'NO'} — {h.reason}")
        for k, v in self.figures.items():
            lines.append(f"  {k}: {json.dumps(_short(v))}")
        if self.witness:
            lines.append(f"  witness: {json.dumps(_short(self.witness))}")
        for n in self.notes:
            lines.append(f"  note: {n}")
        return "\n".join(lines)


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


class Claim(ABC):
    """A claim of the paper as an executable check.

    Subclasses set ``id``, ``title``, ``statement`` (quoting the paper's equation) and
    ``reference`` (section / theorem / equation), and implement :meth:`check`.
    """

    id: str = ""
    title: str = ""
    statement: str = ""
    reference: str = ""

    @abstractmethod
    def check(self, model, *, horizon: int = 2, seed: int | None = 0, **options: Any) -> CheckResult:
        """Test the hypotheses on ``model``, measure the conclusion at t = 1..horizon."""

    def default_instances(self) -> list[str]:
        """Generator specs this claim is checked on by default (for suites)."""
        return ["ring:cells=3,k=1", "ring:cells=4,k=2"]

    def result(self, model, hypotheses, conclusion, *, horizon, seed, figures=None,
               witness=None, notes=None, **instance_extra) -> CheckResult:
        """Assemble a :class:`CheckResult` with the verdict decided by :func:`decide`."""
        return CheckResult(
            claim=self.id, verdict=decide(hypotheses, conclusion), statement=self.statement,
            hypotheses=list(hypotheses), conclusion=conclusion, figures=dict(figures or {}),
            instance=instance_info(model, horizon=horizon, **instance_extra), seed=seed,
            witness=witness if conclusion is False else None, notes=list(notes or []))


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
