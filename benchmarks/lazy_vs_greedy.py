"""Why lazy greedy's value is below greedy's at ring (20, 4), |B| = 1000, h = 10 (issue 27, deliverable 4).

Lazy greedy (Minoux) re-evaluates only the elements whose stale bound ρ_e = Δ(e | 𝔞_j) (its gain at an
earlier step j) reaches the best fresh gain: exact when Q(b, ·) is submodular (Δ(e | 𝔞_k) ≤ Δ(e | 𝔞_j)
for 𝔞_j ⊆ 𝔞_k), not otherwise. This script runs greedy's chain Γ_0 … Γ_h once and, at every backup,
both maximizers on the *same* Γ_{t−1} (so that the difference is the maximizer's, not the chain's):

* the beliefs where lazy's set differs from greedy's, and Q(b, lazy's set) − Q(b, greedy's set);
* for each such belief (up to ``--explain``), the step k where lazy left greedy's path, the element e
  that greedy took there, its stale bound Δ(e | 𝔞_j) and its true gain Δ(e | 𝔞_k) > Δ(e | 𝔞_j) — a
  measured violation of submodularity (an increasing marginal gain), which is what makes a stale
  bound invalid — or, if none, a tie (gains within the tie tolerance).

Then both whole solves (each its own chain), V_h(b0) and the gap. ::

    python benchmarks/lazy_vs_greedy.py --cells 20 --k 4 --beliefs 1000 --horizon 10 \
        --out benchmarks/results/lazy_vs_greedy.json
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402

from apverify.problems import ring_tracking  # noqa: E402
from solvers.backup import Exhaustive, _exhaustive_future, pbvi_backup  # noqa: E402
from solvers.backup_model import BackupModel  # noqa: E402
from apverify.conventions import first_max, tie_tolerance  # noqa: E402
from solvers.pbvi import PBVISolver, _prune  # noqa: E402


class _Recorder(Exhaustive):
    """The exhaustive maximizer, keeping the table Q(b, 𝔞) of every candidate 𝔞 it maximized over."""

    def select(self, ctx):
        self.Q = ctx.q(slice(None), lambda: _exhaustive_future(ctx.bm, ctx.Bp, ctx.Gamma, ctx.M, ctx.stats))
        return super().select(ctx)


class Oracle:
    """Q(b, 𝔞) at one belief for every sensor set 𝔞 (one exhaustive backup of that belief)."""

    def __init__(self, bm, b, Gamma):
        rec = _Recorder()
        pbvi_backup(bm, b[None], Gamma, maximizer=rec)
        self.bm, self.row = bm, rec.Q[0]

    def __call__(self, s) -> float:
        return float(self.row[self.bm.sets.rank(tuple(sorted(s)))])


def greedy_path(Q, N, K):
    """Algorithm 1 on the oracle: the elements in the order picked (ties to the lowest index)."""
    path: list = []
    for _ in range(K):
        cand = [e for e in range(N) if e not in path]
        q = np.array([Q(path + [e]) for e in cand])
        path.append(cand[int(first_max(q))])
    return path


def lazy_path(Q, N, K):
    """The rule of ``greedy_select(lazy=True)`` on the oracle, for one belief: the first step evaluates
    every element; later steps evaluate the element of largest stale bound, then every element whose
    bound reaches the best fresh value minus the tie tolerance. Returns the path and, per step, the
    stale bounds ρ_e = Δ(e | 𝔞_j) and the step j each was last evaluated at."""
    path: list = []
    q0 = Q([])
    rho = {e: Q([e]) - q0 for e in range(N)}
    when = {e: 0 for e in range(N)}
    qc = q0
    path.append(int(first_max(np.array([rho[e] + q0 for e in range(N)]))))
    qc = Q(path)
    trace = []
    for k in range(1, K):
        cand = [e for e in range(N) if e not in path]
        key = np.array([qc + rho[e] for e in cand])
        top = cand[int(key.argmax())]
        fresh = {top: Q(path + [top])}
        best = fresh[top]
        for e, kk in zip(cand, key):
            if e != top and kk >= best - tie_tolerance(best):
                fresh[e] = Q(path + [e])
        trace.append({"step": k, "bounds": {e: (rho[e], when[e]) for e in cand}, "fresh": dict(fresh)})
        for e, v in fresh.items():
            rho[e], when[e] = v - qc, k
        es = list(fresh)
        pick = es[int(first_max(np.array([fresh[e] for e in es])))]
        path.append(pick)
        qc = fresh[pick]
    return path, trace


def explain(bm, b, Gamma, g_set, l_set, N, K):
    """Where lazy left greedy's path and why: the element greedy took, its stale bound (its gain at an
    earlier, smaller set) and its true gain at the larger set — an increase is a measured violation
    of submodularity; without one the sets differ by a tie."""
    Q = Oracle(bm, b, Gamma)
    gp = greedy_path(Q, N, K)
    lp, trace = lazy_path(Q, N, K)
    out = {"greedy_path": gp, "lazy_path": lp, "replayed": sorted(gp) == sorted(g_set) and sorted(lp) == sorted(l_set),
           "q_greedy": Q(gp), "q_lazy": Q(lp)}
    k = next((i for i, (x, y) in enumerate(zip(gp, lp)) if x != y), None)
    if k is None or k == 0:
        out["cause"] = "same sets" if k is None else "first step (no stale bound)"
        return out
    e = gp[k]
    pre = lp[:k]
    rho_e, j = trace[k - 1]["bounds"][e]
    true_gain = Q(pre + [e]) - Q(pre)
    fresh = trace[k - 1]["fresh"]
    chosen_gain = fresh[lp[k]] - Q(pre)
    out.update(step=k, prefix=pre, greedy_element=e, lazy_element=lp[k], stale_bound=rho_e,
               bound_from_step=j, bound_set=pre[:j], true_gain=true_gain, lazy_gain=chosen_gain,
               cause="non-submodular" if true_gain > rho_e + tie_tolerance(Q(pre)) else "tie")
    return out


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--cells", type=int, default=20)
    p.add_argument("--k", type=int, default=4)
    p.add_argument("--false-positive", type=float, default=0.0)
    p.add_argument("--beliefs", type=int, default=1000)
    p.add_argument("--horizon", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--explain", type=int, default=40, help="disagreeing beliefs explained per backup (at most)")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    model = ring_tracking(a.cells, a.k, false_positive=a.false_positive)
    mk = lambda mx: PBVISolver(horizon=a.horizon, maximizer=mx, beliefs=a.beliefs,   # noqa: E731
                               tangents="per-state:3", seed=a.seed)
    solver = mk("greedy")
    B = solver.belief_set(model, {})
    bm = BackupModel(model, solver.tangents, solver.sparse)
    Gamma, _ = solver.terminal_vectors(bm)
    rows = []
    N = a.cells
    for t in range(1, a.horizon + 1):
        rg = pbvi_backup(bm, B, Gamma, maximizer="greedy")
        rl = pbvi_backup(bm, B, Gamma, maximizer="lazy")
        diff = [i for i in range(len(B)) if tuple(rg.actions[i]) != tuple(rl.actions[i])]
        dq = rl.q[diff] - rg.q[diff]
        why = []
        for i in diff[: a.explain]:
            w = explain(bm, B[i], Gamma, rg.actions[i], rl.actions[i], N, a.k)
            w.update(belief=i, q_lazy_minus_greedy=float(rl.q[i] - rg.q[i]))
            why.append(w)
        n_ns = sum(w["cause"] == "non-submodular" for w in why)
        row = {"t": t, "beliefs": len(B), "differ": len(diff), "lazy_below": int((dq < 0).sum()),
               "lazy_above": int((dq > 0).sum()), "sum_q_lazy_minus_greedy": float(dq.sum()),
               "min_q_lazy_minus_greedy": float(dq.min()) if len(dq) else 0.0,
               "explained": len(why), "non_submodular": n_ns, "examples": why}
        rows.append(row)
        print(f"t={t}: {len(diff)} of {len(B)} beliefs differ (lazy below greedy at {row['lazy_below']}, above at "
              f"{row['lazy_above']}; Σ ΔQ = {row['sum_q_lazy_minus_greedy']:.4g}, min {row['min_q_lazy_minus_greedy']:.4g}); "
              f"of {len(why)} explained, {n_ns} by an increasing marginal gain", flush=True)
        keep, _ = _prune(rg.vectors, 0.0, B, solver._prune_mode())
        Gamma = rg.vectors[keep]
    whole = {}
    for mx in ("exhaustive", "greedy", "lazy") if a.beliefs * a.horizon <= 2000 else ("greedy", "lazy"):
        t0 = time.perf_counter()
        res = mk(mx).solve(model)
        whole[mx] = {"value_b0": float(res.stats["value_b0"][-1]), "time_s": time.perf_counter() - t0}
        print(mx, whole[mx], flush=True)
    out = {"benchmark": "lazy_vs_greedy", "settings": vars(a), "backups": rows, "whole": whole}
    if a.out:
        write_json(a.out, out)
    return out


if __name__ == "__main__":
    main()
