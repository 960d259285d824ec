"""Certified value bounds and the bounded claim checks at the sizes people deploy (issue 28).

Each row runs ``apverify check CLAIM ring:cells=N,k=K[,stay=1.0] --horizon h -o method=bounds`` in a
fresh process (``--json``), and reports the whole-process time, the peak RSS (VmHWM of the
child, reported by the child itself), the verdict, the fraction of cases decided, the median and largest interval width, and for
thm4 the certified lower bound of min V^G/V* next to (1 - 1/e)^(2t). Prints a table; writes JSON.

    python benchmarks/bounds.py                                  # the default grid
    python benchmarks/bounds.py --sizes 20x3 --horizons 5 --claims thm4-greedy-bound --budget 240
    python benchmarks/bounds.py --out benchmarks/results/bounds.json

Sizes N x K (default 8x3, 10x3, 11x3, 20x3, 40x3), horizons (default 2, 3, 5, 10), claims
(default thm4-greedy-bound on the moving ring, thm5-submodular on the static ring, stay=1.0; also
thm6-nonnegative, thm7-approx-bound, lemma-eps-submodular, lemma9-eps-greedy on the moving ring).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The command in a child process that reports its own peak RSS (VmHWM, KiB, by _common.peak_rss_bytes: not
#: ru_maxrss, which carries the parent's peak across fork and exec on Linux) on stderr.
_WRAPPER = (f"import sys\nsys.path.insert(0, {str(Path(__file__).resolve().parent)!r})\n"
            "from _common import peak_rss_bytes\nfrom apverify.cli import main\ntry:\n    rc = main(sys.argv[1:])\n"
            "except SystemExit as e:\n    rc = e.code\n"
            "sys.stderr.write('MAXRSS_KB %d\\n' % (peak_rss_bytes() // 1024))\nsys.exit(rc)")


def run_one(claim: str, n: int, k: int, h: int, budget: float, extra=()) -> dict:
    spec = f"ring:cells={n},k={k}" + (",stay=1.0" if claim == "thm5-submodular" else "")
    cmd = [sys.executable, "-c", _WRAPPER, "check", claim, spec, "--horizon", str(h), "-o", "method=bounds",
           "--budget-seconds", str(budget), "--json", *extra]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    secs = time.perf_counter() - t0
    peak = [line for line in out.stderr.splitlines() if line.startswith("MAXRSS_KB ")]
    row = {"claim": claim, "model": spec, "N": n, "K": k, "h": h, "budget_s": budget, "seconds": round(secs, 2),
           "peak_rss_mb": round(int(peak[-1].split()[1]) / 1024, 1) if peak else None, "exit": out.returncode}
    try:
        data = json.loads(out.stdout)
    except json.JSONDecodeError:
        row["error"] = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return row
    fig = data.get("figures", {})
    row["verdict"] = data.get("verdict")
    row["conclusion"] = data.get("conclusion")
    if claim == "thm5-submodular":
        row["fraction_decided"] = fig.get("fraction_decided")
        row["n_cases"] = fig.get("n_cases")
        row["widest_undecided"] = fig.get("widest_undecided_interval")
        row["checked_sets"] = fig.get("checked_sets")
    elif claim in ("lemma-eps-submodular", "lemma9-eps-greedy"):
        row["fraction_decided"] = fig.get("fraction_conclusion_decided")
        row["n_cases"] = fig.get("n_cases")
        row["widest_undecided"] = fig.get("widest_interval")
        row["checked_sets"] = fig.get("checked_sets")
    else:   # thm4, thm6, thm7: the value comparison per t
        widths = [w for pair in fig.get("width_by_t", {}).values() for w in pair if w is not None]
        row["median_width"] = statistics.median(widths) if widths else None
        row["max_width"] = max(widths) if widths else None
        held = fig.get("held_by_t") or {t: v.get("held") for t, v in fig.get("bound_by_t", {}).items()
                                        if isinstance(v, dict)}
        row["fraction_decided"] = round(sum(v is not None for v in held.values()) / max(len(held), 1), 3)
        row["certified_ratio_lower_by_t"] = fig.get("certified_ratio_lower_by_t")
        row["bound_by_t"] = fig.get("bound_by_t")
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="8x3,10x3,11x3,20x3,40x3")
    ap.add_argument("--horizons", default="2,3,5,10")
    ap.add_argument("--claims", default="thm4-greedy-bound,thm5-submodular")
    ap.add_argument("--budget", type=float, default=120.0, help="--budget-seconds of each check")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    rows = []
    for claim in args.claims.split(","):
        for size in args.sizes.split(","):
            n, k = (int(x) for x in size.split("x"))
            for h in (int(x) for x in args.horizons.split(",")):
                r = run_one(claim, n, k, h, args.budget)
                rows.append(r)
                print(f"{claim:18s} N={n:3d} K={k} h={h:2d}  {r['seconds']:7.1f}s  "
                      f"rss {r['peak_rss_mb']!s:>7}MB  {r.get('verdict', r.get('error'))!s:13s} "
                      f"decided={r.get('fraction_decided')}  "
                      + (f"ratio>= {r.get('certified_ratio_lower_by_t')}" if claim.startswith("thm4")
                         else f"widest={r.get('widest_undecided')}"), flush=True)
    meta = {"machine": platform.machine(), "python": platform.python_version(), "cpus": os.cpu_count(),
            "load": os.getloadavg(), "when": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())}
    if args.out:
        Path(args.out).write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
