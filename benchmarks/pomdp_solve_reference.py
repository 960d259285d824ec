r"""pomdp-solve's finite-horizon values on every peer model, frozen as a test reference.

pomdp-solve (Cassandra, ``-method incprune``, its defaults; a peer, never a dependency) solves
each ``.POMDP`` file of ``--models`` at H = 1, 2, ... until one run takes more than ``--cap``
seconds, is killed at ``--timeout`` or H reaches ``--max-horizon`` (one run at a time, under
``nice -n 10``). Its conventions, read from its source (5.5): ``-horizon H`` is H epochs of value
iteration from V_0 = 0 (apverify's ``terminal="zero"``, H decisions); the file's discount; a
``values: cost`` file is solved with rewards -c (``getAdjustedReward`` in ``src/pomdp.c``) and its
``.alpha`` file holds those reward-side vectors (``getValueScaleFactor`` is 0 unless
``-require_nonneg_rewards``), as apverify's reader does; the ``.alpha`` file is, per vector, an
action line and S numbers with 25 decimals (``ALPHA_FILE_DECIMAL_PRECISION``).

For every solved (model, H) the script records V_H = max_α α·b of pomdp-solve's set

* at a seeded belief set shared by the horizons of a model: the file's start belief b0, the
  corners, ``--samples`` Dirichlet(1) beliefs (``numpy.random.default_rng(--seed)``);
* at up to ``--witnesses`` of pomdp-solve's own witness points: for an α of its set, the belief
  where α beats the rest of the set most (an LP by scipy's HiGHS, independent of apverify);

and compares it with apverify's exact value iteration (``ExactVISolver(H, terminal="zero")``,
ε = 1e-9, while its cumulative solve time stays under ``--apverify-budget``) and with the
exhaustive belief tree (``solvers.tree``, where it fits in ``--tree-nodes``): V_H(b0) of both, the
max-norm distance over ``--norm-beliefs`` sampled beliefs and over *all* of pomdp-solve's witness
points. A point where the two differ by more than 1e-9 (relative to max(1, |V|)) is listed under
``lost`` with the tree's value there: pomdp-solve's lp_solve loses vectors
(docs/pomdp-solve-sets.md), so its value can only be lower; a point where it is higher is a bug
of apverify and the script says so.

Writes the reference ``tests/data/pomdp_solve_values.json`` (read by
``tests/test_pomdp_solve_values.py``) and the full comparison
``benchmarks/results/pomdp_solve_reference.json``, and prints the agreement table::

    python benchmarks/pomdp_solve_reference.py --pomdp-solve /work/cache/pomdp-solve-src/src/pomdp-solve
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")      # before numpy is imported
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from _common import machine, write_json  # noqa: E402
from pomdp_solve import read_alpha  # noqa: E402
from pomdp_solve_sets import region_delta, set_difference  # noqa: E402

RTOL = 1e-9
PS_ARGS = ["-method", "incprune"]
#: Files pomdp-solve's grammar refuses, given to it rewritten as apverify reads them (documented in
#: apverify.formats.cassandra and benchmarks/reader_differential.py's RESOLUTIONS): (pattern, replacement).
PS_REWRITES = {
    # `start:` takes one state name in parser.y; apverify reads a list of names as `start include:` (FormatWarning)
    "light_maze.mhahsler.POMDP": (r"(?m)^start: (start-rewardright start-rewardleft)$", r"start include: \1"),
}
DATA = ROOT / "tests" / "data" / "pomdp_solve_values.json"
#: Horizons apverify's exact VI is not run past (its epoch would not end in the budget): aloha's H = 3 did
#: not finish in 13 min (docs/pomdp-solve-sets.md); the tree at b0 stands in for it there.
APVERIFY_MAX_H = {"aloha-10max.POMDP": 2}


def close(a, b, rtol: float = RTOL):
    """|a - b| <= rtol * max(1, |b|), elementwise."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.abs(a - b) <= rtol * np.maximum(1.0, np.abs(b))


def version(binary: Path) -> str:
    """pomdp-solve's version: ``src/version.h`` next to the binary, else '?'."""
    h = Path(binary).parent / "version.h"
    m = re.search(r'#define VERSION "([^"]+)"', h.read_text()) if h.exists() else None
    return m.group(1) if m else "?"


def run_pomdp_solve(binary: Path, model: Path, H: int, workdir: Path, timeout: float):
    """(wall seconds, the .alpha file) of ``nice -n 10 pomdp-solve -pomdp FILE -horizon H -method
    incprune -o out`` in ``workdir``; the file is None when the run was killed at ``timeout``. A
    ``workdir`` that holds ``out.alpha`` and ``seconds`` of an earlier run (``--alpha-cache``) is reused."""
    workdir.mkdir(parents=True, exist_ok=True)
    if (workdir / "seconds").exists():
        rc = (workdir / "rc").read_text().strip() if (workdir / "rc").exists() else "0"
        if rc not in ("0", "124"):
            raise RuntimeError(f"pomdp-solve failed on {model.name} H={H} (cached run, exit {rc})")
        killed = rc == "124"
        return float((workdir / "seconds").read_text()), None if killed else workdir / "out.alpha"
    for old in workdir.glob("out*"):
        old.unlink()
    cmd = ["nice", "-n", "10", str(binary), "-pomdp", str(model), "-horizon", str(H), *PS_ARGS, "-o", "out"]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=workdir, timeout=timeout)
    except subprocess.TimeoutExpired:
        (workdir / "rc").write_text("124\n")       # timeout(1)'s code
        (workdir / "seconds").write_text(f"{time.perf_counter() - t0:.6f}\n")
        return time.perf_counter() - t0, None
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"pomdp-solve failed on {model.name} H={H}: {proc.stderr[-300:]}")
    (workdir / "seconds").write_text(f"{wall:.6f}\n")
    return wall, workdir / "out.alpha"


def shared_beliefs(b0, S: int, samples: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.vstack([np.asarray(b0, float)[None], np.eye(S), rng.dirichlet(np.ones(S), size=samples)])


def witnesses(G: np.ndarray, limit: int) -> list[tuple[int, float, np.ndarray]]:
    """(index, δ, belief) for ``limit`` α of G (evenly spaced, all when G is smaller): where α beats the
    rest of G most (δ > 0: useful)."""
    out = []
    for i in np.unique(np.linspace(0, len(G) - 1, min(limit, len(G))).round().astype(int)):
        others = np.delete(G, i, axis=0)
        if len(others) == 0:
            continue
        d, b = region_delta(G[i], others)
        out.append((i, d, b))
    return out


def value(G, B) -> np.ndarray:
    return (np.atleast_2d(B) @ np.asarray(G).T).max(axis=1)


def tree_values(model, B, horizons, max_nodes: int) -> dict:
    """{H: V_H at B} from the exhaustive tree, for the horizons it fits (stops at the first that does not)."""
    from solvers import tree
    from solvers.tree import TreeTooLarge
    out = {}
    for H in horizons:
        try:
            out[H] = np.asarray(tree.values(model, B, t=H, terminal="zero", max_nodes=max_nodes), float)
        except TreeTooLarge:
            break
    return out


def run_oracle(binary: Path, model: Path, H: int, S: int, workdir: Path, timeout: float):
    """pomdp-solve's own algorithm with every region LP answered by HiGHS (the instrumented copy and LP
    server of benchmarks/pomdp_solve_sets.py, ``PS_ORACLE=all``): its vectors, or None past ``timeout``."""
    import shutil
    workdir.mkdir(parents=True, exist_ok=True)
    fifo = Path(tempfile.mkdtemp(dir=workdir))
    req, resp = fifo / "req", fifo / "resp"
    os.mkfifo(req)
    os.mkfifo(resp)
    server = subprocess.Popen([sys.executable, str(ROOT / "benchmarks" / "pomdp_solve_sets.py"), "--oracle", str(req),
                               str(resp)])
    env = dict(os.environ, PS_ORACLE="all", PS_ORACLE_REQ=str(req), PS_ORACLE_RESP=str(resp))
    try:
        proc = subprocess.run(["nice", "-n", "10", str(binary), "-pomdp", str(model), "-horizon", str(H), *PS_ARGS,
                               "-o", "oracle"], capture_output=True, text=True, cwd=fifo, env=env, timeout=timeout)
        G = read_alpha(fifo / "oracle.alpha", S) if proc.returncode == 0 else None
    except subprocess.TimeoutExpired:
        G = None
    finally:
        server.kill()
        server.wait()
    shutil.rmtree(fifo, ignore_errors=True)
    return G


def compare_reader(dumper: Path, ps_path: Path, model) -> dict:
    """What pomdp-solve's parser read (the psdump driver of benchmarks/reader_differential.py) against
    apverify's model: max |Δ| of T, O, R (-Q for ``values: cost``), start and discount."""
    from reader_differential import compare_models, pomdp_solve_parse

    ps = pomdp_solve_parse(dumper, ps_path)
    if ps["status"] != "accept":
        return {"status": ps["status"], "message": ps.get("message")}
    return {"status": "accept", "cost": ps["cost"], **compare_models(ps, model)}


def compare_model(binary: Path, path: Path, args, workdir: Path) -> tuple[dict, dict]:
    from apverify.io import load_model
    from solvers.exact_vi import ExactVISolver

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # aloha's rows sum to 1.000001: kept (FormatWarning)
        model = load_model(path)
    S, b0 = model.n_states, np.asarray(model.initial_belief, float)
    ps_path = path
    if path.name in PS_REWRITES:
        pattern, repl = PS_REWRITES[path.name]
        text, n = re.subn(pattern, repl, path.read_text())
        assert n == 1, f"{path.name}: the rewrite for pomdp-solve no longer applies"
        ps_path = workdir / path.name
        ps_path.parent.mkdir(parents=True, exist_ok=True)
        ps_path.write_text(text)
    reader = compare_reader(Path(args.psdump), ps_path, model) if Path(args.psdump).exists() else None
    if reader is not None:
        print(f"{path.name:32s} reader: " + ", ".join(f"{k} {v:.1e}" if isinstance(v, float) else f"{k} {v}"
                                                       for k, v in reader.items()), flush=True)
    B = shared_beliefs(b0, S, args.samples, args.seed)
    rng = np.random.default_rng(args.seed + 1)
    N = np.vstack([np.eye(S), rng.dirichlet(np.ones(S), size=args.norm_beliefs)])

    # pomdp-solve, H = 1, 2, ...
    ps = {}
    for H in range(1, args.max_horizon + 1):
        wall, alpha_path = run_pomdp_solve(binary, ps_path, H, workdir / path.stem / f"H{H}", args.timeout)
        if alpha_path is None:
            print(f"{path.name:32s} H={H:2d} pomdp-solve killed at {args.timeout:.0f} s", flush=True)
            break
        ps[H] = {"seconds": wall, "G": read_alpha(alpha_path, S)}
        if wall > args.cap:
            break
    # apverify, one iterate run, within its budget (an epoch is not started when the growth of the last
    # two predicts it past the budget)
    ours, total, last = {}, 0.0, []
    top = min(max(ps), APVERIFY_MAX_H.get(path.name, max(ps)))
    try:
        for t, pol, st in ExactVISolver(top, terminal="zero").iterate(model):
            total += st["time_s"]
            last.append(max(st["time_s"], 1e-3))
            if t:
                ours[t] = {"G": pol.vectors, "seconds": total}
            growth = last[-1] / last[-2] if len(last) >= 2 else 1.0
            if total > args.apverify_budget or total + last[-1] * max(growth, 1.0) > args.apverify_budget:
                break
    except RuntimeError as exc:                     # max_vectors
        print(f"{path.name}: apverify stopped: {exc}", flush=True)
    trees = tree_values(model, B, sorted(ps), args.tree_nodes)
    too_large: set = set()

    ref = {"file": path.name, "states": S, "beliefs": B.tolist(), "horizons": []}
    if ps_path != path:
        ref["pomdp_solve_input"] = f"rewritten: {PS_REWRITES[path.name][0]} -> {PS_REWRITES[path.name][1]}"
    if reader is not None:
        ref["reader"] = reader
    full = {"file": path.name, "states": S, "actions": model.n_actions, "observations": model.n_observations,
            "reader": reader, "horizons": []}
    for H, p in ps.items():
        G = p["G"]
        W = witnesses(G, args.witness_lps)
        WB = np.array([b for _, _, b in W]).reshape(-1, S)
        v_ps, vw_ps, vn_ps = value(G, B), (value(G, WB) if len(WB) else np.zeros(0)), value(G, N)
        row = {"H": H, "pomdp_solve_s": p["seconds"], "pomdp_solve_vectors": len(G),
               "pomdp_solve_b0": float(v_ps[0])}
        pick = np.unique(np.linspace(0, len(W) - 1, min(args.witnesses, len(W))).round().astype(int)) if W else []
        worst_n = np.zeros(0, int)
        if H in ours:                     # add the points where pomdp-solve is lowest against apverify
            Ga = ours[H]["G"]
            vw_ap, vn_ap = (value(Ga, WB) if len(WB) else np.zeros(0)), value(Ga, N)
            gap_w, gap_n = vw_ap - vw_ps, vn_ap - vn_ps
            worst_w = [j for j in np.argsort(-gap_w)[:args.worst] if not close(vw_ap[j], vw_ps[j])]
            pick = np.array(sorted(set(pick.tolist() if len(pick) else []) | set(int(j) for j in worst_w)), int)
            worst_n = np.array([j for j in np.argsort(-gap_n)[:args.worst] if not close(vn_ap[j], vn_ps[j])], int)
            # apverify's vectors pomdp-solve lacks: the belief where each beats pomdp-solve's set most
            only_ap, _ = set_difference(Ga, G)
            extra = [region_delta(Ga[i], G) for i in only_ap[np.unique(np.linspace(0, len(only_ap) - 1, min(
                args.witness_lps, len(only_ap))).round().astype(int))]] if len(only_ap) else []
            extra.sort(key=lambda db: -db[0])
            XB = np.array([b for _, b in extra]).reshape(-1, S)
            row["apverify_only_vectors"] = int(len(only_ap))
            row["max_gap_apverify_witness"] = float(extra[0][0]) if extra else 0.0
            XB = XB[[k for k in range(min(args.worst, len(XB))) if not close(value(Ga, XB[k])[0], value(G, XB[k])[0])]]
        rec = {"H": H, "pomdp_solve_vectors": len(G), "pomdp_solve_s": round(p["seconds"], 3),
               "values": v_ps.tolist(), "witnesses": [WB[j].tolist() for j in pick],
               "witness_values": [float(vw_ps[j]) for j in pick],
               "sampled": [N[j].tolist() for j in worst_n], "sampled_values": [float(vn_ps[j]) for j in worst_n]}
        if H in ours:
            rec.update(apverify_witnesses=XB.tolist(), apverify_witness_values=value(G, XB).tolist() if len(XB) else [])
        lost = []
        if H in trees:
            row["tree_b0"] = float(trees[H][0])
            row["tree_max_norm"] = float(np.abs(trees[H] - v_ps).max())
        if H in ours:
            Ga = ours[H]["G"]
            v_ap, vw_ap, vn_ap = value(Ga, B), (value(Ga, WB) if len(WB) else np.zeros(0)), value(Ga, N)
            row.update(apverify_s=ours[H]["seconds"], apverify_vectors=len(Ga), apverify_b0=float(v_ap[0]),
                       max_norm_sampled=float(np.abs(vn_ap - vn_ps).max()),
                       max_norm_witness=float(np.abs(vw_ap - vw_ps).max()) if len(WB) else 0.0,
                       max_norm_shared=float(np.abs(v_ap - v_ps).max()))
            row["above"] = int((~close(v_ap, v_ps)).sum() + (~close(vw_ap, vw_ps)).sum() + (~close(vn_ap, vn_ps)).sum())
            row["below"] = int(((v_ap < v_ps) & ~close(v_ap, v_ps)).sum() + ((vw_ap < vw_ps) & ~close(vw_ap, vw_ps)).sum()
                               + ((vn_ap < vn_ps) & ~close(vn_ap, vn_ps)).sum())
            rec.update(apverify_vectors=len(Ga), apverify_s=round(ours[H]["seconds"], 3))
            if H in trees:
                row["tree_vs_apverify"] = float(np.abs(trees[H] - v_ap).max())
            # the stored points where pomdp-solve is off, with the tree there (when it fits)
            points = [("belief", i, B[i], v_ap[i], v_ps[i]) for i in np.flatnonzero(~close(v_ap, v_ps))]
            vw_pick = vw_ps[pick] if len(pick) else np.zeros(0)
            va_pick = vw_ap[pick] if len(pick) else np.zeros(0)
            points += [("witness", k, WB[pick[k]], va_pick[k], vw_pick[k]) for k in np.flatnonzero(~close(va_pick, vw_pick))]
            points += [("sampled", k, N[j], vn_ap[j], vn_ps[j]) for k, j in enumerate(worst_n)]
            points += [("apverify_witness", k, XB[k], value(Ga, XB[k])[0], value(G, XB[k])[0]) for k in range(len(XB))]
            oracle = None
            for kind, i, b, va, vp in points:
                entry = {"at": kind, "index": int(i), "pomdp_solve": float(vp), "apverify": float(va)}
                tv = trees[H][i] if (H in trees and kind == "belief") else None
                if tv is None and H not in too_large:
                    tt = tree_values(model, b[None], [H], args.tree_nodes)
                    tv = tt[H][0] if H in tt else None
                    if tv is None:                          # not tried again at this or a larger H
                        too_large.update(range(H, H + 1000))
                entry["tree"] = None if tv is None else float(tv)
                if tv is None and Path(args.oracle_binary).exists():
                    if oracle is None:
                        oracle = run_oracle(Path(args.oracle_binary), ps_path, H, S, workdir / "oracle", args.oracle_timeout)
                    entry["pomdp_solve_highs"] = None if oracle is None else float(value(oracle, b)[0])
                if entry["tree"] is None and entry.get("pomdp_solve_highs") is None:
                    entry["unjustified"] = (f"the tree exceeds {args.tree_nodes} nodes and pomdp-solve with HiGHS "
                                            f"did not finish in {args.oracle_timeout:.0f} s")
                lost.append(entry)
            rec["exact"] = bool(len(Ga) == len(G) and row["above"] == 0)
        else:
            # apverify's VI is out of budget: the tree (also apverify, but no LP) at the shared beliefs, else at b0
            tb = trees.get(H)
            if tb is None and H not in too_large:
                t0 = tree_values(model, B[:1], [H], args.tree_nodes)
                tb = t0.get(H)
                if tb is None:
                    too_large.update(range(H, H + 1000))
            if tb is not None:
                rec["tree_values"] = tb.tolist()
                row["tree_b0"] = float(tb[0])
                row["tree_max_norm"] = float(np.abs(tb - v_ps[:len(tb)]).max())
                row["tree_below_pomdp_solve"] = int(((tb < v_ps[:len(tb)]) & ~close(tb, v_ps[:len(tb)])).sum())
        rec["lost"] = lost
        row["lost_stored"] = len(lost)
        full["horizons"].append(row)
        ref["horizons"].append(rec)
        ap = (f"{row['apverify_vectors']:5d} {row['apverify_b0']:.12g} max|dV| sampled {row['max_norm_sampled']:.1e}"
              f" witness {row['max_norm_witness']:.1e} above {row['above']} below {row['below']}") if H in ours else "-"
        print(f"{path.name:32s} H={H:2d} ps {len(G):5d} {p['seconds']:7.2f}s V(b0) {row['pomdp_solve_b0']:.12g} | "
              f"ap {ap} | tree {row.get('tree_max_norm', float('nan')):.1e}", flush=True)
    return ref, full


def compact(ref: dict) -> dict:
    """The stored form of a model's record: each lost point as ``[at, index, source, value]`` (source
    ``tree``, ``pomdp_solve_highs`` or ``unjustified`` with its reason); pomdp-solve's value there is in
    the point's own list and apverify's is what the test computes."""
    out = dict(ref, horizons=[])
    for r in ref["horizons"]:
        lost = []
        for x in r["lost"]:
            src = next((k for k in ("tree", "pomdp_solve_highs") if x.get(k) is not None), "unjustified")
            lost.append([x["at"], x["index"], src, x.get(src)])
        out["horizons"].append(dict(r, lost=lost))
    return out


def summary_table(refs: list[dict], fulls: list[dict]) -> str:
    """One markdown row per model: horizons, where the two value functions agree, the largest gaps, the
    stored lost points and what justifies them, and apverify below pomdp-solve anywhere (must be 0)."""
    lines = ["| model | H run | equal V through H | first H with a gap | max gap V(b0) (rel) | max gap, 10^4 sampled "
             "| max gap, witnesses (pomdp-solve's / apverify's) | apverify below | stored lost points (tree / HiGHS / none) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for ref, full in zip(refs, fulls):
        rows = full["horizons"]
        cmp = [r for r in rows if "apverify_b0" in r]
        gap = [r["H"] for r in cmp if r["above"] or r["max_gap_apverify_witness"] > RTOL * max(1.0, abs(r["apverify_b0"]))]
        equal = (gap[0] - 1) if gap else (cmp[-1]["H"] if cmp else 0)
        rel = max((abs(r["apverify_b0"] - r["pomdp_solve_b0"]) / max(1.0, abs(r["pomdp_solve_b0"])) for r in cmp),
                  default=0.0)
        lost = [x for r in ref["horizons"] for x in r["lost"]]
        n_tree = sum(x.get("tree") is not None for x in lost)
        n_highs = sum(x.get("tree") is None and x.get("pomdp_solve_highs") is not None for x in lost)
        untried = [r["H"] for r in rows if "apverify_b0" not in r]
        lines.append(f"| {full['file']} | 1–{rows[-1]['H']}" + (f" (VI to {cmp[-1]['H']})" if untried else "") +
                     f" | {equal} | {gap[0] if gap else '–'} | {rel:.1e} | "
                     f"{max((r['max_norm_sampled'] for r in cmp), default=0):.1e} | "
                     f"{max((r['max_norm_witness'] for r in cmp), default=0):.1e} / "
                     f"{max((r['max_gap_apverify_witness'] for r in cmp), default=0):.1e} | {sum(r['below'] for r in cmp)} | "
                     f"{len(lost)} ({n_tree} / {n_highs} / {len(lost) - n_tree - n_highs}) |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pomdp-solve", default="/work/cache/pomdp-solve-src/src/pomdp-solve")
    p.add_argument("--models", default=str(ROOT / "tests" / "data" / "peer-models"))
    p.add_argument("--only", nargs="*", help="model file names to run")
    p.add_argument("--max-horizon", type=int, default=30)
    p.add_argument("--cap", type=float, default=30.0, help="stop a model after a pomdp-solve run this long (s)")
    p.add_argument("--timeout", type=float, default=75.0, help="kill a pomdp-solve run after this long (s)")
    p.add_argument("--apverify-budget", type=float, default=120.0, help="cumulative exact-VI seconds per model")
    p.add_argument("--tree-nodes", type=int, default=200_000)
    p.add_argument("--samples", type=int, default=8, help="Dirichlet(1) beliefs stored per model")
    p.add_argument("--witnesses", type=int, default=4, help="pomdp-solve witness points stored per horizon")
    p.add_argument("--worst", type=int, default=3, help="also stored per horizon: this many witness points and "
                   "sampled beliefs where pomdp-solve is lowest against apverify")
    p.add_argument("--witness-lps", type=int, default=400, help="vectors of pomdp-solve's set whose witness is computed")
    p.add_argument("--oracle-binary", default="/work/cache/i15s/cache/instrumented/src/pomdp-solve",
                   help="pomdp-solve instrumented by benchmarks/pomdp_solve_sets.py: at lost points the tree cannot "
                        "reach, its run with every region LP answered by HiGHS (PS_ORACLE=all) is the independent value")
    p.add_argument("--oracle-timeout", type=float, default=400.0)
    p.add_argument("--norm-beliefs", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--psdump", default="/work/cache/psdump/psdump",
                   help="pomdp-solve's parser driver (benchmarks/reader_differential.py builds it)")
    p.add_argument("--alpha-cache", help="keep (and reuse) pomdp-solve's runs here: DIR/<model>/H<H>/")
    p.add_argument("--data", default=str(DATA))
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "pomdp_solve_reference.json"))
    args = p.parse_args(argv)
    import signal
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))     # kill: still stop the LP server and pomdp-solve
    binary = Path(args.pomdp_solve)
    if not binary.exists():
        print(f"pomdp-solve not found at {binary}: build it (see benchmarks/pomdp_solve.py --build)", file=sys.stderr)
        return 2
    files = sorted(f for f in Path(args.models).iterdir() if f.suffix.lower() == ".pomdp")
    if args.only:
        files = [f for f in files if f.name in args.only]
    refs, fulls = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for f in files:
            ref, full = compare_model(binary, f, args, Path(args.alpha_cache or tmp))
            refs.append(ref)
            fulls.append(full)
    command = "pomdp-solve -pomdp FILE -horizon H " + " ".join(PS_ARGS) + " -o out"
    head = {"pomdp_solve": {"version": version(binary), "command": command,
                            "source": "https://github.com/cassandra/pomdp-solve (stock, bundled lp_solve)"},
            "rtol": RTOL, "seed": args.seed, "samples": args.samples,
            "generated_by": "python benchmarks/pomdp_solve_reference.py " + " ".join(argv if argv is not None else sys.argv[1:])}
    data = {"reference": "pomdp_solve_values", **head,
            "conventions": "V_H = max over the .alpha file's vectors of alpha . b; -horizon H = H decisions from "
                           "V_0 = 0; the file's discount; values: cost solved as rewards -c",
            "beliefs": "per model: b0, the corners, then `samples` Dirichlet(1) draws of default_rng(seed)",
            "points": "per horizon: `values` at the model's beliefs; `witnesses` (pomdp-solve's own witness points, "
                      "evenly spaced over its set, plus those where it is lowest against apverify) with "
                      "`witness_values`; `sampled` (of --norm-beliefs uniform beliefs, those where it is lowest "
                      "against apverify) with `sampled_values`; `apverify_witnesses` (for the vectors of apverify's "
                      "set that pomdp-solve's lacks, the beliefs where they beat pomdp-solve's set most) with "
                      "`apverify_witness_values`",
            "lost": "[at, index, source, value]: the point `index` of a list (at = belief: `values`; witness: "
                    "`witnesses`; sampled: `sampled`; apverify_witness: `apverify_witnesses`) where pomdp-solve's V_H is below apverify's exact VI by more than rtol, a vector lp_solve dropped "
                    "(docs/pomdp-solve-sets.md), with the independent V_H there: `tree`, the exhaustive belief "
                    "tree's (solvers.tree, no LP), or `pomdp_solve_highs`, pomdp-solve itself with every region LP "
                    "answered by HiGHS (benchmarks/pomdp_solve_sets.py's instrumented copy)",
            "models": [compact(r) for r in refs]}
    print(summary_table(refs, fulls), flush=True)
    Path(args.data).write_text(json.dumps(data, indent=None, separators=(",", ":")).replace('{"H"', '\n{"H"') + "\n")
    print(f"wrote {args.data}", file=sys.stderr)
    write_json(args.out, {"benchmark": "pomdp_solve_reference", **head, "machine": machine(),
                          "cap_s": args.cap, "timeout_s": args.timeout, "apverify_budget_s": args.apverify_budget,
                          "norm_beliefs": args.norm_beliefs, "models": fulls})
    return 0


if __name__ == "__main__":
    sys.exit(main())
