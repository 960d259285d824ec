"""apverify's exact value iteration side by side with Cassandra's pomdp-solve (``-method incprune``).

pomdp-solve is a peer, never a dependency: ``--build`` clones its public source
(https://github.com/cassandra/pomdp-solve) into a cache directory outside the repository
(``--cache``, default ``$XDG_CACHE_HOME/apverify/pomdp-solve`` or ``~/.cache/...``) and runs
``./configure && make`` there; ``--source DIR`` builds from an existing source tree instead;
``--pomdp-solve PATH`` uses a built binary. Without any of them the cached binary is used, and the
script exits with a message when there is none.

For each classic file and H = 1..``--horizon`` (stopping a file when either solver needed more
than ``--cap`` seconds at the previous H), interleaved, the minimum of ``--repeats`` runs each:

* apverify: ``ExactVISolver(H, terminal="zero", epsilon=ε).solve(model)`` in this process (solve
  time; the model is read once), one BLAS thread;
* pomdp-solve: ``pomdp-solve -pomdp FILE -horizon H -method incprune -o PREFIX`` (the wall time of
  the process, which is its solve time plus a millisecond of start-up; its default ε = 1e-9);

and it records the time ratio, both vector counts, |ΔV(b0)| and the max-norm distance between the
two value functions on 10,000 beliefs (seeded: corners, then uniform on the simplex). With
``--cli`` it also times the whole process ``apverify value FILE --horizon H --solver
exact-vi --epsilon ε --json`` for the largest H of each file solved within ``--cli-max`` seconds. With
``--reach`` it records the largest H each solver completes within ``--reach-budget`` seconds of solve
time, up to ``--reach-max`` (apverify: the epochs of one ``iterate`` run in a child process, cut at
the budget; pomdp-solve: ``-horizon MAX -time_limit BUDGET``, which also stops when its value has
converged). A file pomdp-solve cannot parse is recorded and skipped.

The values themselves, on every peer model and frozen as a test reference, are
``benchmarks/pomdp_solve_reference.py``'s (``tests/data/pomdp_solve_values.json``).

Prints a table and writes JSON (default ``benchmarks/results/pomdp_solve.json``)::

    python benchmarks/pomdp_solve.py --source /work/cache/pomdp-solve-src --horizon 10 --cap 60 --reach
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
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # benchmarks/_common, also when loaded by path
from _common import write_json  # noqa: E402

from apverify.io import load_model  # noqa: E402
from solvers.exact_vi import ExactVISolver  # noqa: E402
from solvers.prune import DEFAULT_EPSILON  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REPO_URL = "https://github.com/cassandra/pomdp-solve"
EPOCH_RE = re.compile(r"Epoch: (\d+)\.\.\.(\d+) vectors in ([0-9.]+) secs\. \(([0-9.]+) total\)")


def default_cache() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "apverify" / "pomdp-solve"


def build(cache: Path, source: Path | None = None) -> Path:
    """Build pomdp-solve in ``cache`` (from ``source`` or a clone of its repository)."""
    src = cache / "src-tree"
    if not (src / "configure").exists():
        cache.mkdir(parents=True, exist_ok=True)
        if source is not None:
            shutil.copytree(source, src, dirs_exist_ok=True)
        else:
            subprocess.run(["git", "clone", "--depth", "1", REPO_URL, str(src)], check=True)
    binary = src / "src" / "pomdp-solve"
    if not binary.exists():
        subprocess.run(["sh", "-c", "./configure > configure.log 2>&1 && make > make.log 2>&1"], cwd=src, check=True)
    return binary


def find_binary(args) -> Path | None:
    if args.pomdp_solve:
        return Path(args.pomdp_solve)
    if args.build or args.source:
        return build(Path(args.cache), Path(args.source) if args.source else None)
    for cand in (Path(args.cache) / "src-tree" / "src" / "pomdp-solve",
                 Path(args.source or "/nonexistent") / "src" / "pomdp-solve"):
        if cand.exists():
            return cand
    return None


def read_alpha(path: Path, S: int) -> np.ndarray:
    """The vectors of a pomdp-solve ``.alpha`` file (action line, then S numbers, per vector)."""
    tok = path.read_text().split()
    rows, i = [], 0
    while i < len(tok):
        rows.append([float(x) for x in tok[i + 1:i + 1 + S]])
        i += 1 + S
    return np.array(rows).reshape(-1, S)


def run_pomdp_solve(binary: Path, model_path: Path, H: int, workdir: Path, extra=()) -> tuple[float, str, Path]:
    prefix = workdir / "out"
    t0 = time.perf_counter()
    proc = subprocess.run([str(binary), "-pomdp", str(model_path), "-horizon", str(H), "-method", "incprune",
                           "-o", str(prefix), *extra], capture_output=True, text=True, cwd=workdir)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"pomdp-solve failed on {model_path.name} H={H}: {proc.stderr[-500:]}")
    return wall, proc.stdout, prefix.with_suffix(".alpha")


def sample_beliefs(S: int, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.vstack([np.eye(S), rng.dirichlet(np.ones(S), size=max(0, n - S))])[:n]


def compare_model(binary, path: Path, args, workdir: Path) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # aloha's rows: kept as written (FormatWarning)
        model = load_model(path)
    S, b0 = model.n_states, np.asarray(model.initial_belief, float)
    B = sample_beliefs(S, args.beliefs, args.seed)
    rows = []
    for H in range(1, args.horizon + 1):
        if len(rows) >= 2:                       # predicted from the growth of the last two horizons
            last, before = rows[-1], rows[-2]
            growth = max(1.0, last["apverify_s"] / max(before["apverify_s"], 1e-3))
            if last["apverify_s"] * growth > args.cap * 3:
                print(f"{path.name:32s} H={H:2d} skipped: predicted {last['apverify_s'] * growth:.0f} s "
                      f"(x{growth:.1f} growth) > 3 x cap", flush=True)
                rows.append({"H": H, "skipped": True, "predicted_s": last["apverify_s"] * growth})
                break
        ours_t, theirs_t = [], []
        res = alpha = None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = ExactVISolver(H, terminal="zero", epsilon=args.epsilon).solve(model)
            ours_t.append(time.perf_counter() - t0)
            wall, out, alpha_path = run_pomdp_solve(binary, path, H, workdir)
            theirs_t.append(wall)
            alpha = read_alpha(alpha_path, S)
            if min(ours_t) > args.cap or min(theirs_t) > args.cap:
                break
        G = res.policies[H].vectors
        v_ours, v_theirs = float((G @ b0).max()), float((alpha @ b0).max())
        dist = float(np.abs((B @ G.T).max(axis=1) - (B @ alpha.T).max(axis=1)).max())
        row = {"H": H, "apverify_s": min(ours_t), "pomdp_solve_s": min(theirs_t),
               "ratio": min(ours_t) / max(min(theirs_t), 1e-9), "vectors": len(G), "pomdp_solve_vectors": len(alpha),
               "value": v_ours, "pomdp_solve_value": v_theirs, "abs_dv_b0": abs(v_ours - v_theirs),
               "rel_dv_b0": abs(v_ours - v_theirs) / max(1.0, abs(v_theirs)), "max_norm": dist,
               "lps": int(sum(res.stats["lps"])), "repeats": len(ours_t)}
        rows.append(row)
        print(f"{path.name:32s} H={H:2d} {row['apverify_s']:8.3f}s {row['pomdp_solve_s']:8.3f}s "
              f"x{row['ratio']:6.2f}  {row['vectors']:5d}/{row['pomdp_solve_vectors']:<5d} "
              f"|dV(b0)|={row['abs_dv_b0']:.1e} max|dV|={dist:.1e}", flush=True)
        if row["apverify_s"] > args.cap or row["pomdp_solve_s"] > args.cap:
            break
    out = {"model": path.name, "states": S, "actions": model.n_actions, "observations": model.n_observations,
           "horizons": rows}
    done = [r for r in rows if not r.get("skipped") and r["apverify_s"] <= args.cli_max]
    if args.cli and done:
        out["cli"] = time_cli(binary, path, done[-1]["H"], args, workdir)
    if args.reach:
        out["reach"] = reach(binary, model, path, args, workdir)
    return out


def time_cli(binary, path: Path, H: int, args, workdir: Path) -> dict:
    """Whole-process wall times: ``apverify value`` (the console script) against the pomdp-solve process."""
    exe = Path(sys.executable).with_name("apverify")
    cmd = [str(exe) if exe.exists() else "apverify", "value", str(path), "--horizon", str(H), "--solver", "exact-vi",
           "--epsilon", repr(args.epsilon), "--json"]
    ours, theirs = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, capture_output=True, check=True, cwd=ROOT)
        ours.append(time.perf_counter() - t0)
        theirs.append(run_pomdp_solve(binary, path, H, workdir)[0])
    row = {"H": H, "command": "apverify " + " ".join(cmd[1:]), "apverify_process_s": min(ours), "pomdp_solve_process_s": min(theirs),
           "ratio": min(ours) / max(min(theirs), 1e-9)}
    print(f"{path.name:32s} H={H:2d} whole process: {row['apverify_process_s']:.3f}s vs "
          f"{row['pomdp_solve_process_s']:.3f}s  x{row['ratio']:.2f}", flush=True)
    return row


#: The child that runs apverify's epochs for --reach (killed at the budget): one line per epoch,
#: "t vectors cumulative-solve-seconds".
_REACH_CHILD = """
import os, sys, warnings
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
from apverify.io import load_model
from solvers.exact_vi import ExactVISolver
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    model = load_model(sys.argv[1])
total = 0.0
for t, pol, st in ExactVISolver(int(sys.argv[3]), terminal="zero", epsilon=float(sys.argv[2])).iterate(model):
    total += st["time_s"]
    print(t, len(pol), total, flush=True)
"""


def _partial_stdout(exc) -> str:
    out = exc.stdout
    return out.decode() if isinstance(out, bytes) else (out or "")


def reach(binary, model, path: Path, args, workdir: Path) -> dict:
    """Largest H each solver finishes within ``--reach-budget`` seconds of solve time (at most
    ``--reach-max``). apverify runs in a child process (so that an epoch longer than the budget
    is cut, not waited for) that reports the cumulative solve time per epoch; pomdp-solve runs with
    ``-horizon MAX -time_limit BUDGET`` and reports its epochs, and stops by itself when its value
    has converged (``converged`` in the result)."""
    budget, top = args.reach_budget, args.reach_max
    try:
        proc = subprocess.run([sys.executable, "-c", _REACH_CHILD, str(path), repr(args.epsilon), str(top)],
                              capture_output=True, text=True, cwd=ROOT, timeout=budget + 30)
        text = proc.stdout
    except subprocess.TimeoutExpired as exc:
        text = _partial_stdout(exc)
    ours_h, ours_n = 0, None
    for line in text.splitlines():
        t, n, total = line.split()
        if float(total) <= budget:
            ours_h, ours_n = int(t), int(n)
    theirs_h, theirs_n, converged = 0, None, False
    try:
        proc = subprocess.run(["stdbuf", "-oL", str(binary), "-pomdp", str(path), "-horizon", str(top), "-method",
                               "incprune", "-o", str(workdir / "reach"), "-time_limit", str(int(budget))],
                              capture_output=True, text=True, cwd=workdir, timeout=budget + 60)
        text = proc.stdout
    except subprocess.TimeoutExpired as exc:
        text = _partial_stdout(exc)
    for m in EPOCH_RE.finditer(text):
        if float(m.group(4)) <= budget and int(m.group(1)) > theirs_h:
            theirs_h, theirs_n = int(m.group(1)), int(m.group(2))
    converged = "Solution found" in text and theirs_h < top and float(
        ([m.group(4) for m in EPOCH_RE.finditer(text)] or ["inf"])[-1]) <= budget
    print(f"{path.name:32s} reach within {budget:.0f} s: apverify H={ours_h} ({ours_n} vectors), "
          f"pomdp-solve H={theirs_h} ({theirs_n} vectors{', converged' if converged else ''})", flush=True)
    return {"budget_s": budget, "max_horizon": top, "apverify_H": ours_h, "apverify_vectors": ours_n,
            "pomdp_solve_H": theirs_h, "pomdp_solve_vectors": theirs_n, "pomdp_solve_converged": converged}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", default=str(ROOT / "tests" / "data" / "peer-models"))
    p.add_argument("--only", nargs="*", help="model file names to run")
    p.add_argument("--horizon", type=int, default=10)
    p.add_argument("--cap", type=float, default=60.0, help="stop a file after an H that took longer (s)")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--epsilon", type=float, default=DEFAULT_EPSILON)
    p.add_argument("--beliefs", type=int, default=10_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cli", action="store_true", help="also time the whole command-line process (at the "
                   "largest H whose solve took at most --cli-max seconds)")
    p.add_argument("--cli-max", type=float, default=10.0)
    p.add_argument("--reach", action="store_true", help="largest H within --reach-budget seconds")
    p.add_argument("--reach-budget", type=float, default=60.0)
    p.add_argument("--reach-max", type=int, default=1000, help="largest horizon tried by --reach")
    p.add_argument("--pomdp-solve", help="a built pomdp-solve binary")
    p.add_argument("--source", help="build pomdp-solve from this source tree (copied into --cache)")
    p.add_argument("--build", action="store_true", help=f"clone {REPO_URL} into --cache and build it")
    p.add_argument("--cache", default=str(default_cache()))
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "pomdp_solve.json"))
    args = p.parse_args(argv)
    binary = find_binary(args)
    if binary is None or not binary.exists():
        print("pomdp-solve is not built: pass --build (clone and build into --cache), --source DIR or "
              "--pomdp-solve PATH", file=sys.stderr)
        return 2
    files = sorted(f for f in Path(args.models).iterdir() if f.suffix.lower() == ".pomdp")
    if args.only:
        files = [f for f in files if f.name in args.only]
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for f in files:
            try:
                results.append(compare_model(binary, f, args, Path(tmp)))
            except RuntimeError as exc:          # pomdp-solve refuses the file (e.g. cannot parse it)
                print(f"{f.name:32s} skipped: {str(exc).splitlines()[0]}", flush=True)
                results.append({"model": f.name, "error": str(exc).splitlines()[0]})
    write_json(args.out, {"benchmark": "pomdp_solve", "pomdp_solve": str(binary), "epsilon": args.epsilon,
                          "seed": args.seed, "repeats": args.repeats, "cap_s": args.cap, "beliefs": args.beliefs,
                          "models": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
