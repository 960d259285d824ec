"""The region LPs that float64 leaves undecided in exact VI, before and after the exact method.

For each model, exact VI (``ExactVISolver(H, terminal="zero")``, one BLAS thread) runs epoch by
epoch in two modes, each until ``--horizon`` or until an epoch ends past ``--budget`` seconds:

* ``float``: :func:`solvers.prune.region_lp._exact_verdict` replaced by "undecided", i.e. main's behaviour
  before :mod:`solvers.exact_lp` (the candidate is kept and counted in ``lp_failures``);
* ``exact``: as shipped (the undecided LP is decided in rational arithmetic, ``lp_exact``).

Per epoch it records the vector count, ``lp_failures``, ``lp_exact`` and its seconds, and the
epoch's time; per undecided LP |Q|, the verdict and δ − ε (exact). For every epoch both modes
reached it compares the value functions: max |V_float − V_exact| on ``--beliefs`` beliefs (the
corners, then uniform on the simplex, seeded) and at the exact witnesses of the LPs decided
"dominated" (where dropping a vector can lower V, by at most its δ ≤ ε).

``--fixture PATH`` writes the float mode's undecided LPs of the first model as a small ``.npz``
(for ``tests/solvers/test_exact_lp.py``): α, ε, and Q cut to the support of the exact λ plus the
``--fixture-keep`` vectors of least slack (α − q)·b at the exact belief b — δ is unchanged by the cut
(removing vectors cannot lower δ, and λ still certifies it).

Prints a table, writes JSON (default ``benchmarks/results/exact_lp_ties.json``)::

    python benchmarks/exact_lp_ties.py --models /work/shared/peer-models/shuttle.95.POMDP --horizon 18
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")      # before numpy is imported
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from fractions import Fraction  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_json  # noqa: E402

from apverify.io import load_model  # noqa: E402
from solvers import exact_lp  # noqa: E402
from solvers.prune import region_lp as prune  # noqa: E402 (its _exact_verdict is replaced)
from solvers.exact_vi import ExactVISolver  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def run(model, mode: str, horizon: int, budget: float, epsilon: float):
    """Epochs of exact VI in ``mode``; (rows, value functions by t, undecided LPs)."""
    shipped = prune._exact_verdict
    undecided: list = []

    def recorder(alpha, Qm, eps, belief):
        t0 = time.perf_counter()
        verdict = shipped(alpha, Qm, eps, belief) if mode == "exact" else None
        seconds = time.perf_counter() - t0
        undecided.append({"alpha": np.array(alpha, float), "Q": np.array(Qm, float), "epsilon": eps,
                          "belief": None if belief is None else np.array(belief, float),
                          "seconds": seconds, "epoch": None})
        return verdict

    prune._exact_verdict = recorder
    rows, values = [], {}
    total = 0.0
    try:
        for t, pol, st in ExactVISolver(horizon, terminal="zero", epsilon=epsilon).iterate(model):
            for u in undecided:
                if u["epoch"] is None:
                    u["epoch"] = t
            total += st["time_s"]
            rows.append({"t": t, "vectors": len(pol), "lp_failures": st.get("lp_failures", 0),
                         "lp_exact": st.get("lp_exact", 0), "lp_exact_s": st.get("lp_exact_s", 0.0),
                         "lp_fallbacks": st.get("lp_fallbacks", 0), "time_s": st["time_s"], "total_s": total})
            values[t] = pol.vectors.copy()
            if total > budget:
                break
    finally:
        prune._exact_verdict = shipped
    return rows, values, undecided


def trim(entry: dict, keep: int = 12) -> dict:
    """The JSON of a model without its quiet epochs: a mode's epochs beyond the first ``keep`` are
    kept only when an LP was undecided there (and the last); the comparison keeps the epochs
    that differ, with its maxima over all."""
    for mode in ("float", "exact"):
        if mode in entry and len(entry[mode]["epochs"]) > keep:
            rows = entry[mode]["epochs"]
            entry[mode]["epochs"] = [r for i, r in enumerate(rows) if i < keep or i == len(rows) - 1
                                     or r["lp_exact"] or r["lp_failures"]]
            entry[mode]["epochs_omitted"] = len(rows) - len(entry[mode]["epochs"])
    if "compare" in entry and isinstance(entry["compare"], list):
        cmp = entry["compare"]
        entry["compare"] = {
            "epochs": len(cmp),
            "max_abs_dV_beliefs": max((r["max_abs_dV_beliefs"] for r in cmp), default=0.0),
            "max_abs_dV_witnesses": max((r["max_abs_dV_witnesses"] for r in cmp), default=0.0),
            "differ": [r for r in cmp if r["vectors_float"] != r["vectors_exact"] or r["max_abs_dV_beliefs"] > 0
                       or r["max_abs_dV_witnesses"] > 0]}
    return entry


def sample_beliefs(S: int, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.vstack([np.eye(S), rng.dirichlet(np.ones(S), size=max(0, n - S))])[:n]


def describe(undecided) -> list:
    """Exact δ − ε and the verdict of each undecided LP (decided again here, from scratch)."""
    out = []
    for u in undecided:
        useful, res = exact_lp.decide(u["alpha"], u["Q"], u["epsilon"], start=u["belief"])
        out.append({"epoch": u["epoch"], "Q": len(u["Q"]), "useful": bool(useful),
                    "delta_minus_epsilon": float(res.delta - Fraction(u["epsilon"])),
                    "certified": exact_lp.check_verdict(u["alpha"], u["Q"], u["epsilon"], useful, res),
                    "pivots": res.pivots, "start": res.start, "seconds_in_vi": u["seconds"],
                    "witness": res.belief_array()})
    return out


def write_fixture(path: Path, undecided, keep: int) -> None:
    arrays = {}
    for i, u in enumerate(undecided):
        a, Q = u["alpha"], u["Q"]
        _, res = exact_lp.decide(a, Q, u["epsilon"], start=u["belief"])
        slack = (a - Q) @ res.belief_array()
        idx = np.union1d(np.argsort(slack, kind="stable")[:keep], [k for k, x in enumerate(res.lam) if x])
        arrays[f"alpha_{i}"], arrays[f"Q_{i}"] = a, Q[idx]
        arrays[f"epsilon_{i}"] = np.array(u["epsilon"])
        arrays[f"epoch_{i}"] = np.array(u["epoch"])
    arrays["count"] = np.array(len(undecided))
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    print(f"wrote {path} ({path.stat().st_size} bytes)", file=sys.stderr)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", nargs="+", required=True)
    p.add_argument("--horizon", type=int, default=18)
    p.add_argument("--budget", type=float, default=float("inf"), help="stop a mode after the epoch past this")
    p.add_argument("--epsilon", type=float, default=prune.DEFAULT_EPSILON)
    p.add_argument("--modes", nargs="+", default=["float", "exact"], choices=["float", "exact"])
    p.add_argument("--beliefs", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--fixture", type=Path)
    p.add_argument("--fixture-keep", type=int, default=16)
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "exact_lp_ties.json")
    args = p.parse_args(argv)
    report = {"horizon": args.horizon, "budget_s": args.budget, "epsilon": args.epsilon, "seed": args.seed,
              "models": {}}
    for k, path in enumerate(args.models):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = load_model(path)
        entry, vals, und = {}, {}, {}
        for mode in args.modes:
            rows, vals[mode], und[mode] = run(model, mode, args.horizon, args.budget, args.epsilon)
            entry[mode] = {"epochs": rows, "undecided": describe(und[mode])}
            last = rows[-1]
            print(f"{Path(path).name:32s} {mode:5s} H={last['t']:4d} vectors={last['vectors']:6d} "
                  f"time={last['total_s']:8.1f}s lp_failures={sum(r['lp_failures'] for r in rows)} "
                  f"lp_exact={sum(r['lp_exact'] for r in rows)} "
                  f"({sum(r['lp_exact_s'] for r in rows):.3f}s)", flush=True)
            for u in entry[mode]["undecided"]:
                print(f"    epoch {u['epoch']:3d} |Q|={u['Q']:5d} {'useful' if u['useful'] else 'dominated':9s} "
                      f"δ−ε={u['delta_minus_epsilon']:+.3e} certified={u['certified']} pivots={u['pivots']} "
                      f"({u['start']}) {u['seconds_in_vi']:.3f}s", flush=True)
        if len(vals) == 2:
            S = next(iter(vals["float"].values())).shape[1]
            B = sample_beliefs(S, args.beliefs, args.seed)
            W = [u["witness"] for u in entry["exact"]["undecided"] + entry["float"]["undecided"]
                 if not u["useful"]]
            cmp = []
            for t in sorted(set(vals["float"]) & set(vals["exact"])):
                Vf, Ve = vals["float"][t], vals["exact"][t]
                d = float(np.abs((B @ Vf.T).max(axis=1) - (B @ Ve.T).max(axis=1)).max())
                dw = float(np.abs((np.array(W) @ Vf.T).max(axis=1) - (np.array(W) @ Ve.T).max(axis=1)).max()) \
                    if W else 0.0
                cmp.append({"t": t, "vectors_float": len(Vf), "vectors_exact": len(Ve),
                            "max_abs_dV_beliefs": d, "max_abs_dV_witnesses": dw})
                if len(Vf) != len(Ve) or d > 0 or dw > 0:
                    print(f"    t={t:3d} vectors float/exact {len(Vf)}/{len(Ve)}  max|ΔV| beliefs {d:.2e} "
                          f"witnesses {dw:.2e}", flush=True)
            entry["compare"] = cmp
        for mode in entry:
            if mode in ("float", "exact"):
                for u in entry[mode]["undecided"]:
                    u["witness"] = [float(x) for x in u["witness"]]
        report["models"][Path(path).name] = trim(entry)
        if args.fixture is not None and k == 0 and "float" in und:
            write_fixture(args.fixture, und["float"], args.fixture_keep)
    write_json(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
