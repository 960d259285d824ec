"""Record every output of a grid of PBVI solves, or compare two recordings bit for bit.

A change to the solve's plumbing (belief expansion, pruning, back-projection, result assembly)
must leave seeded results unchanged: the same belief set, vectors, actions, values and counters.
Record the grid on the code before the change and after it, then compare::

    PYTHONPATH=/path/to/old/checkout python benchmarks/pbvi_reproducible.py record before.pkl
    python benchmarks/pbvi_reproducible.py record after.pkl
    python benchmarks/pbvi_reproducible.py compare before.pkl after.pkl

``compare`` prints each differing solve and output and exits 1 if any differs (arrays are compared
as bytes: -0.0 and 0.0 differ, NaNs at the same place agree). Timings are not recorded.
``--quick`` drops the exhaustive solves of ring (20, 4) (about 6 s each).
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def _models():
    from apverify.model import ActivePerceptionPOMDP
    from apverify.problems import random_active_perception, ring_tracking, xor_sensors

    def moving(seed, S, N, M, budget):
        rng = np.random.default_rng(seed)
        T = rng.dirichlet(np.ones(S), size=(M, S))
        sensors = [rng.dirichlet(np.ones(2), size=S) for _ in range(N)]
        return ActivePerceptionPOMDP(T, sensors, budget=budget, discount=0.9)

    out = {f"ring-{n}-{k}-fp{fp}": (lambda n=n, k=k, fp=fp: ring_tracking(n, k, false_positive=fp))
           for n, k in ((5, 2), (11, 3), (20, 4)) for fp in (0.0, 0.05)}
    out["ring-8-3-exactly"] = lambda: ring_tracking(8, 3, mode="exactly")
    out["ring-9-2-p1"] = lambda: ring_tracking(9, 2, p=1.0, stay=0.5)
    out["random-4-3-2-r3"] = lambda: random_active_perception(states=4, sensors=3, k=2, readings=3, seed=3)
    out["random-10-8-3-r3"] = lambda: random_active_perception(states=10, sensors=8, k=3, readings=3, seed=1)
    out["moving-4-3-2"] = lambda: moving(1, 4, 3, 2, 2)
    out["moving-8-6-3"] = lambda: moving(5, 8, 6, 3, 2)
    out["xor-4"] = lambda: xor_sensors(states=4, k=2, noise=0.1, stay=0.8)
    tiger = Path("/work/shared/peer-models/tiger.95.POMDP")
    if tiger.exists():
        from apverify.formats.cassandra import read_pomdp
        out["tiger"] = lambda: read_pomdp(tiger)
    return out


def _configs(name, quick):
    """(label, PBVISolver keywords) for one model."""
    pomdp = name == "tiger"
    base = dict(horizon=4, beliefs=200, tangents=None if pomdp else "per-state:3", seed=0)
    maxs = ["exhaustive"] if pomdp else ["exhaustive", "greedy", "lazy"]
    out = []
    for mx in maxs:
        if mx == "exhaustive" and quick and name.startswith("ring-20"):
            continue
        out.append((f"{mx}", dict(base, maximizer=mx)))
    small = name.startswith(("ring-5", "ring-11", "random", "moving", "xor", "tiger", "ring-8", "ring-9"))
    if small or name.startswith("ring-20"):
        mx = "lazy" if not pomdp else "exhaustive"
        for prune in ("belief", "none"):
            out.append((f"{mx}-prune-{prune}", dict(base, maximizer=mx, prune=prune)))
        out.append((f"{mx}-seed7-b50-h2", dict(base, maximizer=mx, seed=7, beliefs=50, horizon=2)))
        out.append((f"{mx}-h1", dict(base, maximizer=mx, horizon=1)))
        out.append((f"{mx}-simulate", dict(base, maximizer=mx, expansion="simulate", beliefs=60, horizon=3)))
        if not pomdp:
            out.append((f"{mx}-tangents1", dict(base, maximizer=mx, tangents="per-state:1")))
            out.append((f"{mx}-naive", dict(base, maximizer=mx, decomposed=False, horizon=3)))
            out.append((f"{mx}-dense", dict(base, maximizer=mx, sparse=False, horizon=3)))
            out.append(("greedy-tangents2-seed3", dict(base, maximizer="greedy", tangents="per-state:2", seed=3)))
        if small:
            out.append(("exhaustive-b30-seed11", dict(base, maximizer="exhaustive", beliefs=30, seed=11)))
    return out


def _record_one(model, kw):
    from solvers.pbvi import PBVISolver

    r = PBVISolver(**kw).solve(model)
    rec = {"B": r.tables["V"].beliefs, "values": r.tables["V"].values, "params": r.params,
           "seed": r.seed, "solver": r.solver,
           "policies": [(p.vectors, list(p.actions), p.horizon) for p in r.policies]}
    st = dict(r.stats)
    st["backups"] = [{k: v for k, v in b.items() if not k.startswith("time")} for b in st["backups"]]
    rec["stats"] = {k: v for k, v in st.items() if not k.startswith("time")}
    if "reward_vectors" in r.tables:
        rec["reward_vectors"] = r.tables["reward_vectors"].vectors
    return rec


def record(path, quick):
    models = _models()
    out = {}
    for name, make in models.items():
        m = make()
        for label, kw in _configs(name, quick):
            out[(name, label)] = _record_one(m, kw)
            print(f"{name:20s} {label}", file=sys.stderr)
    Path(path).write_bytes(pickle.dumps(out))


def _diff(a, b, where, out):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        if a.shape != b.shape or a.dtype != b.dtype or a.tobytes() != b.tobytes():
            d = (float(np.nanmax(np.abs(a.astype(float) - b.astype(float))))
                 if a.shape == b.shape and a.dtype.kind in "fiub" and b.dtype.kind in "fiub" else None)
            out.append(f"{where}: arrays differ (shapes {a.shape}/{b.shape}, max |diff| {d})")
        return
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if k not in a or k not in b:
                out.append(f"{where}.{k}: only in {'after' if k not in a else 'before'}")
            else:
                _diff(a[k], b[k], f"{where}.{k}", out)
        return
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            out.append(f"{where}: lengths {len(a)} / {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _diff(x, y, f"{where}[{i}]", out)
        return
    if isinstance(a, float) and isinstance(b, float):
        if not (a == b or (a != a and b != b)) or np.signbit(a) != np.signbit(b):
            out.append(f"{where}: {a!r} / {b!r}")
        return
    if a != b:
        out.append(f"{where}: {a!r} / {b!r}")


def compare(p1, p2) -> int:
    a, b = pickle.loads(Path(p1).read_bytes()), pickle.loads(Path(p2).read_bytes())
    bad = 0
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            print(f"{key}: only in {'after' if key not in a else 'before'}")
            continue
        out = []
        _diff(a[key], b[key], "", out)
        if out:
            bad += 1
            print(f"{key}: {len(out)} differences")
            for line in out[:8]:
                print("   ", line)
    print(f"{len(set(a) & set(b))} solves compared, {bad} differ")
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out")
    r.add_argument("--quick", action="store_true")
    c = sub.add_parser("compare")
    c.add_argument("before")
    c.add_argument("after")
    args = ap.parse_args(argv)
    if args.cmd == "record":
        record(args.out, args.quick)
        return 0
    return compare(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
