"""Fingerprints of PBVI solves, to show that a speed change changed no result.

For each ring model and maximizer: an MD5 of the chosen actions of every epoch's policy, an MD5 of
the bytes of every epoch's α-vectors, and every digit (``repr``) of V_0 … V_h(b0). Two code trees
give the same fingerprints only if every action and every bit of every vector agree.

::

    python benchmarks/pbvi_fingerprint.py --out /tmp/base.json              # in the base tree
    python benchmarks/pbvi_fingerprint.py --compare /tmp/base.json          # in the changed tree

``--compare`` prints each differing row and exits 1 if any differs. ``--solves N`` runs each solve
N times and reports nothing but the first fingerprint (an instruction-count harness: run it under
``valgrind --tool=cachegrind --cache-sim=no`` with N = 0, 1, 3 and difference the counts).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import hashlib
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _common import write_json  # noqa: E402

#: (N, K, false_positive, maximizers): the issue-16 targets and their neighbours; exhaustive is
#: left out at (20, 4, fp 0.05), where it takes minutes.
DEFAULT_CASES = [(11, 3, 0.05, ("greedy", "lazy", "exhaustive")), (20, 4, 0.0, ("greedy", "lazy", "exhaustive")),
                 (11, 3, 0.0, ("greedy", "lazy", "exhaustive")), (20, 4, 0.05, ("greedy", "lazy"))]


def fingerprint(N: int, K: int, fp: float, maximizer: str, horizon: int, beliefs: int, seed: int,
                solves: int = 1) -> dict:
    import numpy as np

    from apverify.problems import ring_tracking
    from solvers.pbvi import PBVISolver

    model = ring_tracking(N, K, false_positive=fp)
    result = None
    for _ in range(solves):
        result = PBVISolver(horizon=horizon, maximizer=maximizer, beliefs=beliefs, tangents="per-state:3",
                            seed=seed).solve(model)
    if result is None:
        return {}
    actions = hashlib.md5(repr([p.actions for p in result.policies]).encode()).hexdigest()
    vectors = hashlib.md5(b"".join(np.ascontiguousarray(p.vectors).tobytes() for p in result.policies)).hexdigest()
    return {"actions_md5": actions, "vectors_md5": vectors, "value_b0": [repr(v) for v in result.stats["value_b0"]]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--horizon", type=int, default=4)
    p.add_argument("--beliefs", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--maximizers", default=None, help="comma-separated subset (default: every case's)")
    p.add_argument("--solves", type=int, default=1, help="solves per case (0: imports only)")
    p.add_argument("--out", default=None, help="write the fingerprints as JSON here")
    p.add_argument("--compare", default=None, help="a JSON written by --out: exit 1 on any difference")
    args = p.parse_args(argv)
    only = None if args.maximizers is None else set(args.maximizers.split(","))
    rows = {}
    for N, K, fp, maximizers in DEFAULT_CASES:
        for mx in maximizers:
            if only is not None and mx not in only:
                continue
            key = f"{N},{K},{fp},{mx}"
            rows[key] = fingerprint(N, K, fp, mx, args.horizon, args.beliefs, args.seed, args.solves)
            if rows[key]:
                print(f"{key:22s} actions {rows[key]['actions_md5'][:12]} vectors {rows[key]['vectors_md5'][:12]} "
                      f"V(b0) {rows[key]['value_b0'][-1]}", flush=True)
    if args.out:
        write_json(args.out, {"settings": {k: v for k, v in vars(args).items() if k not in ("out", "compare")},
                              "fingerprints": rows})
    if args.compare:
        ref = json.loads(Path(args.compare).read_text())["fingerprints"]
        bad = [k for k in rows if k in ref and rows[k] != ref[k]]
        missing = [k for k in rows if k not in ref]
        for k in bad:
            print(f"DIFFERS {k}: {ref[k]} -> {rows[k]}")
        print(f"{len(rows) - len(bad) - len(missing)} equal, {len(bad)} differ, {len(missing)} not in the reference")
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
