"""Figures perfComp (c, d) and belFluct: the max of the belief along a trajectory.

The paper draws, for one trajectory, the max of the agent's belief (red) and marks with blue
lines the steps where the selected camera observes the person's cell. Its claims: once
POMDP-IR has a good estimate it proactively watches the cells the person may move to, while
coverage (and a myopic policy) keeps watching where it believes her to be; hence the max of the
belief "often drops below 0.5" for coverage and myopic policies, "rarely" for POMDP-IR.

We simulate POMDP-IR (non-myopic PBVI), myopic POMDP-IR and coverage with one seed (common
random numbers: the person's walk and the sensors' noise are the same for all three) and report,
over all episodes, the fraction of steps with max b < 0.5, the mean max b, the fraction of steps
where the person's cell was watched, and correct predictions; the figure shows episode
``show_episode``.
"""

from __future__ import annotations

import numpy as np

from proofs_checks.experiments._common import Experiment, Outcome, bar_panel, fmt_ms, mean_se, paired
from proofs_checks.experiments._policies import myopic_policy, pomdp_ir_policy, solve_coverage, solve_pomdp_ir
from proofs_checks.experiments.single_person import RING, ring_model
from solvers.simulate import simulate

__all__ = ["BELIEF_FLUCTUATION", "watched_cell"]


def watched_cell(sim) -> np.ndarray:
    """Whether a selected camera watches the person's cell at each step, (E, steps).

    On the ring camera i watches cell i, so this is ``s_{t+1} ∈ 𝔞_t`` (the paper's blue lines).
    """
    acts = sim.action_list
    return np.array([[int(s) in acts[a] for a, s in zip(arow, srow)]
                     for arow, srow in zip(sim.action_index, sim.states[:, 1:])], dtype=bool)


def _compute(p, seeds, log=None):
    model = ring_model(p)
    kw = dict(horizon=p["horizon"], n_beliefs=p["n_beliefs"], expansion=p["expansion"], seed=seeds("solve"))
    res, t_ir = solve_pomdp_ir(model, **kw)
    cov, t_cov = solve_coverage(model, **kw)
    pols = {"POMDP-IR (non-myopic)": pomdp_ir_policy(model, res, p["act"]), "myopic POMDP-IR": myopic_policy(model),
            "coverage": cov}
    s_sim = seeds("simulate")
    sims = {n: simulate(model, pol, episodes=p["episodes"], steps=p["steps"], seed=s_sim) for n, pol in pols.items()}
    results = {k: {} for k in ("below_half_fraction", "mean_belief_max", "watched_fraction", "correct_predictions")}
    series = {"episode": int(p["show_episode"]), "belief_max": {}, "watched": {}, "cell": {}}
    e = int(p["show_episode"]) % p["episodes"]
    for n, s in sims.items():
        bm = s.belief_max[:, 1:]
        w = watched_cell(s)
        results["below_half_fraction"][n] = mean_se((bm < 0.5).mean(1))
        results["mean_belief_max"][n] = mean_se(bm.mean(1))
        results["watched_fraction"][n] = mean_se(w.mean(1))
        results["correct_predictions"][n] = mean_se(s.correct_predictions)
        series["belief_max"][n] = s.belief_max[e].tolist()
        series["watched"][n] = w[e].astype(int).tolist()
        series["cell"][n] = s.states[e].tolist()
    ref = "POMDP-IR (non-myopic)"
    results["below_half_minus_pomdp_ir"] = {
        n: paired((sims[n].belief_max[:, 1:] < 0.5).mean(1), (sims[ref].belief_max[:, 1:] < 0.5).mean(1))
        for n in sims if n != ref}
    return Outcome(results, {"solve_pomdp_ir_s": t_ir, "solve_coverage_s": t_cov}, series)


def _plot(o, p, fig):
    names = list(o.series["belief_max"])
    axes = fig.subplots(len(names) + 1, 1, sharex=False)
    for ax, n in zip(axes, names):
        bmax = np.asarray(o.series["belief_max"][n])
        w = np.asarray(o.series["watched"][n])
        t = np.arange(bmax.size)
        for step in np.flatnonzero(w) + 1:
            ax.axvline(step, color="tab:blue", lw=1.2, alpha=0.6)
        ax.plot(t, bmax, color="tab:red", lw=1.5)
        ax.axhline(0.5, color="grey", ls=":", lw=1)
        ax.set_ylim(0, 1.02)
        ax.set_ylabel("max b")
        ax.set_title(f"{n}: episode {o.series['episode']} (blue: camera on the person's cell)", fontsize=9)
    axes[-2].set_xlabel("time step")
    r = o.results
    bar_panel(axes[-1], names, {"steps with max b < 0.5": [r["below_half_fraction"][n] for n in names],
                                "steps watching the person": [r["watched_fraction"][n] for n in names]},
              ylabel="fraction of steps", title=f"over {p['episodes']} episodes")


def _head(r, t=None):
    return [f"{n}: max b < 0.5 on {fmt_ms(v, 3)} of steps; mean max b {fmt_ms(r['mean_belief_max'][n], 3)}; "
            f"watching the person {fmt_ms(r['watched_fraction'][n], 3)}; correct {fmt_ms(r['correct_predictions'][n])}"
            for n, v in r["below_half_fraction"].items()] + [
        f"{n} − POMDP-IR, fraction below 0.5: {fmt_ms(v, 3)}" for n, v in r["below_half_minus_pomdp_ir"].items()]


BELIEF_FLUCTUATION = Experiment(
    name="belief-fluctuation",
    title="max of the belief along trajectories: POMDP-IR vs myopic vs coverage",
    paper=("Figures perfComp (c, d) and belFluct: the max of the belief often drops below 0.5 for the coverage "
           "and myopic policies but rarely for (non-myopic) POMDP-IR, which proactively watches neighbouring "
           "cells; non-myopic policies exhibit less fluctuation in belief and accumulate more reward."),
    sizes={"full": {**RING, "show_episode": 0},
           "quick": {"n_beliefs": 150, "episodes": 100},
           "tiny": {"cells": 6, "n_beliefs": 40, "horizon": 4, "episodes": 20, "steps": 20}},
    compute=_compute, plot=_plot, headline=_head, figsize=(10.0, 9.0))
