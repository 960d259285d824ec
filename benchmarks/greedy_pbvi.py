"""Greedy PBVI vs exhaustive PBVI on the ring tracking problem (paper Section 7.3, Figure 8).

For each (N, K) every maximizer runs h backups from the same belief set B (b0 and random
reachable beliefs, seeded), with Γρ = tangents of −H at q ∈ {0.5, 0.8, 0.95} on each state (the
rest spread uniformly; 3N vectors). Each backup is timed (the minimum of a few repeats, so that
other processes on the machine inflate the numbers less) and its matrix-product flops are
compared with the rate numpy's ``@`` reaches on the kernel's own shapes, measured here.

Two observation models: ``false_positive = 0.05`` (every joint observation of K cameras is
possible: 2^K posteriors per set) and the default ring (``false_positive = 0``: a camera detects
only its own cell, so K cameras have 1 + K possible joint readings, and single-state posteriors
are evaluated in closed form — generic sparsity that every maximizer uses alike).

Exhaustive backups above ``--cap`` seconds (estimated first on a subset of the candidates) are
not run: their time is the kernel's flops over the rate measured on that subset ("est.").

    python benchmarks/greedy_pbvi.py            # full table, writes benchmarks/results/greedy_pbvi.json
    python benchmarks/greedy_pbvi.py --quick    # small run
    python benchmarks/greedy_pbvi.py --sizes 11x3,20x4 --out /tmp/g.json   # chosen sizes only
    python benchmarks/greedy_pbvi.py --sizes 11x3,20x4 --beliefs 200,500,1000   # speedup against |B|

The counting limit of a row is what the speedup would be if an evaluation (or a joint-observation
branch) cost the same in every maximizer: exhaustive's count over lazy's.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path


def _args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="small run: N <= 11, |B| = 50, h = 3")
    p.add_argument("--beliefs", default="200",
                   help="|B|, or a comma list for a sweep, e.g. 200,500,1000 (default 200)")
    p.add_argument("--horizon", type=int, default=4, help="backups h (default 4)")
    p.add_argument("--cap", type=float, default=20.0, help="skip exhaustive backups estimated above this (s)")
    p.add_argument("--threads", type=int, default=1,
                   help="OpenBLAS threads (default 1: stable timings on a shared machine; 0 = library default)")
    p.add_argument("--false-positive", type=float, nargs="*", default=None,
                   help="observation models to run (default: 0.05 and 0)")
    p.add_argument("--sizes", default=None,
                   help="only these (N, K), e.g. 11x3,20x4 (default: the full table; quick iteration)")
    p.add_argument("--rewards", choices=("tangents", "indicator"), default="tangents",
                   help="Γρ: tangents of −H (default) or the paper's Section 7.3 vectors α_i(s) = [s = i] "
                        "(POMDP-IR prediction rewards; the paper plans h = 10)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "greedy_pbvi.json"))
    return p.parse_args(argv)


ARGS = _args() if __name__ == "__main__" else None
if ARGS is not None and ARGS.threads > 0:     # must precede the first numpy import
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(ARGS.threads)

import numpy as np  # noqa: E402

from apverify.problems import ring_tracking  # noqa: E402
from solvers.backup import BackupModel, pbvi_backup  # noqa: E402
from solvers.belief_sets import reachable_beliefs  # noqa: E402
from apverify.tangents import per_state_points  # noqa: E402
from solvers.pbvi import prune_vectors  # noqa: E402

SIZES = [(5, 2), (8, 3), (11, 3), (15, 4), (20, 4), (30, 5)]
QUICK_SIZES = [(5, 2), (8, 3), (11, 3)]
MAXIMIZERS = ("exhaustive", "greedy", "lazy")
Q_MASSES = (0.5, 0.8, 0.95)


def tangents(S: int, masses=Q_MASSES) -> np.ndarray:
    """ln c at the points with mass q on one state and (1 − q)/(S − 1) on the others
    (:func:`apverify.tangents.per_state_points`)."""
    return np.log(per_state_points(S, len(masses), q=masses))


def reward_vectors(S: int, kind: str) -> np.ndarray:
    """Γρ of the benchmark: ``tangents`` (:func:`tangents`) or ``indicator`` (the identity)."""
    return tangents(S) if kind == "tangents" else np.eye(S)


def matmul_rate(m: int, k: int, n: int, repeats: int = 7, seed: int = 0) -> float:
    """GFLOP/s of numpy ``A @ B`` for A (m, k), B (k, n): the best of ``repeats``."""
    rng = np.random.default_rng(seed)
    A, B = rng.random((m, k)), rng.random((k, n))
    A @ B
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        A @ B
        best = min(best, time.perf_counter() - t)
    return 2.0 * m * k * n / best / 1e9


def timed_backup(bm, B, Gamma, maximizer, repeats, **kw):
    best, res = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        res = pbvi_backup(bm, B, Gamma, maximizer=maximizer, **kw)
        best = min(best, time.perf_counter() - t)
    res.stats["time_s"] = best
    return res


_BLOCKS: dict = {}


def block_list(bm) -> list[tuple[int, int, int]]:
    """(first candidate, candidates, dense columns) of each compiled block of ``bm``."""
    hit = _BLOCKS.get(id(bm))
    if hit is None or hit[0] is not bm:        # an id can be reused once a model is freed
        hit = _BLOCKS[id(bm)] = (bm, [(blk.start, blk.n, blk.D.shape[1]) for blk in bm.blocks()])
    return hit[1]


def exhaustive_flops(bm, nB: int, nG: int) -> tuple[float, int]:
    """Flops and dense posteriors of one exhaustive backup (from the compiled columns)."""
    cols = sum(c for _, _, c in block_list(bm))
    return 2.0 * nB * nG * bm.S * cols, nB * cols


def estimate_exhaustive(bm, B, Gamma) -> tuple[float, float]:
    """(estimated seconds, measured GFLOP/s) of an exhaustive backup, timed on whole blocks of
    the largest sets covering about 3 % of the candidates (at least one block)."""
    blocks = block_list(bm)
    big = [b for b in blocks if b[2] / max(b[1], 1) >= max(c / max(n, 1) for _, n, c in blocks) * 0.99]
    step = max(1, int(len(big) / max(1.0, 0.03 * bm.n_candidates / max(big[0][1], 1))))
    chosen = big[::step]
    sub = np.concatenate([np.arange(s, s + n) for s, n, _ in chosen])
    res = pbvi_backup(bm, B, Gamma, maximizer="exhaustive", candidates=sub)
    rate = res.stats["flops"] / res.stats["time_s"]
    flops, _ = exhaustive_flops(bm, len(B), len(Gamma))
    return flops / rate, rate / 1e9


def run_maximizer(bm, B, G, mx, args, greedy_gammas=None) -> tuple[dict, list]:
    """h backups with one maximizer; exhaustive backups over the cap are estimated on greedy's Γ."""
    Gamma, per, gammas, skipped = G, [], [G], False
    for t in range(1, args.horizon + 1):
        reps = 5
        if mx == "exhaustive":
            ref = greedy_gammas[t - 1] if skipped else Gamma
            est = estimate_exhaustive(bm, B, ref)[0]
            if skipped or est > args.cap:
                skipped = True
                flops, dense = exhaustive_flops(bm, len(B), len(ref))
                per.append({"time_s": est, "estimated": True, "flops": flops, "dense_branches": dense,
                            "candidate_evaluations": len(B) * bm.n_candidates, "branches": None,
                            "vectors_in": len(ref)})
                continue
            reps = 3 if est < 0.5 else 1
        res = timed_backup(bm, B, Gamma, mx, reps)
        s = {k: res.stats[k] for k in ("time_s", "flops", "dense_branches", "candidate_evaluations", "branches")}
        s.update(estimated=False, vectors_in=len(Gamma))
        per.append(s)
        Gamma = res.vectors[prune_vectors(res.vectors)]
        gammas.append(Gamma)
    est = any(p["estimated"] for p in per)
    rec = {"time_per_backup_s": float(np.mean([p["time_s"] for p in per])), "estimated": est,
           "backups": per, "value_b0": None if est else float((Gamma @ B[0]).max()),
           "candidate_evaluations": float(np.mean([p["candidate_evaluations"] for p in per])),
           "branches": None if est else float(np.mean([p["branches"] for p in per])),
           "dense_branches": float(np.mean([p["dense_branches"] for p in per])),
           "gflops": float(sum(p["flops"] for p in per) / sum(p["time_s"] for p in per) / 1e9)}
    return rec, gammas


def run_size(N, K, fp, args) -> dict:
    model = ring_tracking(N, K, false_positive=fp)
    G = reward_vectors(N, args.rewards)
    bm = BackupModel(model, G)
    B = reachable_beliefs(model, args.beliefs, max(args.horizon - 1, 1), seed=args.seed)
    row = {"N": N, "K": K, "false_positive": fp, "n_candidates": bm.n_candidates, "n_beliefs": len(B),
           "n_tangents": len(G), "horizon": args.horizon}
    row["greedy"], greedy_gammas = run_maximizer(bm, B, G, "greedy", args)
    row["lazy"], _ = run_maximizer(bm, B, G, "lazy", args)
    row["exhaustive"], _ = run_maximizer(bm, B, G, "exhaustive", args, greedy_gammas)
    nG = len(greedy_gammas[-1])
    rb = max(1, 384 // nG)
    row["matmul_gflops"] = {"exhaustive_shape": matmul_rate(rb * nG, N, max(64, (1 << 19) // (rb * nG))),
                            "greedy_shape": matmul_rate(nG, N, 4096)}
    ref = max(row["matmul_gflops"].values())
    for mx in MAXIMIZERS:
        row[mx]["rate_fraction"] = row[mx]["gflops"] / ref
    tE, vE = row["exhaustive"]["time_per_backup_s"], row["exhaustive"]["value_b0"]
    for mx in ("greedy", "lazy"):
        row[mx]["speedup"] = tE / row[mx]["time_per_backup_s"]
        row[mx]["gap_percent"] = None if vE is None else 100 * (vE - row[mx]["value_b0"]) / abs(vE)
    return row


def decomposed_vs_naive(args) -> list[dict]:
    out = []
    for N, K in [(5, 2), (8, 3)]:
        model = ring_tracking(N, K, false_positive=0.05)
        G = tangents(N)
        bm = BackupModel(model, G)
        B = reachable_beliefs(model, args.beliefs, max(args.horizon - 1, 1), seed=args.seed)
        for mx in ("exhaustive", "greedy"):
            rec = {"N": N, "K": K, "maximizer": mx, "n_prediction_actions": len(G)}
            vals = {}
            for dec in (True, False):
                Gamma, ts = G, []
                for _ in range(3):
                    res = timed_backup(bm, B, Gamma, mx, 1, decomposed=dec)
                    ts.append(res.stats["time_s"])
                    Gamma = res.vectors[prune_vectors(res.vectors)]
                vals[dec] = (B @ Gamma.T).max(axis=1)
                rec["decomposed_s" if dec else "naive_s"] = float(np.mean(ts))
            rec["max_value_difference"] = float(np.abs(vals[True] - vals[False]).max())
            out.append(rec)
    return out


def counting_limits(row) -> tuple:
    """Exhaustive's evaluations and branches per backup over lazy's (None where not counted)."""
    E, L = row["exhaustive"], row["lazy"]
    ev = E["candidate_evaluations"] / L["candidate_evaluations"]
    br = None if E["branches"] is None or not L["branches"] else E["branches"] / L["branches"]
    return ev, br


def print_summary(rows, file=sys.stdout):
    """One line per (observation model, N, K, |B|): the speedups against the counting limits."""
    print("| false_positive | N | K | \\|B\\| | exhaustive ms | greedy ms | lazy ms | speedup G | speedup L "
          "| counting limit L (evals / branches) | gap G % |", file=file)
    print("|---|---|---|---|---|---|---|---|---|---|---|", file=file)
    for r in rows:
        E, Gr, L = r["exhaustive"], r["greedy"], r["lazy"]
        ev, br = counting_limits(r)
        gap = "—" if Gr["gap_percent"] is None else f"{Gr['gap_percent']:.2f}"
        print(f"| {r['false_positive']:g} | {r['N']} | {r['K']} | {r['n_beliefs']} | "
              f"{_fmt_t(E['time_per_backup_s'], E['estimated'])} | {_fmt_t(Gr['time_per_backup_s'])} | "
              f"{_fmt_t(L['time_per_backup_s'])} | {Gr['speedup']:.1f}× | {L['speedup']:.1f}× | "
              f"{ev:.1f}× / {'—' if br is None else f'{br:.1f}×'} | {gap} |", file=file)


def _fmt_t(x, est=False):
    s = f"{x * 1e3:.1f}" if x < 10 else f"{x * 1e3:.3g}"
    return s + (" est." if est else "")


def print_table(rows, file=sys.stdout):
    cols = ["N", "K", "actions", "exhaustive ms", "greedy ms", "lazy ms", "speedup G", "speedup L",
            "V(b0) E", "V(b0) G", "V(b0) L", "gap G %", "evals/backup E / G / L",
            "branches/backup E / G / L", "counting limit L (evals / branches)", "rate E / G / L"]
    print("| " + " | ".join(cols) + " |", file=file)
    print("|" + "---|" * len(cols), file=file)

    def v(x):
        return "—" if x is None else f"{x:.4f}"

    def g(x):
        return "—" if x is None else f"{x:.3g}"

    for r in rows:
        E, Gr, L = r["exhaustive"], r["greedy"], r["lazy"]
        gap = "—" if Gr["gap_percent"] is None else f"{Gr['gap_percent']:.2f}"
        cells = [r["N"], r["K"], r["n_candidates"], _fmt_t(E["time_per_backup_s"], E["estimated"]),
                 _fmt_t(Gr["time_per_backup_s"]), _fmt_t(L["time_per_backup_s"]),
                 f"{Gr['speedup']:.1f}×", f"{L['speedup']:.1f}×", v(E["value_b0"]), v(Gr["value_b0"]),
                 v(L["value_b0"]), gap,
                 " / ".join(g(x["candidate_evaluations"]) for x in (E, Gr, L)),
                 " / ".join(g(x["branches"]) for x in (E, Gr, L)),
                 " / ".join("—" if x is None else f"{x:.1f}×" for x in counting_limits(r)),
                 " / ".join(f"{x['rate_fraction']:.0%}" for x in (E, Gr, L))]
        print("| " + " | ".join(str(c) for c in cells) + " |", file=file)


def main(args) -> dict:
    beliefs = [int(x) for x in str(args.beliefs).split(",")]
    if args.quick:
        sizes, args.horizon = QUICK_SIZES, min(args.horizon, 3)
        beliefs = [min(nb, 50) for nb in beliefs]
    else:
        sizes = SIZES
    if args.sizes:
        sizes = [tuple(int(x) for x in nk.lower().split("x")) for nk in args.sizes.split(",")]
    fps = args.false_positive if args.false_positive is not None else ([0.05] if args.quick else [0.05, 0.0])
    result = {"benchmark": "greedy_pbvi", "settings": {
        "beliefs": beliefs, "horizon": args.horizon, "rewards": args.rewards, "tangent_masses": Q_MASSES,
        "cap_s": args.cap,
        "seed": args.seed, "threads": args.threads, "quick": args.quick, "sizes": args.sizes, "stay": 0.7, "p": 0.7},
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "cpus": os.cpu_count(), "platform": platform.platform(),
                    "square_matmul_gflops": matmul_rate(1000, 1000, 1000, 3)},
        "tables": {}}
    every = []
    for nb in beliefs:
        args.beliefs = nb
        for fp in fps:
            rows = []
            for N, K in sizes:
                t = time.perf_counter()
                rows.append(run_size(N, K, fp, args))
                print(f"  ring N={N} K={K} fp={fp} |B|={nb}: {time.perf_counter() - t:.1f} s",
                      file=sys.stderr, flush=True)
            result["tables"][str(fp) if len(beliefs) == 1 else f"{fp}|B={nb}"] = rows
            every += rows
            gr = f"|Γρ| = 3N (q ∈ {Q_MASSES})" if args.rewards == "tangents" else "Γρ = {α_i(s) = [s = i]}"
            print(f"\nring, false_positive = {fp}: |B| = {nb}, h = {args.horizon}, {gr}, γ = 0.99, "
                  f"threads = {args.threads}, cap = {args.cap:g} s")
            print_table(rows)
    args.beliefs = beliefs[0]
    print("\nspeedups against the counting limits")
    print_summary(every)
    result["decomposed_vs_naive"] = decomposed_vs_naive(args)
    print("\ndecomposed vs naive POMDP-IR backups (ring, false_positive = 0.05, mean of 3 backups)")
    print("| N | K | maximizer | \\|A_p\\| | decomposed ms | naive ms | ratio | max \\|ΔV\\| |")
    print("|---|---|---|---|---|---|---|---|")
    for r in result["decomposed_vs_naive"]:
        print(f"| {r['N']} | {r['K']} | {r['maximizer']} | {r['n_prediction_actions']} | {r['decomposed_s'] * 1e3:.1f} | "
              f"{r['naive_s'] * 1e3:.1f} | {r['naive_s'] / r['decomposed_s']:.1f}× | {r['max_value_difference']:.1e} |")
    print(f"\nnumpy @ 1000x1000x1000: {result['machine']['square_matmul_gflops']:.1f} GFLOP/s")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1))
    print(f"wrote {out}", file=sys.stderr)
    return result


if __name__ == "__main__":
    main(ARGS)
