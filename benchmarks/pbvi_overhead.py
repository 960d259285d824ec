"""What a whole PBVI solve costs outside its backups, before and after a change (issue 16).

For each ring case and maximizer, in two code trees (``--base``, a git revision extracted to a
temporary directory, and this checkout), interleaved round by round:

* **warm**: a child process solves once, then ``--warm`` more times; of those warm solves the
  minimum of ``time_s`` (the wall time of ``solver.solve(model)``) and, separately, of its parts:
  ``expansion`` (``stats["time_expansion_s"]``: the BackupModel set-up, the resource check and the
  belief set), ``backups`` (Σ ``time_per_backup_s``: every ``pbvi_backup`` call, the maximizer
  and the back-projection) and ``rest`` (time_s minus both: terminal vectors, pruning, the
  policies and their values at B, the SolveResult);
* **fresh**: ``time_s`` of ``apverify solve ring:cells=N,k=K[,false_positive=fp] --solver pbvi
  --maximizer M --beliefs 200 --horizon 4 --tangents per-state:3 --json`` in a new process (the
  first solve of a process: lazily imported modules, first allocations and caches count).

Every figure is the minimum over ``--rounds`` rounds (and over the warm solves of a round), with
one BLAS thread; the table gives both trees and the lazy/greedy speed-up over exhaustive::

    python benchmarks/pbvi_overhead.py --base cdf0bae --out benchmarks/results/pbvi_overhead.json

The machine is shared (2 cores): read the minima, not single runs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import machine, write_json  # noqa: E402

CASES = [(11, 3, 0.05), (20, 4, 0.0)]
MAXIMIZERS = ("lazy", "greedy", "exhaustive")

_CHILD = r"""
import json, sys, time
from apverify.problems import ring_tracking
from solvers.pbvi import PBVISolver
N, K, fp, mx, warm = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), sys.argv[4], int(sys.argv[5])
model = ring_tracking(N, K, false_positive=fp)
solver = PBVISolver(horizon=4, maximizer=mx, beliefs=200, tangents="per-state:3", seed=0)
rows = []
for i in range(warm + 1):
    r = solver.solve(model)
    st = r.stats
    rows.append({"time_s": st["time_s"], "expansion": st["time_expansion_s"],
                 "backups": sum(st["time_per_backup_s"]), "value": st["value_b0"][-1]})
print(json.dumps(rows))
"""


def _env(tree: Path) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def warm_run(tree: Path, N, K, fp, mx, warm: int) -> list[dict]:
    out = subprocess.run([sys.executable, "-c", _CHILD, str(N), str(K), str(fp), mx, str(warm)],
                         env=_env(tree), cwd=tempfile.gettempdir(), capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def fresh_run(tree: Path, N, K, fp, mx) -> dict:
    spec = f"ring:cells={N},k={K}" + (f",false_positive={fp}" if fp else "")
    cmd = [sys.executable, "-c", "import sys; from apverify.cli import main; sys.exit(main())", "solve", spec,
           "--solver", "pbvi", "--maximizer", mx, "--beliefs", "200", "--horizon", "4",
           "--tangents", "per-state:3", "--json"]
    out = subprocess.run(cmd, env=_env(tree), cwd=tempfile.gettempdir(), capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def extract(rev: str, where: Path) -> Path:
    """The tree of git revision ``rev`` (its packages, no .git) under ``where``."""
    arch = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=arch, check=True)
    return where


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", required=True, help="git revision of the 'before' tree (e.g. the branch point)")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--warm", type=int, default=10, help="warm solves per child (exhaustive at (20, 4): 2)")
    p.add_argument("--maximizers", default=",".join(MAXIMIZERS))
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    mxs = args.maximizers.split(",")
    with tempfile.TemporaryDirectory(prefix="pbvi_overhead_") as tmp:
        trees = {"before": extract(args.base, Path(tmp)), "after": ROOT}
        best: dict = {}
        values: dict = {}
        t0 = time.time()
        for rnd in range(args.rounds):
            for N, K, fp in CASES:
                for mx in mxs:
                    warm = 2 if (mx == "exhaustive" and N >= 20) else args.warm
                    order = ("before", "after") if rnd % 2 == 0 else ("after", "before")
                    for name in order:
                        key = (N, K, fp, mx, name)
                        rows = warm_run(trees[name], N, K, fp, mx, warm)
                        fresh = fresh_run(trees[name], N, K, fp, mx)
                        values.setdefault(key, set()).update(repr(r["value"]) for r in rows)
                        values[key].add(repr(fresh["value"]))
                        w = rows[1:]
                        cur = {"warm": min(r["time_s"] for r in w),
                               "expansion": min(r["expansion"] for r in w),
                               "backups": min(r["backups"] for r in w),
                               "rest": min(r["time_s"] - r["expansion"] - r["backups"] for r in w),
                               "first_in_process": rows[0]["time_s"], "fresh_cli": fresh["time_s"]}
                        b = best.setdefault(key, cur)
                        for k, v in cur.items():
                            b[k] = min(b[k], v)
            print(f"round {rnd + 1}/{args.rounds} done ({time.time() - t0:.0f} s)", file=sys.stderr)
    cols = ("warm", "expansion", "backups", "rest", "first_in_process", "fresh_cli")
    print(f"{'case':14s} {'maximizer':10s} {'tree':6s} " + " ".join(f"{c:>16s}" for c in cols) + "   (ms)")
    rows_out = []
    for N, K, fp in CASES:
        for mx in mxs:
            for name in ("before", "after"):
                b = best[(N, K, fp, mx, name)]
                print(f"{f'({N},{K},{fp})':14s} {mx:10s} {name:6s} " + " ".join(f"{b[c] * 1e3:16.2f}" for c in cols))
                rows_out.append({"N": N, "K": K, "false_positive": fp, "maximizer": mx, "tree": name,
                                 **{c: b[c] for c in cols},
                                 "value_b0": sorted(values[(N, K, fp, mx, name)])})
    if "exhaustive" in mxs:
        print("\nspeed-up over exhaustive (fresh_cli time_s; warm time_s):")
        for N, K, fp in CASES:
            for mx in mxs:
                if mx == "exhaustive":
                    continue
                for name in ("before", "after"):
                    e, g = best[(N, K, fp, "exhaustive", name)], best[(N, K, fp, mx, name)]
                    print(f"  ({N},{K},{fp}) {mx:6s} {name:6s} {e['fresh_cli'] / g['fresh_cli']:7.1f}x  "
                          f"{e['warm'] / g['warm']:7.1f}x")
    same = all(values[(N, K, fp, mx, "before")] == values[(N, K, fp, mx, "after")] for N, K, fp in CASES for mx in mxs)
    print(f"\nV_h(b0) identical before/after in every solve: {same}")
    if args.out:
        write_json(args.out, {"settings": {"base": args.base, "rounds": args.rounds, "warm": args.warm,
                                           "beliefs": 200, "horizon": 4, "tangents": "per-state:3", "seed": 0},
                              "rows": rows_out, "values_identical": same,
                              "machine": machine(blas_threads="1 (OPENBLAS/OMP/MKL_NUM_THREADS in the children)")})
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
