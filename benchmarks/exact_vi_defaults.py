"""Exact VI with its defaults against pomdp-solve with its defaults (issue 27, deliverable 1).

For each classic file and the largest horizon pomdp-solve finished when the frozen reference was
made (``tests/data/pomdp_solve_values.json``; ``--horizon FILE=H`` overrides), one fresh process
``apverify value FILE --horizon H --solver exact-vi --json`` — no ``--epsilon``: the default from the
model's precision — timed whole (start-up, reading, solve, output), and V_H(b0) compared with the
reference's pomdp-solve value (or, where the reference lists b0 as a vector pomdp-solve lost, with
that independent value) to 1e-9 relative. With ``--pomdp-solve PATH`` the binary with its defaults
(``-pomdp FILE -horizon H -method incprune``) is timed the same way (whole process, wall);
otherwise the reference's recorded ``pomdp_solve_s`` is shown. Minimum of ``--repeats`` runs, wall and
CPU (user + system of the child, ``RUSAGE_CHILDREN``: the figure to compare on a loaded machine).

The children run with one BLAS thread and with Python's bytecode cache on (``PYTHONDONTWRITEBYTECODE``
removed from their environment, one untimed warm-up run first), as an installed apverify runs: with the
cache off every module is compiled from source at each start (~0.25 s more on ``value``).

    python benchmarks/exact_vi_defaults.py [--pomdp-solve PATH] [--only tiger.95.POMDP ...] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REF = ROOT / "tests" / "data" / "pomdp_solve_values.json"
PEER = ROOT / "tests" / "data" / "peer-models"


def _timed(argv, timeout, cwd=None, env=None):
    """(wall s, child CPU s, the completed process)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pomdp-solve", default=None)
    p.add_argument("--only", nargs="*", default=None)
    p.add_argument("--horizon", nargs="*", default=[], metavar="FILE=H")
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--timeout", type=float, default=300)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "exact_vi_defaults.json"))
    a = p.parse_args(argv)
    ref = json.loads(REF.read_text())
    rtol = ref["rtol"]
    override = dict(x.split("=") for x in a.horizon)
    apverify = [sys.executable, "-m", "apverify"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    subprocess.run(apverify + ["value", str(PEER / "tiger.95.POMDP"), "--horizon", "2", "--solver", "exact-vi"],
                   capture_output=True, env=env)     # warm-up: the bytecode cache written
    rows = []
    for m in ref["models"]:
        name = m["file"]
        if a.only and name not in a.only:
            continue
        H = int(override.get(name, m["horizons"][-1]["H"]))
        rec = {r["H"]: r for r in m["horizons"]}[H]
        ps_v = rec["values"][0]
        target = next((v for at, i, src, v in rec["lost"] if at == "belief" and i == 0
                       and src in ("tree", "pomdp_solve_highs")), ps_v)
        row = {"file": name, "H": H, "pomdp_solve_value": ps_v, "reference_value": target,
               "pomdp_solve_recorded_s": rec["pomdp_solve_s"]}
        best = best_cpu = None
        for _ in range(a.repeats):
            try:
                t, cpu, out = _timed(apverify + ["value", str(PEER / name), "--horizon", str(H), "--solver",
                                                 "exact-vi", "--json"], a.timeout, env=env)
            except subprocess.TimeoutExpired:
                row["apverify_s"] = None
                break
            if out.returncode != 0:
                row["error"] = out.stderr.strip().splitlines()[-1]
                break
            data = json.loads(out.stdout)
            if best is None or t < best:
                best = t
            best_cpu = cpu if best_cpu is None else min(best_cpu, cpu)
            row.update(value=data["value"], epsilon=data["epsilon"], epsilon_source=data["epsilon_source"],
                       vectors=data["vectors"], solve_time_s=data["solve_time_s"])
        row["apverify_s"] = best
        row["apverify_cpu_s"] = best_cpu
        if "value" in row:
            row["rel_gap"] = abs(row["value"] - target) / max(1.0, abs(target))
            row["equal_1e-9"] = row["rel_gap"] <= rtol
        if a.pomdp_solve:
            tbest = tcpu = None
            with tempfile.TemporaryDirectory() as tmp:
                for _ in range(a.repeats):
                    try:
                        t, cpu, out = _timed([a.pomdp_solve, "-pomdp", str(PEER / name), "-horizon", str(H),
                                         "-method", "incprune", "-o", str(Path(tmp) / "out")], a.timeout, cwd=tmp)
                    except subprocess.TimeoutExpired:
                        break
                    tbest = t if tbest is None else min(tbest, t)
                    tcpu = cpu if tcpu is None else min(tcpu, cpu)
                    row["pomdp_solve_rc"] = out.returncode     # non-zero: it refused the file
            row["pomdp_solve_s"] = tbest
            row["pomdp_solve_cpu_s"] = tcpu
        ps_t = row.get("pomdp_solve_s", row["pomdp_solve_recorded_s"])
        row["ratio"] = None if not best or not ps_t else best / ps_t
        ps_c = row.get("pomdp_solve_cpu_s")
        row["cpu_ratio"] = None if not best_cpu or not ps_c else best_cpu / ps_c
        rows.append(row)
        print(f"{name:32} H={H:2} eps={row.get('epsilon', float('nan')):8.2g} V={row.get('value', float('nan')):.12g} "
              f"gap={row.get('rel_gap', float('nan')):.1e} apverify {best if best else float('nan'):6.2f} s "
              f"(solve {row.get('solve_time_s', float('nan')):6.3f}) pomdp-solve {ps_t if ps_t else float('nan'):6.3f} s "
              f"ratio {row['ratio'] if row['ratio'] else float('nan'):5.2f} "
              f"CPU {best_cpu if best_cpu else float('nan'):6.3f} / {row.get('pomdp_solve_cpu_s') or float('nan'):6.3f} s "
              f"ratio {row['cpu_ratio'] if row['cpu_ratio'] else float('nan'):5.2f}", flush=True)
    load = os.getloadavg()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps({"loadavg": load, "pomdp_solve": a.pomdp_solve, "rows": rows}, indent=1) + "\n")
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; written to {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
