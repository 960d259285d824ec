"""Section 7.1.2 and 7.2: multi-person tracking, important cells, and the mall-like model.

POMDP-IR against the coverage baseline in three settings:

* ``multi-person`` — 1, 2, 3 independent people on the ring of
  :mod:`~proofs_checks.experiments.single_person` (N = 10, K = 1); one single-person PBVI
  solution, acting on the factored value Σ_i V(b^i) (the paper's eq. for V_t(b)); coverage is
  rewarded for every person it observes. Reward: correct predictions summed over people.
* ``important-cells`` — the same, but predictions are only about the important cells
  (Γρ = {α_i : i important} ∪ {0}, reward +1 for a correct prediction of an important cell, 0
  for no prediction) and coverage is rewarded only for observing people in important cells.
* ``mall`` — the *synthetic* 21-state, 13-camera model of :func:`apverify.variants.mall_tracking`
  (the paper's shopping-mall data set is not available), for several camera counts K.
"""

from __future__ import annotations

import numpy as np

from apverify.variants import mall_tracking, multi_tracking
from proofs_checks.experiments._common import Experiment, Outcome, bar_panel, fmt_ms, mean_se, paired
from proofs_checks.experiments._policies import pomdp_ir_policy, solve_coverage, solve_pomdp_ir
from proofs_checks.experiments.single_person import RING
from solvers.simulate import simulate

__all__ = ["MULTI_PERSON", "IMPORTANT_CELLS", "MALL", "compare_with_coverage", "coverage_sweep"]


def compare_with_coverage(model, p, seeds, key, score: str = "correct_predictions") -> dict:
    """Solve POMDP-IR and coverage on ``model`` and simulate both with one seed.

    ``score`` is a per-episode total of :class:`solvers.simulate.SimulationResult`
    (``correct_predictions`` or ``cumulative_prediction_reward``). Returns the two means, the
    paired difference and the solve times.
    """
    kw = dict(horizon=p["horizon"], n_beliefs=p["n_beliefs"], expansion=p["expansion"], seed=seeds("solve", key))
    res, t_ir = solve_pomdp_ir(model, maximizer=p.get("maximizer", "exhaustive"), **kw)
    cov, t_cov = solve_coverage(model, act=p["act"], **kw)
    s_sim = seeds("simulate", key)
    a = simulate(model, pomdp_ir_policy(model, res, p["act"]), episodes=p["episodes"], steps=p["steps"], seed=s_sim)
    b = simulate(model, cov, episodes=p["episodes"], steps=p["steps"], seed=s_sim)
    x, y = getattr(a, score), getattr(b, score)
    return {"POMDP-IR": mean_se(x), "coverage": mean_se(y), "difference": paired(x, y),
            "times": {"solve_pomdp_ir_s": t_ir, "solve_coverage_s": t_cov}}


def coverage_sweep(settings, p, seeds, log=None, score: str = "correct_predictions") -> tuple[dict, dict]:
    """:func:`compare_with_coverage` on each setting, collected into lists in the settings' order.

    ``settings`` yields ``(key, label, model)``: the seed key of the sub-run, its name in the log
    and the model (built lazily, one at a time, when ``settings`` is a generator). Returns
    ``({"POMDP-IR": [...], "coverage": [...], "difference": [...]},
    {"solve_pomdp_ir_s": [...], "solve_coverage_s": [...]})``.
    """
    results = {"POMDP-IR": [], "coverage": [], "difference": []}
    timings = {"solve_pomdp_ir_s": [], "solve_coverage_s": []}
    for key, label, model in settings:
        r = compare_with_coverage(model, p, seeds, key, score)
        for name in results:
            results[name].append(r[name])
        for name, v in r["times"].items():
            timings[name].append(v)
        if log:
            log(f"  {label}: POMDP-IR − coverage {fmt_ms(r['difference'])}")
    return results, timings


def _people(n: int) -> str:
    """``"1 person"``, ``"2 people"``."""
    return f"{n} {'person' if n == 1 else 'people'}"


def _people_compute(important: bool):
    def compute(p, seeds, log=None):
        settings = ((f"people={n}", _people(n),
                     multi_tracking(people=n, cells=p["cells"], k=p["k"], p=p["p"], stay=p["stay"],
                                    false_positive=p["false_positive"], mode="exactly",
                                    important=p["important"] if important else ""))
                    for n in p["people"])
        score = "cumulative_prediction_reward" if important else "correct_predictions"
        sweep, timings = coverage_sweep(settings, p, seeds, log, score)
        results = {"people": list(p["people"]), **sweep}
        if important:
            results["important_cells"] = p["important"]
        return Outcome(results, timings)
    return compute


def _people_plot(label):
    def plot(o, p, fig):
        ax1, ax2 = fig.subplots(1, 2)
        r = o.results
        groups = [_people(n) for n in r["people"]]
        bar_panel(ax1, groups, {"POMDP-IR": r["POMDP-IR"], "coverage": r["coverage"]}, ylabel=label,
                  title=f"N={p['cells']}, K={p['k']}, {p['episodes']} episodes x {p['steps']} steps")
        bar_panel(ax2, groups, {"POMDP-IR − coverage": r["difference"]}, ylabel="paired difference",
                  title="advantage of POMDP-IR")
    return plot


def _people_head(r, t=None):
    return [f"{_people(n)}: POMDP-IR {fmt_ms(a)}, coverage {fmt_ms(b)}, difference {fmt_ms(d)}"
            for n, a, b, d in zip(r["people"], r["POMDP-IR"], r["coverage"], r["difference"])]


_PEOPLE = {**RING, "people": [1, 2, 3]}
_PEOPLE_SMALL = {"quick": {"n_beliefs": 150, "episodes": 100},
                 "tiny": {"cells": 5, "n_beliefs": 40, "horizon": 4, "episodes": 20, "steps": 15, "people": [1, 2]}}

MULTI_PERSON = Experiment(
    name="multi-person",
    title="POMDP-IR vs coverage tracking 1, 2 and 3 people (factored value function)",
    paper=("Figure MPPerf (top): the advantage of POMDP-IR over the coverage policy grows substantially as "
           "the number of people increases."),
    sizes={"full": dict(_PEOPLE), **_PEOPLE_SMALL},
    compute=_people_compute(False), plot=_people_plot("correct predictions (all people)"), headline=_people_head)

IMPORTANT_CELLS = Experiment(
    name="important-cells",
    title="POMDP-IR vs coverage when only important cells must be tracked",
    paper=("Figure MPPerf (bottom): the advantage of POMDP-IR over the coverage policy is even larger when "
           "only important cells must be tracked, and grows with the number of people."),
    sizes={"full": {**_PEOPLE, "important": "0+3+6"},
           "quick": _PEOPLE_SMALL["quick"], "tiny": {**_PEOPLE_SMALL["tiny"], "important": "0+2"}},
    compute=_people_compute(True), plot=_people_plot("reward: correct predictions of important cells"),
    headline=_people_head)


# --------------------------------------------------------------------------- mall

def _mall_compute(p, seeds, log=None):
    settings = ((f"k={k}", f"K={k}",
                 mall_tracking(cameras=p["cameras"], k=k, seed=p["model_seed"], mode="exactly"))
                for k in p["ks"])
    sweep, timings = coverage_sweep(settings, p, seeds, log)
    results = {"k": list(p["ks"]), **sweep}
    m = mall_tracking(cameras=p["cameras"], k=1, seed=p["model_seed"])
    results["model"] = {"states": m.n_states, "cameras": m.n_sensors, "camera_cells": m.camera_cells,
                        "mean_cameras_per_cell": float(np.mean([sum(c in w for w in m.camera_cells)
                                                                for c in range(m.n_states - 1)]))}
    return Outcome(results, timings, notes=["synthetic mall-like model (apverify.variants.mall_tracking), "
                                            "not the paper's shopping-mall data"])


def _mall_plot(o, p, fig):
    ax1, ax2 = fig.subplots(1, 2)
    r = o.results
    groups = [f"K={k}" for k in r["k"]]
    bar_panel(ax1, groups, {"POMDP-IR": r["POMDP-IR"], "coverage": r["coverage"]},
              ylabel="correct predictions per episode",
              title=f"synthetic mall: 21 states, {p['cameras']} cameras, {p['episodes']} episodes")
    bar_panel(ax2, groups, {"POMDP-IR − coverage": r["difference"]}, ylabel="paired difference",
              title="advantage of POMDP-IR")


def _mall_head(r, t=None):
    return [f"K={k}: POMDP-IR {fmt_ms(a)}, coverage {fmt_ms(b)}, difference {fmt_ms(d)}"
            for k, a, b, d in zip(r["k"], r["POMDP-IR"], r["coverage"], r["difference"])]


MALL = Experiment(
    name="mall",
    title="synthetic mall-like model (21 states, 13 cameras): POMDP-IR vs coverage for K cameras",
    paper=("Figure TNORes: on the shopping-mall data POMDP-IR substantially outperforms the coverage policy "
           "for various numbers of cameras; the high overlap between cameras contributes."),
    sizes={"full": {"cameras": 13, "ks": [1, 2, 3], "model_seed": 0, "horizon": 10, "n_beliefs": 200,
                    "expansion": "reachable", "act": "vectors", "maximizer": "exhaustive",
                    "episodes": 200, "steps": 50},
           "quick": {"ks": [1, 2], "n_beliefs": 100, "episodes": 60},
           "tiny": {"cameras": 6, "ks": [1, 2], "n_beliefs": 30, "horizon": 3, "episodes": 15, "steps": 12}},
    compute=_mall_compute, plot=_mall_plot, headline=_mall_head)
