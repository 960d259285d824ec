"""A/B timing of the exact belief-tree engine: this checkout's ``solvers/tree.py`` against a git revision's.

The revision's ``solvers/tree.py`` and ``solvers/_tree_core.py`` (and, for the framework cases, its
``apverify/evaluation.py`` where it has one — the second exact engine before issue 13) are loaded
next to this checkout's, renamed, and both compute the same values on the same instances,
interleaved (ABBA), each the minimum of ``--repeats`` runs (one BLAS thread), so that a shared machine's
drift hits both alike. Values are compared (largest absolute difference). Prints a table; writes JSON.

    python benchmarks/tree.py --base dae0b92
    python benchmarks/tree.py --base HEAD~1 --repeats 3 --out benchmarks/results/tree.json

Cases (``--cases``, comma-separated; default all):

* ``optimal:N:K:h``, ``greedy:N:K:h`` — V*_h / V^G_h at b0 of ``ring:cells=N,k=K`` (entropy ρ, floats);
* ``policy:N:K:h`` — V^π_h of a fixed random linear belief policy (one tree, merged nodes);
* ``qtable:N:K:h`` — the Q*_h table over every subset at b0;
* ``exact:N:K:h`` — V*_h of the rational ring (Fractions) with the unit-vector Γρ;
* ``rho-ir:N:K:h`` — Theorem 1's pair: V*_t, t = 1..h, of the ρPOMDP and of its POMDP-IR (naive
  joint maximisation), rational, the way ``thm1-rho-to-ir`` measures them (the base revision's
  ``apverify.evaluation`` against this checkout's tree).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CASES = ("optimal:5:2:3,greedy:5:2:3,optimal:7:2:2,greedy:7:3:2,policy:6:2:3,qtable:5:2:3,"
                 "exact:4:2:3,rho-ir:4:2:3,rho-ir:5:1:4")


def _args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--base", required=True, help="git revision whose tree engine is the 'before'")
    p.add_argument("--cases", default=DEFAULT_CASES)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=1, help="OpenBLAS threads (default 1)")
    p.add_argument("--out", default=None, help="JSON file (default: none)")
    return p.parse_args(argv)


def _load(rev: str, path: str, alias: str, replace: dict, where: Path):
    shown = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"], capture_output=True, text=True)
    if shown.returncode:
        return None
    src = shown.stdout
    for old, new in replace.items():
        src = src.replace(old, new)
    f = where / f"{alias}.py"
    f.write_text(src)
    spec = importlib.util.spec_from_file_location(alias, f)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[alias] = mod
    spec.loader.exec_module(mod)
    return mod


def load_base(rev: str, where: Path) -> dict:
    """The base revision's tree (and evaluation) modules, renamed so as not to clash."""
    core = _load(rev, "solvers/_tree_core.py", "base_tree_core", {}, where)
    tree = _load(rev, "solvers/tree.py", "base_tree", {"from solvers._tree_core import": "from base_tree_core import"}, where)
    ev = _load(rev, "apverify/evaluation.py", "base_evaluation", {}, where)
    return {"core": core, "tree": tree, "evaluation": ev}


def _ring(N, K):
    from apverify.problems import ring_tracking

    return ring_tracking(cells=N, k=K)


def _exact_ring(N, K):
    """The rational ring with the unit-vector Γρ (``ring:reward=max,exact=1``)."""
    from apverify.problems import ring_tracking

    return ring_tracking(cells=N, k=K, discount=0.9, reward="max", exact=True)


def _linear_policy(model, seed=0):
    acts = model.action_list()
    W = np.random.default_rng(seed).standard_normal((len(acts), model.n_states))
    return lambda b: acts[int(np.argmax(W @ np.asarray(b, float)))]


def make_case(name: str, base: dict):
    """(before, after) zero-argument callables returning comparable values, or None if unsupported."""
    import solvers.tree as new

    kind, *nums = name.split(":")
    N, K, h = (int(x) for x in nums)
    old = base["tree"]
    if kind in ("optimal", "greedy"):
        m = _ring(N, K)
        return (lambda: old.values(m, None, h, kind)[0]), (lambda: new.values(m, None, h, kind)[0])
    if kind == "policy":
        m = _ring(N, K)
        pol = _linear_policy(m)
        return (lambda: old.values(m, None, h, "policy", pol)[0]), (lambda: new.values(m, None, h, "policy", pol)[0])
    if kind == "qtable":
        m = _ring(N, K)
        return (lambda: np.nansum(old.q_table(m, None, h).values)), (lambda: np.nansum(new.q_table(m, None, h).values))
    if kind == "exact":
        m = _exact_ring(N, K)
        return (lambda: old.values(m, None, h, "optimal")[0]), (lambda: new.values(m, None, h, "optimal")[0])
    if kind == "rho-ir":
        from apverify.frameworks import RhoPOMDP
        from apverify.reductions import reduce_rho_to_ir

        m = _exact_ring(N, K)
        rp = RhoPOMDP(m)
        ir = reduce_rho_to_ir(rp)
        hs = list(range(1, h + 1))
        ev = base["evaluation"]
        if ev is None:
            before = lambda: [old_values_by_horizon(old, p, hs, meth) for p, meth in ((rp, None), (ir, "naive"))]  # noqa: E731
        else:
            before = lambda: [sum(ev.optimal_values(rp, hs, max_nodes=10**7)[t][0] for t in hs),  # noqa: E731
                              sum(ev.optimal_values(ir, hs, method="naive", max_nodes=10**7)[t][0] for t in hs)]
        after = lambda: [sum(new.optimal_values(rp, hs, max_nodes=10**7)[t][0] for t in hs),  # noqa: E731
                         sum(new.optimal_values(ir, hs, method="naive", max_nodes=10**7)[t][0] for t in hs)]
        return before, after
    raise SystemExit(f"tree benchmark: unknown case {name!r}")


def old_values_by_horizon(old, problem, hs, method):
    kw = {} if method is None else {"method": method}
    return sum(old.optimal_values(problem, hs, **kw)[t][0] for t in hs)


def _diff(a, b) -> float:
    a, b = np.atleast_1d(np.asarray(a, dtype=object)), np.atleast_1d(np.asarray(b, dtype=object))
    return max(abs(float(x) - float(y)) for x, y in zip(a, b))


def main(args) -> dict:
    from threadpoolctl import threadpool_limits

    rows = []
    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(args.threads):
        base = load_base(args.base, Path(tmp))
        for name in [c.strip() for c in args.cases.split(",") if c.strip()]:
            before, after = make_case(name, base)
            tb, ta = [], []
            vb = va = None
            for i in range(args.repeats):              # interleaved, ABBA order
                for which in ((0, 1) if i % 2 == 0 else (1, 0)):
                    t0 = time.perf_counter()
                    if which == 0:
                        vb = before()
                        tb.append(time.perf_counter() - t0)
                    else:
                        va = after()
                        ta.append(time.perf_counter() - t0)
            rows.append({"case": name, "before_s": min(tb), "after_s": min(ta), "ratio": min(ta) / min(tb),
                         "max_abs_difference": _diff(vb, va)})
            r = rows[-1]
            print(f"{name:16s} before {r['before_s'] * 1e3:10.1f} ms  after {r['after_s'] * 1e3:10.1f} ms  "
                  f"after/before {r['ratio']:5.2f}  |diff| {r['max_abs_difference']:.2g}", flush=True)
    result = {"settings": {"base": args.base, "repeats": args.repeats, "threads": args.threads,
                           "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, "
                                      "2 cores shared with other jobs (noisy: min of interleaved repeats)",
                           "python": platform.python_version(), "numpy": np.__version__},
              "rows": rows}
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main(_args())
