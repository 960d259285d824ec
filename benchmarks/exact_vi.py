"""Benchmark exact value iteration (incremental pruning) on the peer models.

For each model file, run ``ExactVISolver.iterate`` from t = 1 up to ``--horizon`` (V_0 = 0, the
pomdp-solve convention) and stop before a horizon whose predicted time (the last backup's time
times its growth over the one before) would push the model's total past ``--budget`` seconds. Per horizon it records the wall time of the backup, the number of
α-vectors of Γ_t, the number of witness LPs, V_t(b0), and — with ``--tree`` — the exhaustive
tree's V_t(b0) and the difference (skipped when the tree exceeds ``--max-nodes``).

Prints one line per (model, horizon) and writes JSON (default ``benchmarks/results/exact_vi.json``)::

    python benchmarks/exact_vi.py --horizon 10 --budget 60 --tree
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # benchmarks/_common, also when loaded by path
from _common import write_json  # noqa: E402

from apverify.io import load_model  # noqa: E402
import solvers.exact_vi as exact_vi  # noqa: E402
from solvers.exact_vi import ExactVISolver  # noqa: E402
from solvers.prune import DEFAULT_EPSILON  # noqa: E402
from solvers.tree import TreeTooLarge, optimal_value  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def run_model(path: Path, horizon: int, budget: float, tree: bool, max_nodes: int,
              epsilon: float = DEFAULT_EPSILON) -> dict:
    model = load_model(path)
    b0 = model.initial_belief
    rows = []
    total, prev = 0.0, None
    stopped = None
    tree_ok = tree
    for t, pol, st in ExactVISolver(horizon, terminal="zero", epsilon=epsilon).iterate(model):
        if t == 0:
            continue
        total += st["time_s"]
        row = {"t": t, "time_s": round(st["time_s"], 4), "vectors": len(pol), "lps": st["lps"],
               "lp_fallbacks": st.get("lp_fallbacks", 0), "lp_failures": st.get("lp_failures", 0),
               "value": pol.value(b0)}
        if tree_ok:
            t0 = time.perf_counter()
            try:
                v = float(optimal_value(model, b0, t, terminal="zero", max_nodes=max_nodes))
                row.update(tree_value=v, tree_time_s=round(time.perf_counter() - t0, 4),
                           abs_diff=abs(v - row["value"]))
            except TreeTooLarge:
                tree_ok = False
                row["tree_value"] = None
        rows.append(row)
        line = (f"{path.name:34s} t={t:2d} {row['time_s']:9.3f}s {row['vectors']:6d} vectors "
                f"{row['lps']:6d} LPs  V={row['value']:.10g}")
        if row.get("abs_diff") is not None:
            line += f"  |tree-VI|={row['abs_diff']:.1e}"
        print(line, flush=True)
        if t < horizon:
            growth = max(1.0, st["time_s"] / prev) if prev else 1.0
            predicted = st["time_s"] * growth
            if total + predicted > budget:
                stopped = (f"stopped before t={t + 1}: predicted {predicted:.0f} s "
                           f"(last backup {st['time_s']:.2f} s, growth x{growth:.1f}) exceeds the budget")
                print(f"{path.name:34s} {stopped}", flush=True)
                break
        prev = max(st["time_s"], 1e-3)
    return {"model": path.name, "states": model.n_states, "actions": model.n_actions,
            "observations": model.n_observations, "discount": float(model.discount),
            "horizons": rows, "total_time_s": round(total, 3),
            "complete": bool(rows) and rows[-1]["t"] == horizon, "stopped": stopped}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", default=str(ROOT / "tests" / "data" / "peer-models"))
    p.add_argument("--horizon", type=int, default=10)
    p.add_argument("--budget", type=float, default=60.0, help="seconds per model (checked between horizons)")
    p.add_argument("--tree", action="store_true", help="compare with the exhaustive tree")
    p.add_argument("--max-nodes", type=int, default=1_000_000)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "exact_vi.json"))
    p.add_argument("--only", nargs="*", help="model file names to run")
    p.add_argument("--epsilon", type=float, default=DEFAULT_EPSILON)
    p.add_argument("--cross-sums", choices=["restricted", "lark"], default=exact_vi.CROSS_SUM_PRUNING,
                   help="how the cross-sums are pruned (A/B)")
    p.add_argument("--rr-min-pairs", type=int, default=exact_vi.RR_MIN_PAIRS)
    args = p.parse_args(argv)
    exact_vi.CROSS_SUM_PRUNING, exact_vi.RR_MIN_PAIRS = args.cross_sums, args.rr_min_pairs
    files = sorted(f for f in Path(args.models).iterdir() if f.suffix.lower() == ".pomdp")
    if args.only:
        files = [f for f in files if f.name in args.only]
    results = [run_model(f, args.horizon, args.budget, args.tree, args.max_nodes, args.epsilon) for f in files]
    write_json(args.out, {"benchmark": "exact_vi", "horizon": args.horizon, "budget_s": args.budget,
                          "terminal": "zero", "epsilon": args.epsilon, "cross_sums": args.cross_sums,
                          "rr_min_pairs": args.rr_min_pairs, "models": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
