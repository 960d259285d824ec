"""The experiments of the paper's Section 7, reproduced (``apverify experiment NAME``).

Each experiment is an :class:`~proofs_checks.experiments._common.Experiment` registered under the
entry-point group ``apverify.experiments`` (``pyproject.toml``), which the ``apverify experiment``
command reads through :mod:`apverify.registry`:

=======================  ===========================================================================
``decomposed-vs-naive``  POMDP-IR decomposed vs naive vs coverage vs rotate; decomposed vs naive runtime
``tangents``             1-4 tangents of −H per state
``myopic``               myopic vs non-myopic at stay 0.9 / 0.7 / 0.5 and with a camera budget
``robot``                cameras plus a mobile robot
``multi-person``         POMDP-IR vs coverage with 1-3 people
``important-cells``      the same when only important cells matter
``mall``                 a synthetic mall-like model, POMDP-IR vs coverage for several K
``greedy-runtime``       greedy PBVI vs PBVI runtime over (N, K)
``greedy-reward``        greedy PBVI vs PBVI cumulative reward over (N, K), single and multi-person
``belief-fluctuation``   max of the belief along trajectories
=======================  ===========================================================================

``EXPERIMENTS.md`` (repository root) puts each claim of the paper next to what these measure.
"""

from __future__ import annotations

from proofs_checks.experiments._common import SCHEMA, SIZES, Experiment
from proofs_checks.experiments.greedy import GREEDY_REWARD, GREEDY_RUNTIME
from proofs_checks.experiments.single_person import DECOMPOSED_VS_NAIVE, MYOPIC, ROBOT, TANGENTS
from proofs_checks.experiments.tracking_variants import IMPORTANT_CELLS, MALL, MULTI_PERSON
from proofs_checks.experiments.trajectories import BELIEF_FLUCTUATION

__all__ = ["EXPERIMENTS", "Experiment", "SCHEMA", "SIZES", "get"]

#: Name → experiment, in the paper's order.
EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    DECOMPOSED_VS_NAIVE, TANGENTS, MYOPIC, ROBOT, MULTI_PERSON, IMPORTANT_CELLS, MALL, GREEDY_RUNTIME,
    GREEDY_REWARD, BELIEF_FLUCTUATION)}


def get(name: str) -> Experiment:
    """The experiment called ``name`` (a KeyError lists the names)."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise KeyError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}") from None
