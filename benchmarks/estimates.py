"""The resource model's estimates against what the solvers measure (issue 27, deliverable 2).

For each point of a small grid of sizes and each solver — PBVI with the exhaustive, greedy and
lazy maximizers, the exhaustive belief tree — one fresh subprocess loads the model, asks
:mod:`apverify.resources` for its estimate (multiply-adds, bytes, and for the tree nodes), runs
the solve, and reports

* a machine-independent proxy of the work the solver did: PBVI's counted products (``flops``/2
  of the dense products, ``low_rank_ops`` of the rank-r evaluations, and the belief expansion's
  ``expansion_multiply_adds``); the tree's children (its ``nodes_per_level`` times Σ_𝔞|Z_𝔞|,
  the last level's scored) times S (each child is an S-vector), and those children as nodes;
* peak memory: the process's peak resident size (VmHWM; ``ru_maxrss`` of resource.getrusage
  where /proc is missing) minus the resident size just before the solve (after imports and the
  model), so that the interpreter and the model are not counted;
* wall time (machine-dependent; shown, never compared).

A ratio is estimate / measured; the test ``tests/apverify/test_estimates.py`` fails beyond 10x
either way. Below ``MEMORY_FLOOR`` both memory figures count as the floor (allocator pages and
import noise are of that order).

    python benchmarks/estimates.py [--grid small|full] [--out benchmarks/results/estimates.json]

Exact VI's vector counts do not follow from the sizes, so its estimate
(:func:`apverify.resources.exact_vi_estimate`) extrapolates the solve's own first horizons (the
pilot the command runs, at most ``EXACT_VI_PILOT_LPS`` LPs, which the solve then continues): its
work is region LPs × ``EXACT_VI_LP_COST`` · (S + 1)², measured as the solve's counted LPs times the
same factor (the ratio is that of the LP counts), its memory against the peak as for the others.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # benchmarks/_common, also when loaded by path
from _common import peak_rss_bytes  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
#: Bytes below which measured and estimated memory both count as this (allocator and import noise).
MEMORY_FLOOR = 8 << 20

#: (solver, model, maximizer, |B|, horizon, tangents). Small enough for a few minutes in all.
SMALL = [
    ("pbvi", "ring:cells=10,k=2", "exhaustive", 50, 3, "per-state:3"),
    ("pbvi", "ring:cells=20,k=3", "exhaustive", 100, 3, "per-state:3"),
    ("pbvi", "ring:cells=20,k=4", "greedy", 100, 4, "per-state:3"),
    ("pbvi", "ring:cells=20,k=4", "lazy", 100, 4, "per-state:3"),
    ("pbvi", "ring:cells=160,k=3", "greedy", 100, 3, "per-state:3"),
    ("pbvi", "ring:cells=160,k=3", "lazy", 100, 3, "per-state:3"),
    ("tree", "ring:cells=6,k=2", "exhaustive", 0, 3, None),
    ("tree", "ring:cells=8,k=2", "exhaustive", 0, 4, None),
    ("tree", "tests/data/peer-models/tiger.95.POMDP", "exhaustive", 0, 6, None),
    # exact VI: the pilot (the solve's first horizons, <= EXACT_VI_PILOT_LPS LPs) stops at H9 and H8;
    # the rest is predicted
    ("exact-vi", "tests/data/peer-models/4x3.95.POMDP", None, 0, 10, None),
    ("exact-vi", "tests/data/peer-models/shuttle.95.POMDP", None, 0, 10, None),
]
FULL = SMALL + [
    ("pbvi", "ring:cells=20,k=4", "exhaustive", 200, 4, "per-state:3"),
    ("pbvi", "ring:cells=40,k=3", "exhaustive", 100, 4, "per-state:3"),
    ("pbvi", "ring:cells=640,k=3", "greedy", 200, 4, "per-state:3"),
    ("pbvi", "ring:cells=640,k=3", "lazy", 200, 4, "per-state:3"),
    ("pbvi", "ring:cells=1280,k=3", "greedy", 200, 4, "per-state:3"),
    ("pbvi", "ring:cells=1280,k=3", "lazy", 200, 4, "per-state:3"),
    ("tree", "ring:cells=10,k=3", "exhaustive", 0, 3, None),
    ("exact-vi", "tests/data/peer-models/tiger.95.POMDP", None, 0, 10, None),
    ("exact-vi", "tests/data/peer-models/4x3.95.POMDP", None, 0, 11, None),
    ("exact-vi", "tests/data/peer-models/shuttle.95.POMDP", None, 0, 14, None),
    ("exact-vi", "tests/data/peer-models/shuttle.95.POMDP", None, 0, 30, None),
    ("exact-vi", "tests/data/peer-models/aloha-10max.POMDP", None, 0, 4, None),
]
GRIDS = {"small": SMALL, "full": FULL}


def _rss_now() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def measure_one(solver: str, spec: str, maximizer, n_beliefs: int, horizon: int, tangents) -> dict:
    """Estimate and measure one configuration in this process (run it in a fresh one)."""
    import warnings

    import numpy as np

    from apverify import resources
    from apverify.commands import load_cli_model
    from apverify.commands.solve import with_tangents

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_cli_model(str(ROOT / spec) if spec.startswith("tests/") else spec,
                               enumerates=maximizer not in ("greedy", "lazy"))
    row = {"solver": solver, "model": spec, "maximizer": maximizer, "beliefs": n_beliefs, "horizon": horizon,
           "tangents": tangents}
    if solver == "pbvi":
        from solvers.pbvi import PBVISolver

        est = resources.pbvi_estimate(model, horizon, n_beliefs, maximizer,
                                      reward_vectors=resources.tangent_count(tangents, model.n_states))
        base = _rss_now()
        t0 = time.perf_counter()
        res = PBVISolver(horizon=horizon, maximizer=maximizer, beliefs=n_beliefs, tangents=tangents).solve(model)
        row["time_s"] = time.perf_counter() - t0
        st = res.stats
        work = st["expansion_multiply_adds"] + sum(b.get("flops", 0.0) / 2 + b.get("low_rank_ops", 0.0)
                                                   for b in st["backups"])
        row.update(measured_work=float(work), vectors=[len(p) for p in res.policies])
    elif solver == "tree":
        from solvers.tree import TreeSolver

        est = resources.tree_estimate(model, horizon)
        base = _rss_now()
        t0 = time.perf_counter()
        res = TreeSolver(horizon, q_tables=False).solve(model)
        row["time_s"] = time.perf_counter() - t0
        levels = res.stats["nodes_per_level"]
        _, cols = resources._actions_and_columns(model)
        children = sum(levels) * cols          # every level's children: built, or scored (the last)
        row.update(measured_work=float(children * model.n_states), measured_nodes=int(children + levels[0]),
                   nodes_per_level=levels)
    else:
        from solvers.exact_vi import ExactVISolver

        base = _rss_now()
        t0 = time.perf_counter()
        solver = ExactVISolver(horizon, terminal="zero")
        # the estimate as the command makes it: its pilot is the solve's first horizons, which the
        # solve continues (no limit here: the row measures the estimate, it does not apply it)
        est = resources.exact_vi_request(model, horizon, solver.start(model)(),
                                         limits=resources.Limits(max_memory=1 << 60, max_work=1e30))
        row["pilot_horizon"] = est.pop("pilot_horizon")
        est.pop("vectors")
        est_lps = est.pop("lps")
        res = solver.solve(model)
        row["time_s"] = time.perf_counter() - t0
        lps = int(sum(res.stats["lps"]))
        row.update(lps=lps, estimated_lps=est_lps, vectors=res.stats["vectors"],
                   measured_work=float(lps * resources.EXACT_VI_LP_COST * (model.n_states + 1) ** 2))
    row["measured_memory"] = max(0, peak_rss_bytes() - base)
    row.update({f"estimated_{k}": float(v) for k, v in est.items()})
    _ = np
    return row


def ratios(row: dict) -> dict:
    """estimate / measured for work, memory (both floored at MEMORY_FLOOR) and nodes, where both exist."""
    out = {}
    if "estimated_work" in row and row.get("measured_work"):
        out["work"] = row["estimated_work"] / row["measured_work"]
    if "estimated_memory" in row:
        out["memory"] = max(row["estimated_memory"], MEMORY_FLOOR) / max(row["measured_memory"], MEMORY_FLOOR)
    if "estimated_nodes" in row and row.get("measured_nodes"):
        out["nodes"] = row["estimated_nodes"] / row["measured_nodes"]
    return out


def run_grid(grid, python: str = sys.executable) -> list[dict]:
    rows = []
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    for cfg in grid:
        out = subprocess.run([python, __file__, "--one", json.dumps(cfg)], capture_output=True, text=True,
                             cwd=ROOT, env=env)
        if out.returncode != 0:
            raise RuntimeError(f"{cfg}: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
        row = json.loads(out.stdout.strip().splitlines()[-1])
        row["ratio"] = ratios(row)
        rows.append(row)
    return rows


def table(rows) -> str:
    head = (f"{'solver':8} {'model':34} {'max':10} {'|B|':>4} {'h':>2} {'est work':>9} {'meas work':>9} {'ratio':>6} "
            f"{'est MB':>8} {'peak MB':>8} {'ratio':>6} {'time s':>7}")
    lines = [head]
    for r in rows:
        rt = r["ratio"]
        name = r["model"].replace("tests/data/peer-models/", "")
        lines.append(f"{r['solver']:8} {name:34} {str(r['maximizer'] or '-'):10} {r['beliefs']:>4} {r['horizon']:>2} "
                     f"{r.get('estimated_work', float('nan')):9.3g} {r.get('measured_work', float('nan')):9.3g} "
                     f"{rt.get('work', float('nan')):6.2f} {r.get('estimated_memory', float('nan')) / 2**20:8.1f} "
                     f"{r['measured_memory'] / 2**20:8.1f} {rt.get('memory', float('nan')):6.2f} {r['time_s']:7.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--grid", choices=sorted(GRIDS), default="full")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "estimates.json"))
    p.add_argument("--one", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.one:
        print(json.dumps(measure_one(*json.loads(a.one))))
        return 0
    rows = run_grid(GRIDS[a.grid])
    print(table(rows))
    load = os.getloadavg()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"grid": a.grid, "loadavg": load, "rows": rows}, indent=1) + "\n")
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; written to {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
