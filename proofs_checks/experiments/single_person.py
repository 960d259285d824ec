"""Section 7.1.1, single-person tracking: decomposed vs naive, tangents, myopic, mobile robot.

The setting of the paper's Figure ``setting``: a person walks on a ring of N = 10 cells
(stays with probability ``stay``, else moves to a neighbour), one camera per cell, the agent
selects exactly K = 1 camera per step and predicts the person's cell (+1 when right). The
paper does not give the cameras' detection and false-positive rates for this setting; we use
the 75 % detection of its robot experiment and a 5 % false-positive rate (its belief traces show
false positives) for every experiment here, and say so in ``EXPERIMENTS.md``. Each episode has
50 steps, as the budget experiment (50 time steps); PBVI plans for h = 10 with γ = 0.99 (the
paper's Section 7.3). Policies of one comparison are simulated with the same seed (common
random numbers), so paired differences have small standard errors.
"""

from __future__ import annotations

import numpy as np

from apverify.frameworks import tangent_set_from_spec
from apverify.problems import ring_tracking
from apverify.variants import budget_tracking, robot_tracking
from proofs_checks.experiments._common import (Experiment, Outcome, bar_panel, cumulative_curve,
                                               curve_panel, fmt_ms, mean_se, paired)
from proofs_checks.experiments._policies import (FiniteHorizonPolicy, RotatePolicy, myopic_policy,
                                                 pomdp_ir_policy, solve_coverage, solve_pomdp_ir)
from solvers.simulate import simulate

__all__ = ["RING", "ring_model", "DECOMPOSED_VS_NAIVE", "TANGENTS", "MYOPIC", "ROBOT"]

#: The ring-tracking parameters shared by the experiments (full size).
RING = {"cells": 10, "k": 1, "p": 0.75, "false_positive": 0.05, "stay": 0.7, "horizon": 10,
        "n_beliefs": 300, "expansion": "reachable", "act": "lookahead", "episodes": 500,
        "steps": 50}


def ring_model(p: dict, **changes):
    """The ring of ``p`` (keys of :data:`RING`), K cameras exactly (the agent must select K)."""
    q = {**p, **changes}
    return ring_tracking(cells=q["cells"], k=q["k"], p=q["p"], stay=q["stay"],
                         false_positive=q["false_positive"], mode="exactly")


def _solve(model, p, seed, **kw):
    """PBVI with the experiment's horizon, belief count and expansion; ``(result, seconds)``."""
    return solve_pomdp_ir(model, horizon=p["horizon"], n_beliefs=p["n_beliefs"], expansion=p["expansion"],
                          seed=seed, **kw)


def _sim(model, policy, p, seed):
    return simulate(model, policy, episodes=p["episodes"], steps=p["steps"], seed=seed)


# --------------------------------------------------------------------------- decomposed vs naive

def _compute_dvn(p, seeds, log=None):
    model = ring_model(p)
    timings, results, series = {}, {}, {}
    s_solve, s_sim = seeds("solve"), seeds("simulate")
    dec, t_dec = _solve(model, p, seed=s_solve)
    naive, t_naive = _solve(model, p, seed=s_solve,
                                    decomposed=False)
    cov, t_cov = solve_coverage(model, horizon=p["horizon"], n_beliefs=p["n_beliefs"],
                                expansion=p["expansion"], seed=s_solve)
    timings.update(solve_decomposed_s=t_dec, solve_naive_s=t_naive, solve_coverage_s=t_cov)
    B = dec.tables["V"].beliefs
    results["value_max_abs_diff"] = float(max(np.abs(dec.policies[t].values(B) - naive.policies[t].values(B)).max()
                                              for t in range(p["horizon"] + 1)))
    results["value_b0"] = {"decomposed": dec.stats["value_b0"][-1], "naive": naive.stats["value_b0"][-1]}
    policies = {"POMDP-IR decomposed": pomdp_ir_policy(model, dec, p["act"]),
                "POMDP-IR naive": pomdp_ir_policy(model, naive, p["act"]), "coverage": cov,
                "rotate": RotatePolicy(model)}
    sims = {name: _sim(model, pol, p, s_sim) for name, pol in policies.items()}
    results["correct_predictions"] = {n: mean_se(s.correct_predictions) for n, s in sims.items()}
    results["cumulative_neg_entropy"] = {n: mean_se(s.cumulative_reward) for n, s in sims.items()}
    ref = sims["POMDP-IR decomposed"].correct_predictions
    results["decomposed_minus"] = {n: paired(ref, s.correct_predictions) for n, s in sims.items()
                                   if n != "POMDP-IR decomposed"}
    results["same_actions_decomposed_naive"] = bool(np.array_equal(sims["POMDP-IR decomposed"].action_index,
                                                                   sims["POMDP-IR naive"].action_index))
    series["cumulative_correct"] = {n: cumulative_curve(s.correct) for n, s in sims.items()}
    # runtime (Figure perfComp b): decomposed vs naive PBVI as the number of cells (= |A_p|) grows
    rt = {"cells": list(p["runtime_cells"]), "decomposed": [], "naive": []}
    for n in p["runtime_cells"]:
        m = ring_model(p, cells=n)
        best = {}
        for flag, label in ((True, "decomposed"), (False, "naive")):
            best[label] = min(_solve(m, p, seed=s_solve,
                                             decomposed=flag)[1] for _ in range(p["repeats"]))
            rt[label].append(best[label])
        if log:
            log(f"  N={n}: decomposed {best['decomposed']:.3f}s, naive {best['naive']:.3f}s")
    timings["runtime_by_cells"] = rt
    timings["naive_over_decomposed"] = [b / a for a, b in zip(rt["decomposed"], rt["naive"])]
    return Outcome(results, timings, series)


def _plot_dvn(o, p, fig):
    ax1, ax2 = fig.subplots(1, 2)
    curve_panel(ax1, o.series["cumulative_correct"], ylabel="cumulative reward (correct predictions)",
                title=f"(a) N={p['cells']}, K={p['k']}, {p['episodes']} trajectories",
                styles={"POMDP-IR decomposed": {"lw": 4, "alpha": 0.6}, "POMDP-IR naive": {"ls": "--"}})
    rt = o.timings["runtime_by_cells"]
    ax2.plot(rt["cells"], rt["decomposed"], "o-", label="POMDP-IR decomposed")
    ax2.plot(rt["cells"], rt["naive"], "s-", label="POMDP-IR naive")
    ax2.set_xlabel("N (cells = cameras = prediction actions)")
    ax2.set_ylabel(f"PBVI runtime, h={p['horizon']} (s)")
    ax2.set_title("(b) runtime", fontsize=10)
    ax2.legend(fontsize=8)


def _head_dvn(r, t=None):
    c = r["correct_predictions"]
    lines = [f"{n}: {fmt_ms(v)} correct predictions" for n, v in c.items()]
    lines.append(f"decomposed − rotate: {fmt_ms(r['decomposed_minus']['rotate'])}; "
                 f"decomposed − coverage: {fmt_ms(r['decomposed_minus']['coverage'])}")
    lines.append(f"max |V_decomposed − V_naive| over B and t: {r['value_max_abs_diff']:.3g}; "
                 f"same actions in every trajectory: {r['same_actions_decomposed_naive']}")
    return lines


DECOMPOSED_VS_NAIVE = Experiment(
    name="decomposed-vs-naive",
    title="POMDP-IR decomposed vs naive vs coverage vs rotate; decomposed vs naive runtime",
    paper=("Figure perfComp (a, b): decomposed and naive POMDP-IR perform identically; decomposed "
           "maximization yields a large computational saving; POMDP-IR greatly outperforms rotate and "
           "modestly outperforms coverage (N = 10, K = 1, 100 trajectories)."),
    sizes={"full": {**RING, "episodes": 100, "runtime_cells": [4, 6, 8, 10, 12, 14], "repeats": 3},
           "quick": {"n_beliefs": 150, "runtime_cells": [4, 6, 8, 10], "repeats": 2},
           "tiny": {"cells": 6, "n_beliefs": 40, "horizon": 4, "episodes": 30, "steps": 20,
                    "runtime_cells": [4, 6], "repeats": 1}},
    compute=_compute_dvn, plot=_plot_dvn, headline=_head_dvn)


# --------------------------------------------------------------------------- tangents

def _compute_tangents(p, seeds, log=None):
    model = ring_model(p)
    s_solve, s_sim = seeds("solve"), seeds("simulate")
    results = {"k": list(p["tangents"]), "correct_predictions": [], "cumulative_neg_entropy": [],
               "n_vectors": []}
    timings, sims = {"solve_s": []}, {}
    for k in p["tangents"]:
        G = tangent_set_from_spec(f"per-state:{k}", model.n_states).vectors
        res, secs = _solve(model, p, seed=s_solve, tangents=G)
        sim = _sim(model, pomdp_ir_policy(model, res, p["act"]), p, s_sim)
        sims[k] = sim
        results["correct_predictions"].append(mean_se(sim.correct_predictions))
        results["cumulative_neg_entropy"].append(mean_se(sim.cumulative_reward))
        results["n_vectors"].append(len(G))
        timings["solve_s"].append(secs)
        if log:
            log(f"  {k} tangents/state: −H {fmt_ms(results['cumulative_neg_entropy'][-1])}")
    ks = list(p["tangents"])
    results["neg_entropy_gain_over_previous"] = {
        f"{b}-{a}": paired(sims[b].cumulative_reward, sims[a].cumulative_reward) for a, b in zip(ks, ks[1:])}
    return Outcome(results, timings)


def _plot_tangents(o, p, fig):
    r = o.results
    for ax, key, label in zip(fig.subplots(1, 2), ("cumulative_neg_entropy", "correct_predictions"),
                              ("cumulative −H over an episode", "correct predictions per episode")):
        ax.errorbar(r["k"], [v["mean"] for v in r[key]], yerr=[v["stderr"] for v in r[key]], fmt="o-",
                    capsize=4, label="POMDP-IR with k tangents of −H per state")
        ax.set_xticks(r["k"])
        ax.set_xlabel("tangents per state")
        ax.set_ylabel(label)
        ax.set_title(f"{label}, {p['episodes']} episodes (±1 s.e.)", fontsize=10)
        ax.legend(fontsize=8)


def _head_tangents(r, t=None):
    lines = [f"{k} tangents/state: cumulative −H {fmt_ms(h)}, correct {fmt_ms(c)}"
             for k, h, c in zip(r["k"], r["cumulative_neg_entropy"], r["correct_predictions"])]
    lines += [f"−H gain {key} tangents: {fmt_ms(v)}" for key, v in r["neg_entropy_gain_over_previous"].items()]
    return lines


TANGENTS = Experiment(
    name="tangents",
    title="cumulative reward with 1, 2, 3, 4 tangents of −H per state",
    paper=("Figure moreTans: as more tangents are added the performance improves, but it quickly "
           "saturates: four tangents perform no better than three."),
    sizes={"full": {**RING, "tangents": [1, 2, 3, 4]},
           "quick": {"n_beliefs": 150, "episodes": 100},
           "tiny": {"cells": 6, "n_beliefs": 40, "horizon": 4, "episodes": 30, "steps": 20, "tangents": [1, 3]}},
    compute=_compute_tangents, plot=_plot_tangents, headline=_head_tangents)


# --------------------------------------------------------------------------- myopic

def _compute_myopic(p, seeds, log=None):
    results, timings, series = {"stay": list(p["stays"]), "non_myopic": [], "myopic": [],
                                "non_myopic_minus_myopic": []}, {"solve_s": []}, {}
    for stay in p["stays"]:
        model = ring_model(p, stay=stay)
        res, secs = _solve(model, p, seed=seeds("solve", stay))
        s_sim = seeds("simulate", stay)
        a = _sim(model, pomdp_ir_policy(model, res, p["act"]), p, s_sim)
        b = _sim(model, myopic_policy(model), p, s_sim)
        results["non_myopic"].append(mean_se(a.correct_predictions))
        results["myopic"].append(mean_se(b.correct_predictions))
        results["non_myopic_minus_myopic"].append(paired(a.correct_predictions, b.correct_predictions))
        timings["solve_s"].append(secs)
        if log:
            log(f"  stay {stay}: non-myopic − myopic {fmt_ms(results['non_myopic_minus_myopic'][-1])}")
    # budget: `uses` camera uses over `steps` steps (null action otherwise)
    bm = budget_tracking(cells=p["cells"], uses=p["uses"], k=p["k"], p=p["p"], stay=p["budget_stay"],
                         false_positive=p["false_positive"])
    s_sim = seeds("simulate", "budget")
    fh, secs_fh = solve_pomdp_ir(bm, horizon=p["steps"], n_beliefs=p["budget_beliefs"],
                                 expansion=p["expansion"], seed=seeds("solve", "budget"))
    timings["budget_solve_s"] = secs_fh
    pols = {"non-myopic (finite horizon)": FiniteHorizonPolicy(bm, fh, p["steps"], p["act"]),
            f"non-myopic (receding h={p['horizon']})": pomdp_ir_policy(bm, fh, p["act"], horizon=p["horizon"]),
            "myopic": myopic_policy(bm)}
    sims = {n: _sim(bm, pol, p, s_sim) for n, pol in pols.items()}
    uses = np.asarray(bm.uses_of_state)
    budget = {"correct_predictions": {n: mean_se(s.correct_predictions) for n, s in sims.items()},
              "finite_minus_myopic": paired(sims["non-myopic (finite horizon)"].correct_predictions,
                                            sims["myopic"].correct_predictions),
              "first_half_correct": {n: mean_se(s.correct[:, : p["steps"] // 2].sum(1)) for n, s in sims.items()},
              "uses_left_at_half": {n: mean_se(uses[s.states[:, p["steps"] // 2]]) for n, s in sims.items()}}
    results["budget"] = budget
    series["budget_cumulative_correct"] = {n: cumulative_curve(s.correct) for n, s in sims.items()}
    series["budget_uses_left"] = {n: {"mean": uses[s.states[:, 1:]].mean(0).tolist(),
                                      "stderr": (uses[s.states[:, 1:]].std(0, ddof=1) / np.sqrt(s.episodes)).tolist()}
                                  for n, s in sims.items()}
    return Outcome(results, timings, series)


def _plot_myopic(o, p, fig):
    ax1, ax2, ax3 = fig.subplots(1, 3)
    r = o.results
    bar_panel(ax1, [f"stay {s}" for s in r["stay"]], {"non-myopic": r["non_myopic"], "myopic": r["myopic"]},
              ylabel="correct predictions per episode", title="(top) myopic vs non-myopic")
    lo = min(v["mean"] for v in r["myopic"] + r["non_myopic"])
    ax1.set_ylim(0.8 * lo, None)
    curve_panel(ax2, o.series["budget_cumulative_correct"], ylabel="cumulative correct predictions",
                title=f"(bottom) budget: {p['uses']} uses over {p['steps']} steps")
    curve_panel(ax3, o.series["budget_uses_left"], ylabel="camera uses left", title="budget spending")


def _head_myopic(r, t=None):
    lines = [f"stay {s}: non-myopic {fmt_ms(a)}, myopic {fmt_ms(b)}, difference {fmt_ms(d)}"
             for s, a, b, d in zip(r["stay"], r["non_myopic"], r["myopic"], r["non_myopic_minus_myopic"])]
    b = r["budget"]
    lines += [f"budget, {n}: {fmt_ms(v)} correct; uses left at half time {fmt_ms(b['uses_left_at_half'][n])}"
              for n, v in b["correct_predictions"].items()]
    lines.append(f"budget, finite-horizon − myopic: {fmt_ms(b['finite_minus_myopic'])}")
    return lines


MYOPIC = Experiment(
    name="myopic",
    title="myopic vs non-myopic POMDP-IR at stay 0.9 / 0.7 / 0.5, and with a camera budget",
    paper=("Figure myoVsNonMyo: non-myopic POMDP-IR outperforms myopic in every setting; the difference "
           "is marginal when highly static (stay 0.9) and grows as the task becomes more dynamic (0.7, 0.5). "
           "With 15 camera uses over 50 steps non-myopic planning is of critical importance: myopic "
           "consumes the budget as quickly as possible, earning more reward in the beginning."),
    sizes={"full": {**RING, "stays": [0.9, 0.7, 0.5], "uses": 15, "budget_stay": 0.7, "budget_beliefs": 300},
           "quick": {"n_beliefs": 150, "budget_beliefs": 80, "episodes": 100},
           "tiny": {"cells": 5, "n_beliefs": 40, "horizon": 4, "episodes": 20, "steps": 12, "stays": [0.9, 0.5],
                    "uses": 4, "budget_beliefs": 30}},
    compute=_compute_myopic, plot=_plot_myopic, headline=_head_myopic, figsize=(14.0, 4.0))


# --------------------------------------------------------------------------- robot

def _compute_robot(p, seeds, log=None):
    names = ("non-myopic", "myopic")
    results = {"stay": list(p["stays"]), "correct_predictions": {n: [] for n in names},
               "non_myopic_minus_myopic": [], "robot_sensor_used_fraction": {n: [] for n in names},
               "robot_sensor_on_person_fraction": {n: [] for n in names}}
    timings = {"solve_s": []}
    for stay in p["stays"]:
        model = robot_tracking(cells=p["cells"], k=p["k"], camera_p=p["p"], robot_p=p["robot_p"], stay=stay,
                               false_positive=p["false_positive"])
        res, secs = _solve(model, p, seed=seeds("solve", stay))
        timings["solve_s"].append(secs)
        s_sim = seeds("simulate", stay)
        sims = {"non-myopic": _sim(model, pomdp_ir_policy(model, res, p["act"]), p, s_sim),
                "myopic": _sim(model, myopic_policy(model), p, s_sim)}
        person, robot = np.asarray(model.feature_of_state), np.asarray(model.robot_of_state)
        for n, s in sims.items():
            sel = np.array([[p["cells"] in s.action_list[i] for i in row] for row in s.action_index])
            on_person = person[s.states[:, 1:]] == robot[s.states[:, 1:]]
            results["correct_predictions"][n].append(mean_se(s.correct_predictions))
            results["robot_sensor_used_fraction"][n].append(mean_se(sel.mean(1)))
            results["robot_sensor_on_person_fraction"][n].append(mean_se((sel & on_person).mean(1)))
        results["non_myopic_minus_myopic"].append(paired(sims["non-myopic"].correct_predictions,
                                                         sims["myopic"].correct_predictions))
        if log:
            log(f"  stay {stay}: non-myopic − myopic {fmt_ms(results['non_myopic_minus_myopic'][-1])}")
    return Outcome(results, timings)


def _plot_robot(o, p, fig):
    ax1, ax2 = fig.subplots(1, 2)
    r = o.results
    groups = [f"stay {s}" for s in r["stay"]]
    bar_panel(ax1, groups, r["correct_predictions"], ylabel="correct predictions per episode",
              title=f"cameras ({p['p']:.0%}) + mobile robot ({p['robot_p']:.0%}), N={p['cells']}")
    ax1.set_ylim(0.8 * min(v["mean"] for vals in r["correct_predictions"].values() for v in vals), None)
    bar_panel(ax2, groups, {f"{n}": r["robot_sensor_on_person_fraction"][n] for n in r["correct_predictions"]},
              ylabel="fraction of steps", title="robot sensor selected while the robot is in the person's cell")


def _head_robot(r, t=None):
    lines = []
    for i, stay in enumerate(r["stay"]):
        parts = [f"{n} {fmt_ms(v[i])} (robot sensor on the person {fmt_ms(r['robot_sensor_on_person_fraction'][n][i], 3)})"
                 for n, v in r["correct_predictions"].items()]
        lines.append(f"stay {stay}: " + "; ".join(parts) + f"; difference {fmt_ms(r['non_myopic_minus_myopic'][i])}")
    return lines


ROBOT = Experiment(
    name="robot",
    title="cameras (75 %) plus a mobile robot (90 %): myopic vs non-myopic",
    paper=("Figure nwrresults: when planning non-myopically the agent is able to utilize the accurate "
           "(robot) sensors more effectively than when planning myopically (correct predictions)."),
    sizes={"full": {**RING, "robot_p": 0.9, "stays": [0.9, 0.7], "n_beliefs": 1000, "expansion": "simulate",
                    "episodes": 200},
           "quick": {"cells": 5, "n_beliefs": 300, "episodes": 100},
           "tiny": {"cells": 4, "n_beliefs": 40, "horizon": 4, "episodes": 20, "steps": 15}},
    compute=_compute_robot, plot=_plot_robot, headline=_head_robot)
