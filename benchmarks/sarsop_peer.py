"""Greedy PBVI against SARSOP on the paper's POMDP-IR (ring tracking, Γρ the unit vectors).

The model is the ring of ``--cells`` cells with ``--k`` cameras (paper Section 7.3), with the belief
reward ρ(b) = max_i b(i), i.e. Γρ = {α_i(s) = [s = i]}: its POMDP-IR (REDUCE-POMDP-ρ-IR, one
prediction action per cell, |A| = (sets) × N joint actions, γ = 0.99) is written as a Cassandra
``.pomdp`` file by the same functions ``apverify reduce --to ir`` calls (the command's
``--tangents`` spec cannot name the unit vectors). Then, each in a fresh process with one BLAS
thread:

* lazy-greedy PBVI on the ρPOMDP (``PBVISolver(horizon=H, maximizer="lazy", tangents=I)``,
  |B| = ``--beliefs``), whose V_H(b0) is a lower bound of the infinite-horizon V*(b0) (the
  rewards are non-negative, so the omitted tail only adds);
* SARSOP (``pomdpsol``, built from https://github.com/AdaCompNUS/sarsop outside the repository;
  ``--sarsop PATH``) with ``--timeout`` set to PBVI's wall time (equal wall time) and to
  ``--long`` times it; its last printed lower bound at b0 (``LBound``) is the comparison.

SARSOP's timeout is checked between its phases: its initialisation (the upper bound over all
joint actions) is not interrupted, so its wall time can exceed the timeout; the table gives both.

    python benchmarks/sarsop_peer.py --sarsop /path/to/pomdpsol          # writes results/sarsop_peer.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # benchmarks/_common, also when loaded by path
from _common import machine, write_json  # noqa: E402


def _args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sarsop", required=True, help="path of SARSOP's pomdpsol executable")
    p.add_argument("--cells", type=int, default=11)
    p.add_argument("--k", type=int, default=3)
    p.add_argument("--false-positive", type=float, default=0.0)
    p.add_argument("--horizon", type=int, default=500, help="PBVI backups H (default 500)")
    p.add_argument("--beliefs", type=int, default=200)
    p.add_argument("--long", type=float, default=10.0, help="second SARSOP run at this multiple of PBVI's time")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "sarsop_peer.json"))
    p.add_argument("--pbvi-worker", default=None, help=argparse.SUPPRESS)
    return p.parse_args(argv)


def _model(cells, k, fp):
    from apverify.frameworks import RhoPOMDP
    from apverify.problems import ring_tracking
    from apverify.rewards import PWLCReward
    import numpy as np

    return RhoPOMDP(ring_tracking(cells, k, false_positive=fp)).with_reward(PWLCReward(np.eye(cells)))


def write_pomdp_ir(cells, k, fp, path: Path) -> dict:
    """The POMDP-IR's naive POMDP as ``apverify reduce --to ir`` writes it."""
    from apverify.io import save_model
    from apverify.reductions import reduce_rho_to_ir

    ir = reduce_rho_to_ir(_model(cells, k, fp))
    naive = ir.naive_pomdp()
    save_model(naive, path)
    return {"states": naive.n_states, "joint_actions": naive.n_actions, "prediction_actions": ir.n_predictions,
            "observations": naive.n_observations if hasattr(naive, "n_observations") else None}


def pbvi_worker(cfg: dict) -> dict:
    import numpy as np

    from solvers.pbvi import PBVISolver

    rp = _model(cfg["cells"], cfg["k"], cfg["fp"])
    t = time.perf_counter()
    res = PBVISolver(horizon=cfg["horizon"], maximizer="lazy", beliefs=cfg["beliefs"], tangents=np.eye(cfg["cells"]),
                     seed=cfg["seed"]).solve(rp.model)
    wall = time.perf_counter() - t
    return {"time_s": wall, "value_b0": float(res.stats["value_b0"][-1]), "vectors": len(res.policies[-1])}


_ROW = re.compile(r"^\s*([0-9.]+)\s+(\d+)\s+(\d+)\s+(-?[0-9.eE+-]+)\s+(-?[0-9.eE+-]+)\s+(-?[0-9.eE+-]+)\s+(\d+)\s+(\d+)\s*$")


def run_sarsop(exe: str, pomdp: Path, timeout: float) -> dict:
    """pomdpsol with ``--timeout``; the last progress row (time, trials, backups, LBound, UBound, ...)."""
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        try:
            r = subprocess.run([exe, str(pomdp), "--timeout", f"{timeout:.3f}", "-o", str(Path(d) / "out.policy")],
                               capture_output=True, text=True, timeout=max(60.0, 20 * timeout))
            out, killed = r.stdout + r.stderr, False
        except subprocess.TimeoutExpired as exc:
            out, killed = (exc.stdout or b"").decode() + (exc.stderr or b"").decode(), True
        wall = time.perf_counter() - t
    rows = [m.groups() for m in map(_ROW.match, out.splitlines()) if m]
    rec = {"timeout_s": timeout, "wall_s": wall, "killed": killed, "rows": len(rows)}
    if rows:
        last = rows[-1]
        rec.update(time_s=float(last[0]), trials=int(last[1]), backups=int(last[2]), lower_bound=float(last[3]),
                   upper_bound=float(last[4]), alphas=int(last[6]))
    else:
        rec["tail"] = out.strip().splitlines()[-5:]
    return rec


def main(args) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cfg = {"cells": args.cells, "k": args.k, "fp": args.false_positive, "horizon": args.horizon,
           "beliefs": args.beliefs, "seed": args.seed}
    work = Path(tempfile.mkdtemp(prefix="sarsop_peer_"))
    pomdp = work / f"ring{args.cells}k{args.k}_ir.pomdp"
    info = write_pomdp_ir(args.cells, args.k, args.false_positive, pomdp)
    r = subprocess.run([sys.executable, __file__, "--sarsop", args.sarsop, "--pbvi-worker", json.dumps(cfg)],
                       capture_output=True, text=True, env=env, check=True)
    pbvi = json.loads(r.stdout.strip().splitlines()[-1])
    runs = [run_sarsop(args.sarsop, pomdp, pbvi["time_s"]), run_sarsop(args.sarsop, pomdp, args.long * pbvi["time_s"])]
    print(f"\nring N = {args.cells}, K = {args.k}, false_positive = {args.false_positive:g}, Γρ = unit vectors: "
          f"POMDP-IR with {info['states']} states, {info['joint_actions']} joint actions, γ = 0.99")
    print("| solver | time limit s | wall s | lower bound at b0 | upper bound | notes |")
    print("|---|---|---|---|---|---|")
    print(f"| lazy PBVI, h = {args.horizon}, \\|B\\| = {args.beliefs}, prune=pointwise | — | {pbvi['time_s']:.2f} | "
          f"{pbvi['value_b0']:.4f} | — | {pbvi['vectors']} vectors |")
    for s in runs:
        lb = f"{s['lower_bound']:.4f}" if "lower_bound" in s else "none printed"
        ub = f"{s['upper_bound']:.4f}" if "upper_bound" in s else "—"
        note = (f"{s['trials']} trials, {s['backups']} backups, {s['alphas']} α" if "lower_bound" in s
                else ("killed; " if s["killed"] else "") + " / ".join(s.get("tail", []))[-160:])
        print(f"| SARSOP | {s['timeout_s']:.2f} | {s['wall_s']:.2f} | {lb} | {ub} | {note} |")
    result = {"benchmark": "sarsop_peer", "settings": vars(args), "model": info, "pbvi": pbvi, "sarsop": runs,
              "machine": machine()}
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    ARGS = _args()
    if ARGS.pbvi_worker:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        print(json.dumps(pbvi_worker(json.loads(ARGS.pbvi_worker))))
    else:
        main(ARGS)
