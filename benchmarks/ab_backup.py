"""A/B timing of the point-based backup: this checkout's solvers against those of a git revision.

``solvers/backup.py`` and ``solvers/greedy_backup.py`` of ``--base`` are loaded next to the
working tree's, and both back up the same beliefs and the same Γ_0..Γ_{h−1} (built by this
checkout's greedy PBVI), interleaved, each the minimum of ``--repeats`` runs — so that a shared
machine's drift hits both alike. Prints ms per backup (mean over the Γs) and compares the
results: the chosen sets, the values q = b·α_b at B, and how many vectors α_b differ (a tie
between two α of equal value at a posterior can go either way after a change of rounding; q
stays); writes JSON.

    python benchmarks/ab_backup.py --base 915a0d2 11:3:0.05:lazy 20:4:0:lazy
    python benchmarks/ab_backup.py --base HEAD~1 --beliefs 500 11:3:0.05:greedy

A case is ``N:K:false_positive:maximizer`` on the ring tracking problem with the tangent Γρ of
``greedy_pbvi.py``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("cases", nargs="+", help="N:K:false_positive:maximizer, e.g. 11:3:0.05:lazy")
    p.add_argument("--base", required=True, help="git revision whose solvers are the 'before'")
    p.add_argument("--beliefs", type=int, default=200)
    p.add_argument("--horizon", type=int, default=4, help="Γ_0..Γ_{h−1} (default 4)")
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="OpenBLAS threads (default 1)")
    p.add_argument("--out", default=None, help="JSON file (default: none)")
    return p.parse_args(argv)


def load_base(rev: str, where: Path):
    """``backup`` of revision ``rev`` as a module, with its ``greedy_backup`` and (where the
    revision has it) ``backup_model`` beside it, renamed so as not to clash with this checkout's."""
    names = {"backup": "base_backup", "greedy_backup": "base_greedy_backup",
             "backup_model": "base_backup_model"}
    for name, alias in names.items():
        shown = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:solvers/{name}.py"],
                               capture_output=True, text=True)
        if shown.returncode:
            if name == "backup_model":          # older revisions: BackupModel lived in backup.py
                continue
            raise SystemExit(f"ab_backup: {rev}:solvers/{name}.py: {shown.stderr.strip()}")
        src = shown.stdout
        for other, other_alias in names.items():
            src = src.replace(f"from solvers.{other} import", f"from {other_alias} import")
        (where / f"{alias}.py").write_text(src)
    sys.path.insert(0, str(where))
    spec = importlib.util.spec_from_file_location("base_backup", where / "base_backup.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["base_backup"] = mod
    spec.loader.exec_module(mod)
    return mod


def main(args) -> list[dict]:
    import numpy as np

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from greedy_pbvi import tangents

    from apverify.problems import ring_tracking
    import solvers.backup as new
    from solvers.belief_sets import reachable_beliefs
    from solvers.pbvi import prune_vectors

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old = load_base(args.base, Path(tmp))
        for case in args.cases:
            N, K, fp, mx = case.split(":")
            N, K, fp = int(N), int(K), float(fp)
            model = ring_tracking(N, K, false_positive=fp)
            G = tangents(N)
            bn, bo = new.BackupModel(model, G), old.BackupModel(model, G)
            B = reachable_beliefs(model, args.beliefs, 3, seed=args.seed)
            gammas = [G]
            for _ in range(args.horizon - 1):
                r = new.pbvi_backup(bn, B, gammas[-1], maximizer="greedy")
                gammas.append(r.vectors[prune_vectors(r.vectors)])
            t_old, t_new, sets, dq, dvec = [], [], True, 0.0, 0
            for g in gammas:
                best_o = best_n = np.inf
                for _ in range(args.repeats):
                    t = time.perf_counter()
                    ro = old.pbvi_backup(bo, B, g, maximizer=mx)
                    best_o = min(best_o, time.perf_counter() - t)
                    t = time.perf_counter()
                    rn = new.pbvi_backup(bn, B, g, maximizer=mx)
                    best_n = min(best_n, time.perf_counter() - t)
                sets &= ro.actions == rn.actions
                dq = max(dq, float(np.abs(ro.q - rn.q).max()))
                dvec += int(np.any(ro.vectors != rn.vectors, axis=1).sum())
                t_old.append(best_o)
                t_new.append(best_n)
            row = {"case": case, "base": args.base, "base_ms": 1e3 * float(np.mean(t_old)),
                   "this_ms": 1e3 * float(np.mean(t_new)), "same_sets": sets, "max_q_difference": dq,
                   "vectors_differing": dvec, "vectors": len(B) * len(gammas)}
            rows.append(row)
            print(f"{case:18s} {args.base} {row['base_ms']:8.2f} ms   this {row['this_ms']:8.2f} ms   "
                  f"{row['base_ms'] / row['this_ms']:5.2f}×   sets {'same' if sets else 'DIFFERENT'}, "
                  f"max |Δq| {dq:.1e}, vectors differing {dvec}/{row['vectors']}", flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps({"settings": vars(args), "rows": rows}, indent=1))
    return rows


if __name__ == "__main__":
    ARGS = _args()
    if ARGS.threads > 0:
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = str(ARGS.threads)
    main(ARGS)
