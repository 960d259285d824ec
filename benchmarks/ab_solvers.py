"""A/B timing of whole solves (tree, exact VI, PBVI): this checkout against a git revision.

The revision is extracted (``git archive``) to a temporary directory; for each case a child process
per code tree imports *its* ``apverify`` and ``solvers``, solves once (warm-up: imports, caches),
then ``--repeats`` more times, and reports the minimum CPU time (``time.process_time``) of
``solver.solve(model)`` and a fingerprint of the result (V_t(b0) of every horizon, the vectors'
bytes). Rounds interleave the two trees (ABBA), so a shared machine's drift hits both alike; the
table gives the minimum over rounds. One BLAS thread.

    python benchmarks/ab_solvers.py --base 45d83f1
    python benchmarks/ab_solvers.py --base HEAD~1 --cases exact-vi:tiger.95.POMDP:10 --rounds 3

Cases (``--cases``, comma-separated): ``tree:SPEC:h`` and ``tree-greedy:SPEC:h`` (the exhaustive
tree, V*/V^G), ``exact-vi:FILE:h`` (a peer model of ``tests/data/peer-models``),
``pbvi:SPEC:h:maximizer`` (|B| = 200, Γρ = per-state:3, seed 0), ``pbvi-flat:FILE:h`` (|B| = 100).
A SPEC's colon and commas are written as ``;`` (``ring;cells=5;k=2``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CASES = ("tree:ring;cells=5;k=2:3,tree-greedy:ring;cells=7;k=3:2,tree:tiger.95.POMDP:6,"
                 "exact-vi:tiger.95.POMDP:10,exact-vi:4x3.95.POMDP:6,exact-vi:shuttle.95.POMDP:6,"
                 "pbvi:ring;cells=11;k=3;false_positive=0.05:4:lazy,pbvi:ring;cells=11;k=3;false_positive=0.05:4:exhaustive,"
                 "pbvi-flat:tiger.95.POMDP:10")

CHILD = r"""
import hashlib, json, sys, time
import numpy as np
from apverify.io import load_model
kind, src, h, extra, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
peer = "tests/data/peer-models/"
model = load_model(peer + src if src.endswith(("POMDP", "pomdp")) else src.replace(";", ":", 1).replace(";", ","))
if kind in ("tree", "tree-greedy"):
    from solvers.tree import TreeSolver
    solver = TreeSolver(h, maximizer="greedy" if kind == "tree-greedy" else "exhaustive", q_tables=False)
elif kind == "exact-vi":
    from solvers.exact_vi import ExactVISolver
    solver = ExactVISolver(h)
elif kind == "pbvi":
    from solvers.pbvi import PBVISolver
    solver = PBVISolver(h, maximizer=extra, n_beliefs=200, tangents="per-state:3", seed=0)
else:
    from solvers.pbvi import PBVISolver
    solver = PBVISolver(h, n_beliefs=100, seed=0)
best = None
for i in range(repeats + 1):
    t0 = time.process_time()
    res = solver.solve(model)
    dt = time.process_time() - t0
    if i:
        best = dt if best is None else min(best, dt)
fp = hashlib.sha256()
if res.policies:
    for p in res.policies:
        fp.update(np.ascontiguousarray(p.vectors, float).tobytes()); fp.update(repr(p.actions).encode())
    v0 = [float(p.value(np.asarray(model.initial_belief, float))) for p in res.policies]
else:
    tab = res.tables.get("V*") or res.tables.get("VG")
    v0 = [float(v[0]) for v in tab.values]
    fp.update(repr(v0).encode())
print(json.dumps({"s": best, "v0": v0, "fingerprint": fp.hexdigest()[:16]}))
"""


def _args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--base", required=True, help="git revision that is the 'before'")
    p.add_argument("--cases", default=DEFAULT_CASES)
    p.add_argument("--repeats", type=int, default=3, help="timed solves per child (after one warm-up)")
    p.add_argument("--rounds", type=int, default=2, help="ABBA rounds")
    p.add_argument("--out", default=None, help="JSON file")
    return p.parse_args(argv)


def _run(tree: Path, case: str, repeats: int) -> dict:
    kind, src, h, *rest = case.split(":")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
               PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", CHILD, kind, src, h, rest[0] if rest else "", str(repeats)],
                         cwd=tree, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    args = _args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        base.mkdir()
        archive = subprocess.run(["git", "archive", args.base], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        (base / "tests" / "data").exists() or subprocess.run(["cp", "-r", str(ROOT / "tests"), str(base)], check=True)
        rows = []
        for case in args.cases.split(","):
            runs = {"before": [], "after": []}
            for r in range(args.rounds):
                order = [("before", base), ("after", ROOT)]
                for name, tree in (order if r % 2 == 0 else order[::-1]):
                    runs[name].append(_run(tree, case, args.repeats))
            b, a = (min(x["s"] for x in runs[k]) for k in ("before", "after"))
            same = runs["before"][0]["fingerprint"] == runs["after"][0]["fingerprint"]
            rows.append({"case": case, "before_s": b, "after_s": a, "ratio": a / b if b else None,
                         "identical": same, "v0_after": runs["after"][0]["v0"][-1]})
            print(f"{case:60s} before {b:8.4f} s  after {a:8.4f} s  after/before {a / b:5.2f}  "
                  f"results identical: {same}", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps({"base": args.base, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
