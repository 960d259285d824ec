"""A/B of the cross-sum's certificate reuse on the large cross-sums of one exact-VI solve (issue 27).

Runs ``ExactVISolver(H, epsilon=…)`` on a model once, keeps the inputs of every cross-sum with more
than ``--min-pairs`` pairs, then prunes each again with every mode of ``cross_sum.RR_REUSE``
(interleaved, CPU time), and checks that the kept pairs are the same. Prints one line per cross-sum
and writes JSON::

    python benchmarks/exact_vi_reuse.py /work/shared/peer-models/aloha-10max.POMDP --horizon 4 \\
        --epsilon 1e-6 --out benchmarks/results/exact_vi_reuse_session10b.json
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # benchmarks/_common, also when loaded by path
from _common import machine, write_json  # noqa: E402

import numpy as np  # noqa: E402

import solvers.exact_vi as exact_vi  # noqa: E402
from apverify.io import load_model  # noqa: E402
from solvers.prune import cross_sum as rr  # noqa: E402


def capture(path, horizon, epsilon, min_pairs):
    """(the solve's CPU seconds, its value at b0 and vector count, the large cross-sums' inputs)."""
    model = load_model(path)
    orig, got = exact_vi.prune_cross_sum, []

    def record(A, B, eps, stats=None, witnesses=None, points=None):
        if len(A) * len(B) > min_pairs:
            got.append((np.array(A), np.array(B), eps, None if points is None else np.array(points)))
        return orig(A, B, eps, stats=stats, witnesses=witnesses, points=points)

    exact_vi.prune_cross_sum = record
    try:
        t0 = time.process_time()
        for t, pol, _ in exact_vi.ExactVISolver(horizon, terminal="zero", epsilon=epsilon).iterate(model):
            if t == horizon:
                value, vectors = float(pol.value(model.initial_belief)), len(pol)
        cpu = time.process_time() - t0
    finally:
        exact_vi.prune_cross_sum = orig
    return cpu, value, vectors, got


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--horizon", type=int, default=4)
    ap.add_argument("--epsilon", type=float, default=1e-6)
    ap.add_argument("--min-pairs", type=int, default=100_000)
    ap.add_argument("--modes", default="each,batch")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    modes = args.modes.split(",")
    cpu, value, vectors, sums = capture(args.model, args.horizon, args.epsilon, args.min_pairs)
    print(f"solve: {cpu:.2f} s CPU, V(b0) = {value!r}, {vectors} vectors; {len(sums)} cross-sums "
          f"over {args.min_pairs} pairs; load {os.getloadavg()[0]:.2f}")
    rows = []
    old = rr.RR_REUSE
    try:
        for i, (A, B, eps, pts) in enumerate(sums):
            row = {"A": len(A), "B": len(B)}
            kept = {}
            for mode in modes:
                rr.RR_REUSE = mode
                st: dict = {}
                t0 = time.process_time()
                kept[mode] = rr.prune_cross_sum(A, B, eps, stats=st, points=pts)
                row[mode] = {"cpu_s": round(time.process_time() - t0, 3), "lps": st.get("lps", 0),
                             "skips": st.get("certificate_skips", 0)}
            row["kept"] = len(kept[modes[0]])
            row["same"] = all(np.array_equal(kept[modes[0]], kept[m]) for m in modes)
            row["load"] = round(os.getloadavg()[0], 2)
            rows.append(row)
            print(f"{i}: {row['A']} x {row['B']} -> {row['kept']} kept, "
                  + ", ".join(f"{m} {row[m]['cpu_s']:.2f} s ({row[m]['lps']} LPs, {row[m]['skips']} skips)"
                              for m in modes)
                  + (", same pairs" if row["same"] else ", DIFFERENT pairs") + f", load {row['load']}")
    finally:
        rr.RR_REUSE = old
    for m in modes:
        print(f"total {m}: {sum(r[m]['cpu_s'] for r in rows):.2f} s CPU")
    if args.out:
        write_json(args.out, {"machine": machine(), "model": args.model, "horizon": args.horizon,
                              "epsilon": args.epsilon, "solve_cpu_s": cpu, "value": value,
                              "vectors": vectors, "rows": rows})
    return 0 if all(r["same"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
