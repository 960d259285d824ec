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
    p.add_argument("--whole", action="store_true",
                   help="whole solves instead of the per-backup tables: `apverify solve ... --json` and "
                        "PBVISolver.solve, each run in a fresh subprocess, interleaved, min of --repeats")
    p.add_argument("--scaling", action="store_true",
                   help="greedy / lazy whole solves against N (K = 3, and K = 5 at N = 100) and h, with "
                        "peak RSS, flops and the fraction of numpy's product rate (one subprocess per run)")
    p.add_argument("--grid", action="store_true",
                   help="issue 27: `apverify solve` whole solves at |B| in --beliefs (default 200,1000) and h in "
                        "--horizons (default 4,10) on ring (11, 3, fp 0.05) and (20, 4): speed-up of greedy and lazy "
                        "over exhaustive and their gap at b0, one fresh process per run, load recorded")
    p.add_argument("--repeats", type=int, default=3, help="repeats of each whole solve (--whole, --scaling)")
    p.add_argument("--ns", default="11,20,40,80,160,320,640,1280", help="N of the scaling table (K = 3)")
    p.add_argument("--horizons", default="10,100,500", help="h of the horizon table (--scaling)")
    p.add_argument("--worker", default=None, help=argparse.SUPPRESS)   # one JSON run config (internal)
    return p.parse_args(argv)


ARGS = _args() if __name__ == "__main__" else None
if ARGS is not None and ARGS.threads > 0:     # must precede the first numpy import
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(ARGS.threads)

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # benchmarks/_common, also when loaded by path
from _common import machine, peak_rss_bytes, write_json  # noqa: E402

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


# -- whole solves, each in a fresh subprocess (so that peak RSS and first-call costs are per run) --

def _spec(N, K, fp) -> str:
    return f"ring:cells={N},k={K}" + (f",false_positive={fp:g}" if fp else "")


def worker(cfg: dict) -> dict:
    """One run of ``cfg`` in this process: an API solve (``kind="api"``) or the command line
    (``kind="cli"``: ``apverify solve ... --json``, its ``time_s``). Prints one JSON line."""
    import subprocess

    out = dict(cfg)
    N, K, fp, mx = cfg["N"], cfg["K"], cfg["fp"], cfg["maximizer"]
    if cfg["kind"] == "cli":
        exe = Path(sys.executable).with_name("apverify")      # the console script a user runs
        cmd = ([str(exe)] if exe.exists() else [sys.executable, "-m", "apverify.cli"]) + [
               "solve", _spec(N, K, fp), "--solver", "pbvi",
               "--maximizer", mx, "--beliefs", str(cfg["beliefs"]), "--horizon", str(cfg["horizon"]),
               "--tangents", "per-state:3", "--json"]
        cmd += [f"--{k.replace('_', '-')}={v}" for k, v in cfg.get("cli_flags", {}).items()]
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, check=True)
        d = json.loads(r.stdout)
        out.update(time_s=d["time_s"], value_b0=d["value"], vectors=d["vectors"][-1],
                   wall_s=time.perf_counter() - t0, load_avg=os.getloadavg()[0])
        return out
    from solvers.pbvi import PBVISolver
    model = ring_tracking(N, K, false_positive=fp)
    G = "per-state:3" if cfg.get("rewards", "tangents") == "tangents" else np.eye(N)
    solver = PBVISolver(horizon=cfg["horizon"], maximizer=mx, beliefs=cfg["beliefs"], tangents=G,
                        seed=cfg.get("seed", 0), prune=cfg.get("prune", True))
    t = time.perf_counter()
    res = solver.solve(model)
    out["time_s"] = time.perf_counter() - t
    st = res.stats
    out.update(time_expansion_s=st["time_expansion_s"], time_backups_s=float(sum(st["time_per_backup_s"])),
               time_per_backup_s=float(np.mean(st["time_per_backup_s"])), value_b0=float(st["value_b0"][-1]),
               vectors=[b["vectors"] for b in st["backups"]][-1] if st["backups"] else None,
               max_vectors=max((b["vectors"] for b in st["backups"]), default=None),
               flops=float(sum(b["flops"] for b in st["backups"])),
               low_rank_ops=float(sum(b.get("low_rank_ops", 0.0) for b in st["backups"])),
               candidate_evaluations=float(sum(b["candidate_evaluations"] for b in st["backups"])),
               n_candidates=st["n_candidates"], n_beliefs=st["n_beliefs"],
               peak_rss_mb=peak_rss_bytes() / 2**20)
    if cfg.get("rate"):
        nG = min(cfg["beliefs"], 3 * N)
        out["matmul_gflops"] = matmul_rate(nG, N, 4096)
    return out


def _run(cfg: dict) -> dict:
    import subprocess

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    r = subprocess.run([sys.executable, __file__, "--worker", json.dumps(cfg)], capture_output=True,
                       text=True, env=env)
    if r.returncode:
        return dict(cfg, error=(r.stderr.strip().splitlines() or ["?"])[-1])
    return json.loads(r.stdout.strip().splitlines()[-1])


def _interleaved(cfgs: list, repeats: int, label, log: str | None = None) -> list:
    """Every config ``repeats`` times, round-robin; per config the run of least time (and the
    largest peak RSS, which does not depend on the machine's load). ``log``: a JSON-lines file that
    receives every run as it finishes and whose runs (of the same config) are reused, not re-run."""
    best: dict = {}
    done: dict = {}
    if log and Path(log).exists():
        for line in Path(log).read_text().splitlines():
            d = json.loads(line)
            done.setdefault(json.dumps(d["cfg"], sort_keys=True), []).append(d["result"])
    for r in range(repeats):
        for i, c in enumerate(cfgs):
            t = time.perf_counter()
            prev = done.get(json.dumps(c, sort_keys=True), [])
            if len(prev) > r:
                res = prev[r]
            else:
                res = _run(c)
                if log:
                    with open(log, "a") as f:
                        f.write(json.dumps({"cfg": c, "result": res}) + "\n")
            print(f"  [{r + 1}/{repeats}] {label(c)}: {res.get('time_s', res.get('error'))} "
                  f"({time.perf_counter() - t:.1f} s wall)", file=sys.stderr, flush=True)
            old = best.get(i)
            if old is None or ("time_s" in res and ("time_s" not in old or res["time_s"] < old["time_s"])):
                if old is not None and "peak_rss_mb" in old and "peak_rss_mb" in res:
                    res["peak_rss_mb"] = max(res["peak_rss_mb"], old["peak_rss_mb"])
                best[i] = res
            res["repeats"] = r + 1
    return [best[i] for i in range(len(cfgs))]


def whole(args) -> dict:
    """Lazy / greedy vs exhaustive whole solves through the command line and the API."""
    nb = int(str(args.beliefs).split(",")[0])
    sizes = [(11, 3, 0.05), (20, 4, 0.05), (11, 3, 0.0), (20, 4, 0.0)]
    if args.sizes:
        sizes = [tuple(int(x) for x in nk.lower().split("x")) + (fp,) for nk in args.sizes.split(",")
                 for fp in (args.false_positive if args.false_positive is not None else [0.05, 0.0])]
    cfgs = [dict(kind=kind, N=N, K=K, fp=fp, maximizer=mx, beliefs=nb, horizon=args.horizon, seed=args.seed)
            for N, K, fp in sizes for kind in ("cli", "api") for mx in MAXIMIZERS]
    runs = _interleaved(cfgs, args.repeats, lambda c: f"{c['kind']} {_spec(c['N'], c['K'], c['fp'])} {c['maximizer']}")
    rows = []
    for N, K, fp in sizes:
        row = {"N": N, "K": K, "false_positive": fp}
        for kind in ("cli", "api"):
            r = {c["maximizer"]: c for c in runs if (c["N"], c["K"], c["fp"], c["kind"]) == (N, K, fp, kind)}
            row[kind] = r
            E = r["exhaustive"]
            for mx in ("greedy", "lazy"):
                if "time_s" in r[mx] and "time_s" in E:
                    r[mx]["speedup"] = E["time_s"] / r[mx]["time_s"]
                    r[mx]["gap_percent"] = 100 * (E["value_b0"] - r[mx]["value_b0"]) / abs(E["value_b0"])
                    if kind == "api":
                        r[mx]["speedup_per_backup"] = E["time_per_backup_s"] / r[mx]["time_per_backup_s"]
                        # the speed-up's ceiling: this maximizer's matrix-product flops at the rate the
                        # exhaustive solve ran at (its backups are almost all products), plus its own
                        # belief expansion — nothing else of the solve left
                        if E.get("flops") and E.get("time_backups_s") and "flops" in r[mx]:
                            rate = E["flops"] / E["time_backups_s"]
                            r[mx]["product_floor_s"] = r[mx]["flops"] / rate
                            r[mx]["ceiling"] = E["time_s"] / (r[mx]["product_floor_s"]
                                                              + r[mx]["time_expansion_s"])
        rows.append(row)
    print(f"\nwhole solves, |B| = {nb}, h = {args.horizon}, Γρ = per-state:3, min of {args.repeats} "
          "interleaved runs, each in a fresh process, one BLAS thread")
    print("| ring | N | K | maximizer | `apverify solve` time_s | speedup | API solve s | speedup | "
          "of which expansion s | per backup ms | per-backup speedup | products at exhaustive's rate ms | "
          "ceiling | V(b0) | gap % |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        for mx in MAXIMIZERS:
            c, a = row["cli"][mx], row["api"][mx]
            sp = lambda d, k="speedup": f"{d[k]:.1f}×" if k in d else "—"    # noqa: E731
            print(f"| {'fp ' + format(row['false_positive'], 'g') if row['false_positive'] else 'default'} | "
                  f"{row['N']} | {row['K']} | {mx} | {c.get('time_s', float('nan')):.3f} | {sp(c)} | "
                  f"{a.get('time_s', float('nan')):.3f} | {sp(a)} | {a.get('time_expansion_s', float('nan')):.3f} | "
                  f"{1e3 * a.get('time_per_backup_s', float('nan')):.1f} | {sp(a, 'speedup_per_backup')} | "
                  f"{format(1e3 * a['product_floor_s'], '.1f') if 'product_floor_s' in a else '—'} | "
                  f"{sp(a, 'ceiling')} | {a.get('value_b0', float('nan')):.4f} | "
                  f"{format(a['gap_percent'], '.2f') if 'gap_percent' in a else '—'} |")
    return {"rows": rows}


def scaling(args) -> dict:
    """Greedy and lazy whole solves against N and h (default ring; memory per run)."""
    nb = int(str(args.beliefs).split(",")[0])
    fp = (args.false_positive or [0.0])[0]
    ns = [(int(n), 3) for n in args.ns.split(",") if n] + [(100, 5)]
    cfgs = [dict(kind="api", N=N, K=K, fp=fp, maximizer=mx, beliefs=nb, horizon=args.horizon, rate=True,
                 seed=args.seed) for N, K in ns for mx in ("greedy", "lazy")]
    big = [c for c in cfgs if c["N"] >= 640]
    small = [c for c in cfgs if c["N"] < 640]
    label = lambda c: f"N={c['N']} K={c['K']} h={c['horizon']} {c['maximizer']} prune={c.get('prune', True)}"  # noqa: E731
    runs = _interleaved(small, args.repeats, label) + _interleaved(big, 1, label)
    hs = [int(h) for h in args.horizons.split(",") if h]
    hcfgs = [dict(kind="api", N=11, K=3, fp=fp, maximizer=mx, beliefs=nb, horizon=h, prune=pr, seed=args.seed,
                  rewards="indicator") for h in hs for mx in ("greedy", "lazy") for pr in ("pointwise", "belief")]
    hruns = _interleaved(hcfgs, max(1, min(args.repeats, 2)), label)
    print(f"\ngreedy / lazy PBVI against N: ring (false_positive = {fp:g}), |B| = {nb}, h = {args.horizon}, "
          f"Γρ = per-state:3 (3N vectors); min of {args.repeats} runs for N < 640, one run above")
    print("| N | K | feasible sets | maximizer | solve s | expansion s | per backup s | peak RSS MB | "
          "GFLOP (products) | low-rank Gop | product GFLOP/s | numpy @ GFLOP/s | rate | V(b0) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        if "error" in r:
            print(f"| {r['N']} | {r['K']} | | {r['maximizer']} | {r['error']} |")
            continue
        g = r["flops"] / r["time_backups_s"] / 1e9
        print(f"| {r['N']} | {r['K']} | {r['n_candidates']:.3g} | {r['maximizer']} | {r['time_s']:.2f} | "
              f"{r['time_expansion_s']:.2f} | {r['time_per_backup_s']:.3f} | {r['peak_rss_mb']:.0f} | "
              f"{r['flops'] / 1e9:.3g} | {r['low_rank_ops'] / 1e9:.3g} | {g:.2f} | {r['matmul_gflops']:.1f} | "
              f"{g / r['matmul_gflops']:.0%} | {r['value_b0']:.4f} |")
    print(f"\nagainst h: ring N = 11, K = 3 (false_positive = {fp:g}), Γρ = the paper's α_i(s) = [s = i], "
          f"|B| = {nb}, γ = 0.99; |Γ| = vectors kept after the last backup (max over the backups)")
    print("| h | maximizer | prune | solve s | per backup ms | peak RSS MB | \\|Γ_h\\| (max) | V_h(b0) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in hruns:
        if "error" in r:
            print(f"| {r['horizon']} | {r['maximizer']} | {r['prune']} | {r['error']} |")
            continue
        print(f"| {r['horizon']} | {r['maximizer']} | {r['prune']} | {r['time_s']:.2f} | "
              f"{1e3 * r['time_per_backup_s']:.1f} | {r['peak_rss_mb']:.0f} | {r['vectors']} ({r['max_vectors']}) | "
              f"{r['value_b0']:.4f} |")
    return {"n": runs, "horizon": hruns}


GRID_SIZES = ((11, 3, 0.05), (20, 4, 0.0))


def grid(args) -> dict:
    """Whole solves through the command (``apverify solve … --json``, its ``time_s``) on the grid of
    issue 27: every (size, |B|, h), exhaustive / greedy / lazy interleaved, min of ``--repeats``;
    speed-up over exhaustive and the gap 100·(V_E(b0) − V_M(b0)) / |V_E(b0)|."""
    nbs = [int(x) for x in (args.beliefs if "," in str(args.beliefs) else "200,1000").split(",")]
    hs = [int(x) for x in (args.horizons if args.horizons != "10,100,500" else "4,10").split(",")]
    cfgs = [dict(kind="cli", N=N, K=K, fp=fp, maximizer=mx, beliefs=nb, horizon=h, seed=args.seed,
                 cli_flags={"max_work": "1e14"})
            for N, K, fp in GRID_SIZES for nb in nbs for h in hs for mx in MAXIMIZERS]
    # the cheap runs first (the exhaustive solves at |B| = 1000 take minutes), every run logged
    cfgs.sort(key=lambda c: (c["maximizer"] == "exhaustive" and c["beliefs"] * c["horizon"] * c["K"] ** 3 > 1e5,
                             c["beliefs"] * c["horizon"]))
    runs = _interleaved(cfgs, args.repeats,
                        lambda c: f"{_spec(c['N'], c['K'], c['fp'])} |B|={c['beliefs']} h={c['horizon']} {c['maximizer']}",
                        log=str(Path(args.out).with_suffix(".jsonl")))
    rows = []
    for N, K, fp in GRID_SIZES:
        for nb in nbs:
            for h in hs:
                r = {c["maximizer"]: c for c in runs
                     if (c["N"], c["K"], c["fp"], c["beliefs"], c["horizon"]) == (N, K, fp, nb, h)}
                E = r["exhaustive"]
                row = {"N": N, "K": K, "false_positive": fp, "beliefs": nb, "horizon": h, "runs": r}
                for mx in ("greedy", "lazy"):
                    if "time_s" in r[mx] and "time_s" in E:
                        r[mx]["speedup"] = E["time_s"] / r[mx]["time_s"]
                        r[mx]["gap_percent"] = 100 * (E["value_b0"] - r[mx]["value_b0"]) / abs(E["value_b0"])
                rows.append(row)
    print(f"\n`apverify solve SPEC --solver pbvi --maximizer M --beliefs B --horizon h --tangents per-state:3 --json`, "
          f"time_s, min of {args.repeats}, each a fresh process, one BLAS thread")
    print("| ring | \\|B\\| | h | exhaustive s | greedy s | speed-up | lazy s | speed-up | V_E(b0) | greedy gap % | lazy gap % | load |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        r = row["runs"]
        E, G, L = r["exhaustive"], r["greedy"], r["lazy"]
        f = lambda d, k, fmt: format(d[k], fmt) if k in d else "—"    # noqa: E731
        name = f"({row['N']}, {row['K']}" + (f", fp {row['false_positive']:g})" if row["false_positive"] else ")")
        print(f"| {name} | {row['beliefs']} | {row['horizon']} | {f(E, 'time_s', '.3f')} | {f(G, 'time_s', '.3f')} | "
              f"{f(G, 'speedup', '.1f')}× | {f(L, 'time_s', '.3f')} | {f(L, 'speedup', '.1f')}× | "
              f"{f(E, 'value_b0', '.4f')} | {f(G, 'gap_percent', '.3f')} | {f(L, 'gap_percent', '.3f')} | "
              f"{max(d.get('load_avg', 0) for d in (E, G, L)):.1f} |")
    return {"rows": rows}


def _meta(args) -> dict:
    return machine(square_matmul_gflops=matmul_rate(1000, 1000, 1000, 3),
                   settings={k: v for k, v in vars(args).items() if k != "worker"})


def main_whole(args) -> dict:
    kind = "grid" if args.grid else "whole" if args.whole else "scaling"
    result = {"benchmark": f"greedy_pbvi_{kind}", "machine": _meta(args)}
    result.update({"grid": grid, "whole": whole, "scaling": scaling}[kind](args))
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    if ARGS.worker:
        print(json.dumps(worker(json.loads(ARGS.worker))))
    elif ARGS.whole or ARGS.scaling or ARGS.grid:
        if ARGS.out == _args([]).out:
            ARGS.out = str(Path(__file__).parent / "results" / ("greedy_pbvi_grid.json" if ARGS.grid else
                           "greedy_pbvi_whole.json" if ARGS.whole else "greedy_pbvi_scaling.json"))
        main_whole(ARGS)
    else:
        main(ARGS)
