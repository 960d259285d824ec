r"""Why pomdp-solve's α-vector sets are smaller than apverify's, replayed LP by LP.

pomdp-solve (``-method incprune``, its defaults: ``-epsilon 1e-9``, ``-inc_prune normal``,
``-proj_purge``/``-q_purge normal_prune``) decides every vector by one region LP
(``findRegionPoint`` in ``src/region.c``): the vector is kept when lp_solve returns OPTIMAL with
objective and δ variable ≥ ε, and dropped when it returns anything else — INFEASIBLE, and also
FAILURE, which ``LP_solveLP`` (``src/lp-interface.c``) maps to ``LP_INFEASIBLE``. This script
builds an *instrumented copy* of pomdp-solve (outside the repository, under ``--cache``; the
copy's output is byte-identical to the stock binary's when no variable below is set) that

* logs every region LP (``PS_LOG``): epoch, stage (1 projection purge, 2 cross-sum stage z of
  action a, 3 the union's purge), lp_solve's status, whether lp_solve's own 500-iteration cap
  (``SOLVE_LP_MAX_LOOP_COUNT`` in ``src/lp-solve/solve.c``) ended it, its iteration count, the
  objective, the tested vector and, for every LP that did not keep the vector, the list it was
  compared with;
* optionally replaces lp_solve's answer by an independent LP oracle (HiGHS dual simplex through
  scipy, its belief re-evaluated in float64; ``PS_ORACLE=all``: every region LP,
  ``PS_ORACLE=fail``: only the LPs that lp_solve ended with FAILURE) — pomdp-solve's algorithm is
  otherwise unchanged;
* optionally overrides lp_solve's tolerances (``PS_EPSB``, ``PS_EPSD``, ``PS_EPSEL``; defaults
  5.01e-7, 1e-6, 1e-8 from ``lpkit.h``) and the iteration cap (``PS_MAX_LOOP``).

For each model and horizon it reports: the vector counts per epoch of apverify
(:class:`solvers.exact_vi.ExactVISolver`, ``terminal="zero"``, ε = 1e-9) and of pomdp-solve
stock, with the oracle on failures only and with the oracle everywhere; the vectors in one
final set and not the other, each with a witness belief, its margin over the other set (floats,
then exactly in Fractions of the same floats) and the exact value V_H there from
:mod:`solvers.tree` (when the tree is small enough); and the audit of pomdp-solve's LPs: each
dropped vector's exact δ against the list it was compared with (an LP by scipy, independent of
:mod:`solvers.prune`), classified by lp_solve's status.

Prints a table and writes JSON (default ``benchmarks/results/pomdp_solve_sets.json``)::

    python benchmarks/pomdp_solve_sets.py --source /work/cache/pomdp-solve-src \
        --cases tiger.95:10 4x3.95:8 shuttle.95:8 aloha-10max:3

pomdp-solve is a peer, never a dependency (see ``benchmarks/pomdp_solve.py`` for the timing
comparison).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")      # before numpy is imported
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from fractions import Fraction  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from _common import machine, write_json  # noqa: E402
from pomdp_solve import default_cache, read_alpha  # noqa: E402

EPSILON = 1e-9                       # pomdp-solve's -epsilon default and apverify's ε
EPOCH_RE = re.compile(r"(\d+) vectors in [0-9.]+ secs")     # one per epoch, after any warning

# --------------------------------------------------------------------------------------------
# The instrumentation: (file under src/, anchor, replacement). Each anchor must occur once.
# --------------------------------------------------------------------------------------------
_SOLVE_C = [
    ("#define SOLVE_LP_MAX_LOOP_COUNT   500\n",
     "#include <stdlib.h>\n"
     "static unsigned int psMaxLoop(void) { static unsigned int v = 0; if (!v) { const char *e = "
     "getenv(\"PS_MAX_LOOP\"); v = e ? (unsigned int) atol(e) : 500; } return v; }\n"
     "#define SOLVE_LP_MAX_LOOP_COUNT   psMaxLoop()\nint gPsFailKind = 0;\n"),
    ("  gSolveLpLoopCount = 0;\n  while(Status == RUNNING)",
     "  gSolveLpLoopCount = 0; gPsFailKind = 0;\n  while(Status == RUNNING)"),
    ("        Status = FAILURE;\n        break;\n      } /* If maximum loop count reached */",
     "        Status = FAILURE; gPsFailKind = 1;\n        break;\n      } /* If maximum loop count reached */"),
    ("                   gLpSolveInstabilityCount++;\n                   Doiter = FALSE;\n"
     "                   Status = FAILURE;",
     "                   gLpSolveInstabilityCount++;\n                   Doiter = FALSE;\n"
     "                   Status = FAILURE; gPsFailKind = 2;"),
    ("            gLpSolveInstabilityCount++;\n            Status = FAILURE;\n",
     "            gLpSolveInstabilityCount++;\n            Status = FAILURE; gPsFailKind = 3;\n"),
]
_LP_INTERFACE_C = [
    ("  newlp->epsb = DEF_EPSB;", "  newlp->epsb = getenv(\"PS_EPSB\") ? atof(getenv(\"PS_EPSB\")) : DEF_EPSB;"),
    ("  newlp->epsel = DEF_EPSEL;", "  newlp->epsel = getenv(\"PS_EPSEL\") ? atof(getenv(\"PS_EPSEL\")) : DEF_EPSEL;"),
    ("  newlp->epsd = DEF_EPSD;", "  newlp->epsd = getenv(\"PS_EPSD\") ? atof(getenv(\"PS_EPSD\")) : DEF_EPSD;"),
    ("   status = LP_getSolution( lp );\n",
     "   status = LP_getSolution( lp );\n   { extern int gPsLastStat; gPsLastStat = lp->lpstat; }\n"),
    ("int \nLP_solveLP( LP lp, SolutionStats stat ) \n",
     "#include <stdlib.h>\nint gPsLastStat = 0;\nint \nLP_solveLP( LP lp, SolutionStats stat ) \n"),
]
_POMDP_SOLVE_C = [
    ("AlphaList \nimproveByQ( AlphaList **projection,",
     "int gPsStage = 0, gPsA = -1, gPsZ = -1; PomdpSolveParams gPsParam = NULL;\n"
     "AlphaList \nimproveByQ( AlphaList **projection,"),
    ("  new_list = newAlphaList();\n  \n  for( a = 0; a < gNumActions; a++ ) {\n",
     "  new_list = newAlphaList();\n  gPsParam = param;\n  for( a = 0; a < gNumActions; a++ ) {\n"
     "    gPsStage = 2; gPsA = a;\n"),
    ("  startContext( param->stat, Context_Q_a_merge );\n  purgeAlphaList( new_list, ",
     "  startContext( param->stat, Context_Q_a_merge );\n  gPsStage = 3; gPsA = -1; gPsZ = -1;\n"
     "  purgeAlphaList( new_list, "),
]
_INC_PRUNE_C = [
    ("   for( z = 1; z < gNumObservations; z++) {\n",
     "   for( z = 1; z < gNumObservations; z++) {\n     { extern int gPsZ; gPsZ = z; }\n"),
]
_PARSIMONIOUS_C = [
    ("  for ( a = 0; a < gNumActions; a++ ) \n    for ( z = 0; z < gNumObservations; z++ )\n",
     "  { extern int gPsStage; gPsStage = 1; }\n"
     "  for ( a = 0; a < gNumActions; a++ ) \n    for ( z = 0; z < gNumObservations; z++ )\n"),
]
_PS_SOLVE = r"""
/* apverify instrumentation: lp_solve, then optionally an external LP oracle; logging. */
static int psSolve( LP lp, double *alpha, AlphaList list, PomdpSolveParams param ) {
  extern unsigned int gSolveLpLoopCount; extern int gPsFailKind, gPsLastStat;
  extern int gPsStage, gPsA, gPsZ; extern PomdpSolveParams gPsParam;
  static FILE *log = NULL, *oq = NULL, *orr = NULL;
  const char *lg = getenv("PS_LOG"), *om = getenv("PS_ORACLE");
  int st = LP_solveLP( lp, param->stat ), i, ost, fk = gPsFailKind, loops = gSolveLpLoopCount, lst = gPsLastStat;
  int oracle = 0; double oobj; AlphaList n;
  if ( om && ( om[0] == 'a' || fk != 0 )) {
    if ( !oq ) { oq = fopen( getenv("PS_ORACLE_REQ"), "w" ); orr = fopen( getenv("PS_ORACLE_RESP"), "r" ); }
    fprintf( oq, "%d %d\n", list->length, gNumStates );
    for ( i = 0; i < gNumStates; i++ ) fprintf( oq, "%.17g ", alpha[i] );
    fprintf( oq, "\n" );
    for ( n = list->head; n != NULL; n = n->next ) {
      for ( i = 0; i < gNumStates; i++ ) fprintf( oq, "%.17g ", n->alpha[i] );
      fprintf( oq, "\n" ); }
    fflush( oq );
    if ( fscanf( orr, "%d %lf", &ost, &oobj ) != 2 ) Abort( "LP oracle: no answer" );
    for ( i = 0; i < gNumStates; i++ )
      if ( fscanf( orr, "%lf", &lp->x[i] ) != 1 ) Abort( "LP oracle: no belief" );
    if ( ost ) { st = LP_OPTIMAL; lp->objval = oobj; lp->x[gNumStates] = oobj; }
    else st = LP_INFEASIBLE;
    oracle = 1;
  }
  if ( lg ) {
    int kept = ( st == LP_OPTIMAL ) && !( lp->objval < param->epsilon ) && !( lp->x[gNumStates] < param->epsilon );
    if ( !log ) log = fopen( lg, "w" );
    fprintf( log, "S %d %d %d %d %d %d %d %d %d %d %d %.17g", gPsParam ? gPsParam->cur_epoch : -1, gPsStage,
             gPsA, gPsZ, st, lst, fk, loops, list->length, oracle, kept, st == LP_OPTIMAL ? lp->objval : 0.0 );
    for ( i = 0; i < gNumStates; i++ ) fprintf( log, " %.17g", alpha[i] );
    fprintf( log, "\n" );
    if ( !kept )
      for ( n = list->head; n != NULL; n = n->next ) {
        fprintf( log, "L" );
        for ( i = 0; i < gNumStates; i++ ) fprintf( log, " %.17g", n->alpha[i] );
        fprintf( log, "\n" ); }
    fflush( log );
  }
  return st;
}
"""
_REGION_C = [
    ("int \nfindRegionPoint( double *alpha, AlphaList list, ", _PS_SOLVE + "int \nfindRegionPoint( double *alpha, AlphaList list, "),
    ("  switch ( LP_solveLP( lp, param->stat )) {", "  switch ( psSolve( lp, alpha, list, param )) {"),
]
EDITS = {"lp-solve/solve.c": _SOLVE_C, "lp-interface.c": _LP_INTERFACE_C, "pomdp-solve.c": _POMDP_SOLVE_C,
         "inc-prune.c": _INC_PRUNE_C, "parsimonious.c": _PARSIMONIOUS_C, "region.c": _REGION_C}


def instrument(source: Path, cache: Path) -> Path:
    """Copy ``source`` (a pomdp-solve tree) to ``cache/instrumented``, apply :data:`EDITS` and
    build it; returns the binary. Idempotent (a built copy is reused)."""
    dest = cache / "instrumented"
    binary = dest / "src" / "pomdp-solve"
    stamp = dest / ".apverify-instrumented"
    if binary.exists() and stamp.exists():
        return binary
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(source, dest, symlinks=True)
    for rel, edits in EDITS.items():
        path = dest / "src" / rel
        text = path.read_text(errors="surrogateescape")
        for anchor, new in edits:
            if text.count(anchor) != 1:
                raise RuntimeError(f"instrumentation anchor not found once in {rel}: {anchor[:60]!r}")
            text = text.replace(anchor, new)
        path.write_text(text, errors="surrogateescape")
    cmd = "make > make.log 2>&1" if (dest / "Makefile").exists() else "./configure > configure.log 2>&1 && make > make.log 2>&1"
    subprocess.run(["sh", "-c", cmd], cwd=dest, check=True)
    stamp.write_text("instrumented by benchmarks/pomdp_solve_sets.py\n")
    return binary


# --------------------------------------------------------------------------------------------
# The independent LP (scipy's HiGHS, not solvers.prune) and exact arithmetic
# --------------------------------------------------------------------------------------------
def region_delta(alpha, Q) -> tuple[float, np.ndarray]:
    """δ(α, Q) = max_{b ∈ Δ} min_{q ∈ Q} b·(α − q) by scipy's HiGHS dual simplex, re-evaluated in
    float64 at its belief: (δ, b)."""
    from scipy.optimize import linprog
    alpha = np.asarray(alpha, float)
    Q = np.asarray(Q, float).reshape(-1, alpha.size)
    S = alpha.size
    A = np.hstack([-(alpha[None] - Q), np.ones((len(Q), 1))])
    res = linprog(np.r_[np.zeros(S), -1.0], A_ub=A, b_ub=np.zeros(len(Q)), A_eq=np.r_[np.ones(S), 0.0][None],
                  b_eq=[1.0], bounds=[(0, None)] * S + [(None, None)], method="highs-ds",
                  options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
    if res.status != 0:
        raise RuntimeError(f"region LP: {res.message}")
    b = np.clip(res.x[:S], 0.0, None)
    b = b / b.sum()
    return float((b @ (alpha[None] - Q).T).min()), b


def exact_margin(alpha, others, b) -> Fraction:
    """min_{β ∈ others} b·(α − β) in exact arithmetic on the given floats (b normalised exactly)."""
    fb = [Fraction(float(x)) for x in b]
    tot = sum(fb)
    fb = [x / tot for x in fb]
    fa = [Fraction(float(x)) for x in alpha]
    best = None
    for beta in np.asarray(others, float).reshape(-1, len(fa)):
        v = sum(p * (a - Fraction(float(q))) for p, a, q in zip(fb, fa, beta))
        best = v if best is None or v < best else best
    return best


def set_difference(A, B, tol: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """(indices of A with no vector of B within ``tol`` in max-norm, the same for B against A)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    if len(A) == 0 or len(B) == 0:
        return np.arange(len(A)), np.arange(len(B))
    d = np.abs(A[:, None, :] - B[None, :, :]).max(axis=2)
    return np.flatnonzero(d.min(axis=1) > tol), np.flatnonzero(d.min(axis=0) > tol)


def oracle_serve(req: str, resp: str) -> int:
    """The LP oracle process: answers each request ``L S / α / L rows`` of the instrumented
    pomdp-solve with ``kept δ b_1 … b_S`` (kept = δ ≥ 0, pomdp-solve's LP has δ ≥ 0)."""
    fin = os.fdopen(os.open(req, os.O_RDWR))              # O_RDWR: opening a FIFO does not block
    fout = os.fdopen(os.open(resp, os.O_RDWR), "w")
    while True:
        head = fin.readline()
        if not head:
            return 0
        L, S = map(int, head.split())
        alpha = np.array(fin.readline().split(), float)
        Q = np.array([fin.readline().split() for _ in range(L)], float).reshape(L, S)
        d, b = region_delta(alpha, Q)
        fout.write(f"{int(d >= 0)} {d:.17g} " + " ".join(f"{x:.17g}" for x in b) + "\n")
        fout.flush()


# --------------------------------------------------------------------------------------------
# Running pomdp-solve and apverify
# --------------------------------------------------------------------------------------------
def run_pomdp_solve(binary: Path, model: Path, H: int, workdir: Path, tag: str, env=None, oracle=None) -> dict:
    """One run; ``oracle`` in {None, "fail", "all"}. Returns vectors, epoch counts, instability."""
    workdir.mkdir(parents=True, exist_ok=True)
    e = dict(os.environ, **(env or {}))
    proc_oracle = None
    if oracle:
        fifo = Path(tempfile.mkdtemp(dir=workdir))
        req, resp = fifo / "req", fifo / "resp"
        os.mkfifo(req)
        os.mkfifo(resp)
        proc_oracle = subprocess.Popen([sys.executable, __file__, "--oracle", str(req), str(resp)])
        e.update(PS_ORACLE=oracle, PS_ORACLE_REQ=str(req), PS_ORACLE_RESP=str(resp))
    prefix = workdir / tag
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([str(binary), "-pomdp", str(model), "-horizon", str(H), "-method", "incprune",
                               "-o", str(prefix)], capture_output=True, text=True, cwd=workdir, env=e)
    finally:
        if proc_oracle is not None:
            proc_oracle.kill()
            proc_oracle.wait()
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"pomdp-solve failed ({tag}): {proc.stderr[-400:]}")
    out = proc.stdout
    epochs = [int(n) for n in EPOCH_RE.findall(out)]
    inst = re.search(r"reported (\d+) LPs with numerical instability", out + proc.stderr)
    S = _n_states(model)
    return {"vectors": read_alpha(prefix.with_suffix(".alpha"), S), "epochs": epochs, "wall_s": wall,
            "instability_count": int(inst.group(1)) if inst else 0}


def _n_states(model: Path) -> int:
    from apverify.io import load_model
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_model(model).n_states


def run_apverify(model_path: Path, H: int, epsilon: float = EPSILON) -> dict:
    from apverify.io import load_model
    from solvers.exact_vi import ExactVISolver
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                      # aloha's rows are kept as written
        model = load_model(model_path)
    t0 = time.perf_counter()
    epochs, G = [], None
    for t, pol, _ in ExactVISolver(H, terminal="zero", epsilon=epsilon).iterate(model):
        if t:
            epochs.append(len(pol))
        G = pol.vectors
    return {"vectors": np.asarray(G, float), "epochs": epochs, "time_s": time.perf_counter() - t0, "model": model}


# --------------------------------------------------------------------------------------------
# The LP audit
# --------------------------------------------------------------------------------------------
def parse_lp_log(path: Path):
    """Records of the instrumented log: dicts with epoch, stage, a, z, status (pomdp-solve's LP_*
    code: 0 optimal, 1 infeasible), lpstat (lp_solve's: 0 OPTIMAL, 2 INFEASIBLE, 3 UNBOUNDED,
    4 FAILURE), fail (1 iteration cap, 2 zero pivot, 3 inversion), loops, length, oracle,
    kept, objective, alpha and (for a vector not kept) the list."""
    recs, cur = [], None
    with open(path) as f:
        for line in f:
            if line.startswith("S "):
                t = line.split()
                ep, stage, a, z, st, lst, fk, loops, ln, orc, kept = map(int, t[1:12])
                cur = {"epoch": ep, "stage": stage, "a": a, "z": z, "status": st, "lpstat": lst, "fail": fk,
                       "loops": loops, "length": ln, "oracle": orc, "kept": bool(kept), "objective": float(t[12]),
                       "alpha": np.array(t[13:], float), "list": []}
                recs.append(cur)
            elif line.startswith("L") and cur is not None:
                cur["list"].append(np.array(line.split()[1:], float))
    return recs


def audit(recs, epsilon: float = EPSILON) -> dict:
    """Exact δ of every vector pomdp-solve dropped, against the list it was compared with; the
    drops of useful vectors (δ > ε), by cause: lp_solve's iteration cap, another FAILURE, or
    an OPTIMAL answer whose objective is below ε."""
    kinds = {"kept": 0, "dropped_correctly": 0, "dropped_iteration_cap": [], "dropped_other_failure": [],
             "dropped_optimal_below_epsilon": []}
    kept_obj = []
    for r in recs:
        if r["kept"]:
            kinds["kept"] += 1
            kept_obj.append(r["objective"])
            continue
        d, b = region_delta(r["alpha"], np.array(r["list"]))
        if not d > epsilon:
            kinds["dropped_correctly"] += 1
            continue
        item = {"epoch": r["epoch"], "stage": r["stage"], "a": r["a"], "z": r["z"], "lpstat": r["lpstat"],
                "iterations": r["loops"], "list_length": r["length"], "lp_solve_objective": r["objective"],
                "exact_delta": d, "witness": b.tolist()}
        if r["fail"] == 1:
            kinds["dropped_iteration_cap"].append(item)
        elif r["lpstat"] != 0:
            kinds["dropped_other_failure"].append(item)
        else:
            kinds["dropped_optimal_below_epsilon"].append(item)
    tol = [x["exact_delta"] for x in kinds["dropped_optimal_below_epsilon"]]
    kinds["smallest_kept_objective"] = float(min(kept_obj)) if kept_obj else None
    kinds["kept_objectives_below_largest_tolerance_drop"] = int(sum(o < max(tol) for o in kept_obj)) if tol else 0
    kinds["iterations_max_kept"] = int(max((r["loops"] for r in recs if r["kept"]), default=0))
    return kinds


# --------------------------------------------------------------------------------------------
def witness_rows(G_from, G_other, idx, model, H, tree_max_nodes: int) -> list[dict]:
    """For each vector G_from[i], i in idx: a belief where it beats G_other most, its margin
    there (float and exact), and V_H from the tree (None when the tree is too large)."""
    from solvers import tree
    rows, tree_ok = [], True
    for i in idx:
        alpha = G_from[i]
        d, b = region_delta(alpha, G_other)
        exact = exact_margin(alpha, G_other, b)
        row = {"vector": alpha.tolist(), "witness": b.tolist(), "margin": d, "margin_exact": str(exact),
               "margin_exact_float": float(exact), "value_this_set": float((G_from @ b).max()),
               "value_other_set": float((G_other @ b).max())}
        row["tree_value"] = None
        if tree_ok:
            try:
                row["tree_value"] = float(tree.optimal_value(model, b, t=H, terminal="zero", max_nodes=tree_max_nodes))
            except Exception as exc:                # TreeTooLarge: not tried again for this set
                row["tree_error"] = type(exc).__name__
                tree_ok = False
        rows.append(row)
    return rows


def epsilon_sweep(model_path: Path, H: int, epsilons) -> list[dict]:
    """apverify's count at H for each ε (is pomdp-solve's count that of some ε?)."""
    return [{"epsilon": e, "vectors": len(run_apverify(model_path, H, e)["vectors"])} for e in epsilons]


def compare_case(binary: Path, model_path: Path, H: int, args, workdir: Path) -> dict:
    ap = run_apverify(model_path, H)
    G = ap["vectors"]
    log = workdir / f"{model_path.stem}.H{H}.lplog"
    stock = run_pomdp_solve(binary, model_path, H, workdir, "stock", env={"PS_LOG": str(log)})
    fail = run_pomdp_solve(binary, model_path, H, workdir, "oracle-fail", oracle="fail")
    full = run_pomdp_solve(binary, model_path, H, workdir, "oracle-all", oracle="all")
    variants = {"stock": stock, "oracle_on_failures": fail, "oracle_everywhere": full}
    if args.tight:
        variants["tight_tolerances"] = run_pomdp_solve(binary, model_path, H, workdir, "tight",
                                                       env={"PS_EPSB": "1e-11", "PS_EPSD": "1e-11", "PS_EPSEL": "1e-12"})
    row = {"model": model_path.name, "H": H, "apverify": {"epochs": ap["epochs"], "time_s": ap["time_s"]}}
    for name, res in variants.items():
        only_ap, only_ps = set_difference(G, res["vectors"])
        row[name] = {"epochs": res["epochs"], "vectors": len(res["vectors"]), "only_apverify": len(only_ap),
                     "only_pomdp_solve": len(only_ps), "instability_count": res["instability_count"],
                     "wall_s": res["wall_s"]}
    only_ap, only_ps = set_difference(G, stock["vectors"])
    row["only_apverify_vectors"] = witness_rows(G, stock["vectors"], only_ap, ap["model"], H, args.tree_max_nodes)
    row["only_pomdp_solve_vectors"] = witness_rows(stock["vectors"], G, only_ps, ap["model"], H, args.tree_max_nodes)
    row["lp_audit"] = audit(parse_lp_log(log))
    if args.epsilon_sweep:
        row["epsilon_sweep"] = epsilon_sweep(model_path, H, args.epsilon_sweep)
    if not args.keep_logs:
        log.unlink()
    return row


#: Vectors and LPs listed per case in the JSON (all are counted; the table prints all).
MAX_LISTED = 20


def trimmed(row: dict, n: int = MAX_LISTED) -> dict:
    """``row`` with each list of vectors or LPs cut to its first ``n`` (counts kept alongside)."""
    out = dict(row)
    for side in ("only_apverify_vectors", "only_pomdp_solve_vectors"):
        out[side + "_count"] = len(row[side])
        out[side] = row[side][:n]
    a = dict(row["lp_audit"])
    for kind in ("dropped_iteration_cap", "dropped_other_failure", "dropped_optimal_below_epsilon"):
        a[kind + "_count"] = len(a[kind])
        a[kind] = a[kind][:n]
    out["lp_audit"] = a
    return out


def print_row(row: dict) -> None:
    name = f"{row['model']} H={row['H']}"
    print(f"{name:26s} vectors: apverify {row['apverify']['epochs'][-1]:5d} | pomdp-solve stock "
          f"{row['stock']['vectors']:5d}, oracle on failures {row['oracle_on_failures']['vectors']:5d}, "
          f"oracle everywhere {row['oracle_everywhere']['vectors']:5d} "
          f"(sets differ by {row['oracle_everywhere']['only_apverify']}+{row['oracle_everywhere']['only_pomdp_solve']})"
          + (f", tight lp_solve tolerances {row['tight_tolerances']['vectors']}" if "tight_tolerances" in row else ""))
    print(f"{'':26s} per epoch: apverify {row['apverify']['epochs']}")
    print(f"{'':26s}            stock    {row['stock']['epochs']}")
    a = row["lp_audit"]
    print(f"{'':26s} LPs: kept {a['kept']}, dropped correctly {a['dropped_correctly']}; useful vectors dropped: "
          f"{len(a['dropped_iteration_cap'])} at lp_solve's 500-iteration cap, "
          f"{len(a['dropped_other_failure'])} other failures, "
          f"{len(a['dropped_optimal_below_epsilon'])} OPTIMAL with objective < ε")
    for kind in ("dropped_iteration_cap", "dropped_other_failure", "dropped_optimal_below_epsilon"):
        for it in a[kind]:
            print(f"{'':30s}{kind:30s} epoch {it['epoch']} stage {it['stage']} a={it['a']} z={it['z']} "
                  f"|list|={it['list_length']:4d} iterations={it['iterations']:3d} exact δ={it['exact_delta']:.3e}")
    print(f"{'':26s} smallest objective lp_solve kept: {a['smallest_kept_objective'] or float('nan'):.3e}; kept LPs with an "
          f"objective below the largest exact δ it dropped as OPTIMAL: {a['kept_objectives_below_largest_tolerance_drop']}; "
          f"most iterations of a kept LP: {a['iterations_max_kept']}")
    if "epsilon_sweep" in row:
        print(f"{'':26s} apverify's count by ε: " + ", ".join(f"{x['epsilon']:.0e}: {x['vectors']}" for x in row["epsilon_sweep"]))
    for side in ("only_apverify_vectors", "only_pomdp_solve_vectors"):
        for it in row[side]:
            tv = "n/a" if it["tree_value"] is None else f"{it['tree_value']:.12f}"
            print(f"{'':30s}{side:25s} margin {it['margin']:.3e} (exact {it['margin_exact_float']:.3e}) "
                  f"V here {it['value_this_set']:.12f}, other set {it['value_other_set']:.12f}, tree {tv}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", nargs="*", default=["tiger.95:10", "4x3.95:8", "shuttle.95:8", "aloha-10max:3"],
                   help="MODEL:H, MODEL a file name without .POMDP under --models")
    p.add_argument("--models", default=str(ROOT / "tests" / "data" / "peer-models"))
    p.add_argument("--source", help="pomdp-solve source tree to copy and instrument")
    p.add_argument("--cache", default=str(default_cache()))
    p.add_argument("--tight", action="store_true", help="also run with lp_solve's tolerances at 1e-11/1e-12")
    p.add_argument("--tree-max-nodes", type=int, default=2_000_000)
    p.add_argument("--keep-logs", action="store_true")
    p.add_argument("--epsilon-sweep", nargs="*", type=float, default=None, metavar="EPS",
                   help="also apverify's final count at each of these ε")
    p.add_argument("--workdir", help="keep pomdp-solve's outputs here (default: a temporary directory)")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "pomdp_solve_sets.json"))
    p.add_argument("--oracle", nargs=2, metavar=("REQ", "RESP"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.oracle:
        return oracle_serve(*args.oracle)
    cache = Path(args.cache)
    if args.source:
        source = Path(args.source)
    elif (cache / "src-tree" / "configure").exists():
        source = cache / "src-tree"
    else:
        print("pass --source DIR (a pomdp-solve source tree, e.g. the one benchmarks/pomdp_solve.py --build "
              "clones into --cache/src-tree)", file=sys.stderr)
        return 2
    binary = instrument(source, cache)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.workdir) if args.workdir else Path(tmp)
        for case in args.cases:
            name, H = case.rsplit(":", 1)
            path = Path(args.models) / f"{name}.POMDP"
            row = compare_case(binary, path, int(H), args, work / f"{name}.H{H}")
            print_row(row)
            rows.append(row)
    out = {"benchmark": "pomdp_solve_sets", "pomdp_solve": str(binary), "epsilon": EPSILON,
           "max_listed": MAX_LISTED, "cases": [trimmed(r) for r in rows], "machine": machine()}
    write_json(args.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
