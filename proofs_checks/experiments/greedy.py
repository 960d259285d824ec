"""Section 7.3: greedy PBVI vs PBVI (and their myopic versions), runtime and cumulative reward.

The paper's setting: tracking one or several people with N cameras of which K are selected;
Γρ = {α_1, ..., α_|S|} with α_i(s) = [s = i]; uniform initial belief; h = 10, γ = 0.99. The
myopic versions "compute a policy assuming h = 1 and use it at each timestep".

* ``greedy-runtime`` — CPU and wall time of PBVISolver(maximizer="exhaustive" | "greedy") for
  h = 10 and for h = 1 (the myopic versions), the best of ``repeats`` runs, per (N, K) (CPU time,
  with one BLAS thread, is the less load-sensitive of the two on a shared machine); also the
  number of candidate-set evaluations (deterministic, machine-independent) and V(b0).
* ``greedy-reward`` — correct predictions of the four policies, single-person and multi-person
  (``people`` persons, factored value), per (N, K). The myopic policies act by the exact one-step
  lookahead on V_0 = ρ̃ (exhaustive argmax, or greedy argmax as Algorithm 1).
"""

from __future__ import annotations

import time

import numpy as np

from apverify.errors import UsageError
from apverify.problems import ring_tracking
from apverify.variants import multi_person
from proofs_checks.experiments._common import Experiment, Outcome, bar_panel, fmt_ms, mean_se, paired
from proofs_checks.experiments._policies import myopic_policy, pomdp_ir_policy, solve_pomdp_ir
from solvers.simulate import simulate

__all__ = ["GREEDY_RUNTIME", "GREEDY_REWARD", "grid_model", "GRID"]

#: Shared parameters; ``grid`` lists (N, K).
GRID = {"grid": [[5, 2], [7, 2], [9, 3], [11, 3]], "p": 0.75, "false_positive": 0.05, "stay": 0.7,
        "horizon": 10, "n_beliefs": 200, "expansion": "reachable"}

MAXIMIZERS = {"PBVI": "exhaustive", "greedy PBVI": "greedy"}


def grid_model(p, n: int, k: int):
    """The ring with N = n cells and cameras, exactly k selected."""
    return ring_tracking(cells=n, k=k, p=p["p"], stay=p["stay"], false_positive=p["false_positive"], mode="exactly")


def _label(n, k):
    return f"N={n}, K={k}"


def _check_grid(grid):
    try:
        pairs = [(int(n), int(k)) for n, k in grid]
    except (TypeError, ValueError):
        raise UsageError(f"grid: expected a list of [N, K] pairs, found {grid!r}") from None
    bad = [(n, k) for n, k in pairs if not 1 <= k <= n]
    if bad:
        raise UsageError(f"grid: expected 1 <= K <= N, found {bad[0]}")
    return pairs


# --------------------------------------------------------------------------- runtime

def _runtime_compute(p, seeds, log=None):
    pairs = _check_grid(p["grid"])
    labels = [name + suffix for name in MAXIMIZERS for suffix in ("", " (myopic)")]
    results = {"grid": [list(x) for x in pairs], "value_b0": {n: [] for n in labels},
               "candidate_evaluations": {n: [] for n in labels}}
    timings = {"seconds": {n: [] for n in labels}, "cpu_seconds": {n: [] for n in labels},
               "speedup": {"h=10": [], "myopic": []}, "cpu_speedup": {"h=10": [], "myopic": []}}
    for n, k in pairs:
        m = grid_model(p, n, k)
        seed = seeds("solve", n, k)
        for name, mx in MAXIMIZERS.items():
            for suffix, h in (("", p["horizon"]), (" (myopic)", 1)):
                wall, cpu, res = np.inf, np.inf, None
                for _ in range(p["repeats"]):          # best of the repeats: the least disturbed run
                    c0 = time.process_time()
                    res, secs = solve_pomdp_ir(m, horizon=h, n_beliefs=p["n_beliefs"], expansion=p["expansion"],
                                               seed=seed, maximizer=mx)
                    wall, cpu = min(wall, secs), min(cpu, time.process_time() - c0)
                timings["seconds"][name + suffix].append(wall)
                timings["cpu_seconds"][name + suffix].append(cpu)
                results["value_b0"][name + suffix].append(res.stats["value_b0"][-1])
                results["candidate_evaluations"][name + suffix].append(int(sum(res.stats["candidate_evaluations"])))
        for key, sec in (("speedup", timings["seconds"]), ("cpu_speedup", timings["cpu_seconds"])):
            timings[key]["h=10"].append(sec["PBVI"][-1] / sec["greedy PBVI"][-1])
            timings[key]["myopic"].append(sec["PBVI (myopic)"][-1] / sec["greedy PBVI (myopic)"][-1])
        if log:
            sec = timings["cpu_seconds"]
            log(f"  {_label(n, k)}: PBVI {sec['PBVI'][-1]:.3f}s, greedy {sec['greedy PBVI'][-1]:.3f}s (CPU)")
    ev = results["candidate_evaluations"]
    results["evaluation_ratio"] = [a / b for a, b in zip(ev["PBVI"], ev["greedy PBVI"])]
    return Outcome(results, timings)


def _runtime_plot(o, p, fig):
    ax1, ax2 = fig.subplots(1, 2)
    groups = [_label(n, k) for n, k in o.results["grid"]]
    bar_panel(ax1, groups, dict(o.timings["cpu_seconds"]), ylabel="solve CPU time (s)", log=True,
              title=f"runtime, h={p['horizon']} (myopic: h=1), |B|={p['n_beliefs']}, best of {p['repeats']}")
    bar_panel(ax2, groups, {"CPU time PBVI / greedy": o.timings["cpu_speedup"]["h=10"],
                            "wall time PBVI / greedy": o.timings["speedup"]["h=10"],
                            "candidate evaluations PBVI / greedy": o.results["evaluation_ratio"]},
              ylabel="ratio", title="speed-up of greedy PBVI (h=10)")


def _runtime_head(r, t=None):
    lines = []
    for i, (n, k) in enumerate(r["grid"]):
        line = f"{_label(n, k)}: candidate evaluations PBVI/greedy {r['evaluation_ratio'][i]:.2f}"
        if t:
            c = t["cpu_seconds"]
            line += (f"; CPU time PBVI {c['PBVI'][i]:.3f}s, greedy {c['greedy PBVI'][i]:.3f}s "
                     f"(x{t['cpu_speedup']['h=10'][i]:.2f}; wall x{t['speedup']['h=10'][i]:.2f})")
        lines.append(line)
    return lines


GREEDY_RUNTIME = Experiment(
    name="greedy-runtime",
    title="runtime of greedy PBVI vs PBVI (and myopic versions) over (N, K)",
    paper=("Figure rt: greedy PBVI requires only a fraction of the computational cost of regular PBVI, and the "
           "difference grows with the action space: twice as fast for N = 5, K = 2, approximately nine times "
           "for N = 11, K = 3."),
    sizes={"full": {**GRID, "repeats": 5},
           "quick": {"grid": [[5, 2], [7, 2], [11, 3]], "n_beliefs": 100, "repeats": 2},
           "tiny": {"grid": [[4, 2], [5, 2]], "n_beliefs": 20, "horizon": 3, "repeats": 1}},
    compute=_runtime_compute, plot=_runtime_plot, headline=_runtime_head)


# --------------------------------------------------------------------------- reward

def _reward_compute(p, seeds, log=None):
    pairs = _check_grid(p["grid"])
    names = ["PBVI", "greedy PBVI", "PBVI (myopic)", "greedy PBVI (myopic)"]
    results = {"grid": [list(x) for x in pairs], "people": p["people"],
               "single": {n: [] for n in names}, "multi": {n: [] for n in names},
               "greedy_minus_pbvi": {"single": [], "multi": []},
               "nonmyopic_minus_myopic": {"single": [], "multi": []}}
    timings = {"solve_s": {"PBVI": [], "greedy PBVI": []}}
    for n, k in pairs:
        m = grid_model(p, n, k)
        sols = {}
        for name, mx in MAXIMIZERS.items():
            sols[name], secs = solve_pomdp_ir(m, horizon=p["horizon"], n_beliefs=p["n_beliefs"],
                                              expansion=p["expansion"], seed=seeds("solve", n, k), maximizer=mx)
            timings["solve_s"][name].append(secs)
        for key, model in (("single", m), ("multi", multi_person(m, p["people"]))):
            pols = {"PBVI": pomdp_ir_policy(model, sols["PBVI"], p["act"]),
                    "greedy PBVI": _greedy_act(model, sols["greedy PBVI"], p["act"]),
                    "PBVI (myopic)": myopic_policy(model, maximizer="exhaustive"),
                    "greedy PBVI (myopic)": myopic_policy(model, maximizer="greedy")}
            s_sim = seeds("simulate", key, n, k)
            sims = {name: simulate(model, pol, episodes=p["episodes"], steps=p["steps"], seed=s_sim).correct_predictions
                    for name, pol in pols.items()}
            for name in names:
                results[key][name].append(mean_se(sims[name]))
            results["greedy_minus_pbvi"][key].append(paired(sims["greedy PBVI"], sims["PBVI"]))
            results["nonmyopic_minus_myopic"][key].append(paired(sims["greedy PBVI"], sims["greedy PBVI (myopic)"]))
        if log:
            log(f"  {_label(n, k)}: greedy − PBVI (single) {fmt_ms(results['greedy_minus_pbvi']['single'][-1])}")
    return Outcome(results, timings)


def _greedy_act(model, result, act):
    """The greedy PBVI policy: its lookahead also maximises greedily (Algorithm 1)."""
    pol = pomdp_ir_policy(model, result, act)
    if act == "lookahead":
        pol.maximizer = "greedy"
        pol.label = "greedy-pomdp-ir"
    return pol


def _reward_plot(o, p, fig):
    ax1, ax2 = fig.subplots(1, 2)
    groups = [_label(n, k) for n, k in o.results["grid"]]
    bar_panel(ax1, groups, o.results["single"], ylabel="correct predictions per episode",
              title=f"single person, {p['episodes']} episodes x {p['steps']} steps")
    bar_panel(ax2, groups, o.results["multi"], ylabel="correct predictions per episode (all people)",
              title=f"{p['people']} people")
    for ax, key in ((ax1, "single"), (ax2, "multi")):
        lo = min(v["mean"] for vals in o.results[key].values() for v in vals)
        ax.set_ylim(0.8 * lo, None)


def _reward_head(r, t=None):
    lines = []
    for i, (n, k) in enumerate(r["grid"]):
        for key in ("single", "multi"):
            vals = ", ".join(f"{name} {r[key][name][i]['mean']:.2f}" for name in r[key])
            lines.append(f"{_label(n, k)} {key}: {vals}; greedy − PBVI {fmt_ms(r['greedy_minus_pbvi'][key][i])}; "
                         f"greedy non-myopic − myopic {fmt_ms(r['nonmyopic_minus_myopic'][key][i])}")
    return lines


GREEDY_REWARD = Experiment(
    name="greedy-reward",
    title="cumulative reward of greedy PBVI vs PBVI (and myopic versions), single and multi-person",
    paper=("Figure cum-rew: greedy PBVI accumulates nearly as much reward as regular PBVI; both benefit from "
           "non-myopic planning, modestly, more so with more cameras and people."),
    sizes={"full": {**GRID, "people": 3, "act": "lookahead", "episodes": 200, "steps": 50},
           "quick": {"grid": [[5, 2], [7, 2]], "n_beliefs": 100, "episodes": 40},
           "tiny": {"grid": [[4, 2]], "n_beliefs": 20, "horizon": 3, "episodes": 10, "steps": 10, "people": 2}},
    compute=_reward_compute, plot=_reward_plot, headline=_reward_head, figsize=(12.0, 4.0))
