"""``apverify solve MODEL --solver NAME --horizon H``: run a registered solver.

Solvers are found through the registry (entry-point group ``apverify.solvers``), never imported
by name. Solvers take plain keyword parameters and never see argparse: :func:`build_solver`
translates the generic options offered here (``--horizon``, ``--terminal``, ``--maximizer``,
``--beliefs`` (a count or a file of beliefs), ``--seed``, ``--tangents``, ``--epsilon``) into those
of the solver's constructor keywords that were given, and refuses ``--maximizer`` and ``--epsilon``
for a solver that has none.

``time_s`` (in ``--json`` and the text output) is the wall time of ``solver.solve(model)``: for PBVI
the model's compilation (transitions, sensors, the tangent set Γρ), the belief expansion, the h
backups with their pruning, and the value tables of the result. It excludes the interpreter's and
the imports' start-up and the model's construction from its spec, reported apart as
``time_load_s`` (reading the spec, building the model, the resource checks).

``--out FILE`` writes the whole result as JSON (``"format": "apverify/solve-result@1"``): the
solver, its parameters, V_t(b0) for t = 0..h, statistics, the seed, and each policy's
α-vectors with their actions. A Ctrl-C during a solve that goes horizon by horizon (exact VI,
PBVI) writes the horizons completed there instead, with ``"complete": false`` and the
``requested_horizon``; the exit status is 130.
"""

from __future__ import annotations

import inspect
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from apverify.conventions import TERMINALS
from apverify.commands import add_json_flag, add_model_argument, emit, load_cli_model, progress, to_jsonable
from apverify.errors import Interrupted, UsageError

__all__ = ["NAME", "HELP", "configure", "run", "add_solver_options", "build_solver", "solver_request",
           "refuse_tangents_on_state_rewards",
           "result_to_json", "RESULT_FORMAT"]

NAME = "solve"
HELP = "solve a model with a registered solver (tree, exact-vi, pbvi, ...) for a finite horizon"
RESULT_FORMAT = "apverify/solve-result@1"


def add_solver_options(parser, default_solver: str | None = None) -> None:
    """The generic solver options; :func:`build_solver` passes each solver the ones its constructor takes."""
    parser.add_argument("--solver", default=default_solver, required=default_solver is None,
                        help="a registered solver, e.g. tree, exact-vi, pbvi"
                        + ("" if default_solver is None else f" (default {default_solver})"))
    parser.add_argument("--horizon", type=int, required=True, help="number of decisions h (>= 0)")
    parser.add_argument("--terminal", choices=TERMINALS, default=None,
                        help="V_0 = rho (the paper) or V_0 = 0 (pomdp-solve); default: rho for "
                             "belief-reward models, zero for state-reward POMDPs")
    parser.add_argument("--maximizer", choices=("exhaustive", "greedy", "lazy"), default=None,
                        help="maximisation over sensor sets, for solvers that support a choice")
    parser.add_argument("--beliefs", default=None, metavar="N|FILE",
                        help="belief set of point-based solvers: a count or a file of beliefs")
    from apverify.commands import seed as seed_type  # >= 0: numpy refuses negative seeds
    parser.add_argument("--seed", type=seed_type, default=None, help="seed of randomised solvers")
    parser.add_argument("--epsilon", type=float, default=None, metavar="EPS",
                        help="pruning margin of exact VI (exact-vi), absolute, in reward units: a "
                             "vector whose advantage over the others is <= EPS anywhere on the "
                             "simplex is dropped (finite, >= 0; default: from the model's precision, 1e-9 "
                             "(pomdp-solve's -epsilon) for exact rows, the rows' resolution (aloha: "
                             "1e-6) otherwise; printed as epsilon and epsilon_source)")
    parser.add_argument("--tangents", default=None, metavar="per-state:K",
                        help="tangent set replacing an entropy reward by a PWLC one, for solvers that "
                             "need PWLC rewards (pbvi, exact-vi), e.g. per-state:3")


def configure(parser) -> None:
    add_model_argument(parser)
    add_solver_options(parser)
    parser.add_argument("--out", metavar="FILE", help="write the result (policies, params, stats) as JSON")
    parser.add_argument("--force", action="store_true", help="overwrite --out FILE if it exists")
    add_json_flag(parser)


def build_solver(args):
    """The solver named by ``args.solver``, built from the constructor's plain keyword parameters
    that were given (the command line translates; a solver need not know argparse)."""
    from apverify import registry

    if args.horizon is None or args.horizon < 0:
        raise UsageError(f"--horizon: expected an integer >= 0, found {args.horizon}")
    _check_beliefs_option(args)
    cls = registry.get("solver", args.solver)
    params = inspect.signature(cls).parameters
    kw = {k: getattr(args, k) for k in ("horizon", "terminal", "maximizer", "beliefs", "seed", "tangents",
                                         "epsilon")
          if k in params and getattr(args, k, None) is not None}
    if "maximizer" not in params and getattr(args, "maximizer", None) not in (None, "exhaustive"):
        raise UsageError(f"--maximizer: the {args.solver} solver maximises exhaustively, found {args.maximizer!r}")
    if "epsilon" not in params and getattr(args, "epsilon", None) is not None:
        raise UsageError(f"--epsilon: the {args.solver} solver prunes no vector sets (exact-vi does)")
    if isinstance(kw.get("beliefs"), str):           # a count, or a file of beliefs
        text = kw["beliefs"].strip()
        kw["beliefs"] = int(text) if text.isdigit() else _read_beliefs(text)
    if "q_tables" in params:
        kw["q_tables"] = False          # the command reports values; Q tables are `apverify qtable`'s
    try:
        return cls(**kw)
    except ValueError as exc:           # "name: ..." from a solver's keyword parameter -> "--name: ..."
        name = str(exc).split(":", 1)[0]
        raise UsageError(f"--{name.replace('_', '-')}:{str(exc).split(':', 1)[1]}" if name in kw
                         else f"{args.solver}: {exc}") from None


def _read_beliefs(path: str) -> np.ndarray:
    """A belief set from ``.npy``, a JSON list of lists, or whitespace-separated text (one belief a row)."""
    p = Path(path)
    try:
        if p.suffix == ".npy":
            B = np.load(p, allow_pickle=False)
        elif p.suffix == ".json":
            B = np.asarray(json.loads(p.read_text()), float)
        else:
            with warnings.catch_warnings():   # "input contained no data": refused below, in our words
                warnings.simplefilter("ignore", UserWarning)
                B = np.loadtxt(p, ndmin=2)
    except (ValueError, OSError) as exc:
        reason = str(exc).split("; use `usecols`")[0]     # numpy's advice is about its own API, not ours
        if "number of columns changed" in reason:
            reason += " (one belief a row, one probability per state in every row)"
        raise UsageError(f"--beliefs: cannot read {path!r} as a belief set: {reason}") from None
    B = np.atleast_2d(np.asarray(B, dtype=float))
    if B.size == 0:
        raise UsageError(f"--beliefs: {path!r} holds no beliefs (expected one belief a row)")
    if not np.all(np.isfinite(B)):
        raise UsageError(f"--beliefs: {path!r} holds a non-finite number")
    return B


def _check_beliefs_option(args) -> None:
    """``--beliefs``: a count >= 1 or an existing file."""
    raw = getattr(args, "beliefs", None)
    if raw is None:
        return
    text = str(raw).strip()
    if text.lstrip("+-").isdigit():
        if int(text) < 1:
            raise UsageError(f"--beliefs: expected a count >= 1 or a file of beliefs, found {raw}")
        return
    if not Path(text).is_file():
        raise UsageError(f"--beliefs: {raw!r} is neither a count >= 1 nor an existing file of beliefs")


def solver_request(model, args, solver) -> None:
    """Refuse (exit 2) a solve whose estimate exceeds the limits (:mod:`apverify.resources`),
    before it starts: the tree's levels, PBVI's backups, the sets a maximiser enumerates."""
    from apverify import resources

    refuse_tangents_on_state_rewards(args, model)
    h = int(args.horizon)
    name = getattr(solver, "name", args.solver)
    if name == "tree":
        resources.tree_request(model, h)
        if hasattr(solver, "max_nodes") and getattr(args, "max_nodes", None) is not None:
            solver.max_nodes = args.max_nodes
    elif name == "pbvi":
        raw = getattr(args, "beliefs", None)
        n = int(raw) if raw is not None and str(raw).strip().isdigit() else int(getattr(solver, "n_beliefs", 100) or 100)
        resources.pbvi_request(model, h, n, getattr(solver, "maximizer", None) or "exhaustive",
                               reward_vectors=resources.tangent_count(getattr(args, "tangents", None), model.n_states))
    elif name == "exact-vi" and hasattr(solver, "start") and not getattr(args, "tangents", None):
        # the solve's first horizons as the estimate's pilot (the solve goes on from them)
        resources.exact_vi_request(model, h, solver.start(model)())
    else:
        resources.check_model(model, f"{name}")


def _values_at_b0(result, model) -> list:
    b0 = model.initial_belief
    return [result.value(b0, t) for t in range(result.horizon + 1)]


def result_to_json(result, model) -> dict:
    """The ``apverify/solve-result@1`` object of a :class:`~apverify.results.SolveResult`."""
    out = {"format": RESULT_FORMAT, "solver": result.solver, "model": model.name,
           "params": result.params, "seed": result.seed, "stats": result.stats,
           "initial_belief": np.asarray(model.initial_belief, float),
           "values": _values_at_b0(result, model), "policies": []}
    for t, pol in enumerate(result.policies):
        out["policies"].append({"t": t, "vectors": np.asarray(pol.vectors, float),
                                "actions": [list(a) if isinstance(a, tuple) else a for a in pol.actions]})
    tables = {}
    for name, table in result.tables.items():
        if hasattr(table, "values") and isinstance(table.values, list):   # ValueTable
            tables[name] = {"kind": "values", "beliefs": np.asarray(table.beliefs, float),
                            "values": [np.asarray(v, float) for v in table.values]}
        elif hasattr(table, "feasible"):                                   # QTable
            tables[name] = {"kind": "q", "horizon": table.horizon, "n_elements": table.n_elements,
                            "beliefs": np.asarray(table.beliefs, float),
                            "values": np.asarray(table.values, float), "feasible": table.feasible}
    out["tables"] = tables
    return to_jsonable(out)


def _interrupted(args, exc, model) -> int:
    """Ctrl-C during a solve that keeps its completed horizons: they go to ``--out`` (marked
    ``"complete": false``, with the horizon asked for), and the exit status is 130 as for any
    interrupt."""
    done = exc.partial.horizon
    msg = f"apverify: interrupted after horizon {done} of {exc.requested}"
    if args.out:
        from apverify.formats import write_text

        data = result_to_json(exc.partial, model)
        data.update(complete=False, requested_horizon=exc.requested)
        write_text(args.out, json.dumps(data) + "\n", "--out")
        msg += f": V_0..V_{done} written to {args.out}"
    else:
        msg += " (nothing written: give --out FILE to keep the completed horizons)"
    sys.stderr.write(msg + "\n")
    return 130


def _text(result, model, values, elapsed) -> str:
    lines = [f"solver      {result.solver}", f"model       {model.name or '(unnamed)'}",
             f"horizon     {result.horizon}", f"terminal    {result.params.get('terminal')}",
             f"V_h(b0)     {values[-1]:.12g}"]
    if result.policies:
        lines.append("vectors     " + " ".join(str(len(p)) for p in result.policies) + "  (t = 0..h)")
    lines.append(f"time        {elapsed:.3f} s")
    return "\n".join(lines)


def refuse_tangents_on_state_rewards(args, model) -> None:
    """``--tangents`` approximates a belief reward ρ; a state-reward POMDP has none, and adding
    the tangents of −H to it would solve another problem (tiger at horizon 3: 2.3098 becomes
    0.2539). Refused in one line, not done silently."""
    if getattr(args, "tangents", None) and getattr(model, "belief_reward", None) is None:
        raise UsageError(f"--tangents: {model.name or 'the model'} has state rewards R(s, a) and no belief "
                         "reward to approximate; tangents would add an entropy reward and change the problem "
                         "(drop --tangents)")


def with_tangents(model, spec: str):
    """A copy of ``model`` whose belief reward is the tangent set ``spec`` (``per-state:K``)."""
    import copy

    from apverify.frameworks import tangent_set_from_spec

    try:
        reward = tangent_set_from_spec(spec, model.n_states)
    except ValueError as exc:
        raise UsageError(f"--tangents: {exc}") from None
    out = copy.copy(model)
    out.belief_reward = reward
    out.name = f"{model.name}+tangents({spec})"
    return out


#: Built-in solvers that need a PWLC belief reward (``--tangents`` gives one); a plug-in solver that
#: refuses a non-PWLC reward is told the same after its refusal.
PWLC_SOLVERS = ("pbvi", "exact-vi")


def _needs_tangents(args, model, refusal: str = "PWLC") -> bool:
    rho = getattr(model, "belief_reward", None)
    return (args.tangents is None and rho is not None and not getattr(rho, "is_pwlc", True)
            and "PWLC" in refusal)


def _refuse_without_tangents(args, model):
    """The library's advice names Python arguments (``tangents=``); a command-line user has --tangents."""
    raise UsageError(f"--solver {args.solver}: needs a PWLC belief reward and the model's is "
                     f"{type(model.belief_reward).__name__}; approximate it with a tangent set: --tangents "
                     "per-state:K (K tangents per state, e.g. --tangents per-state:3)")


def run(args) -> int:
    loaded = time.perf_counter()
    greedy = args.solver == "pbvi" and args.maximizer in ("greedy", "lazy")   # ~N*K sets, not all
    if args.out:
        from apverify.commands import output_file

        if Path(args.out).is_file() and not args.force:   # as convert and reduce: never overwrite unasked
            raise UsageError(f"--out {args.out} exists; pass --force to overwrite")
        output_file(args.out, "--out")     # before the solve, not after it
    model = load_cli_model(args.model, enumerates=not greedy)
    solver = build_solver(args)
    solver_request(model, args, solver)
    if args.tangents and "tangents" not in vars(solver):
        # the solver has no tangent option of its own: give it the PWLC model
        model = with_tangents(model, args.tangents)
    if args.solver in PWLC_SOLVERS and _needs_tangents(args, model):
        _refuse_without_tangents(args, model)   # before any work, in the command line's words
    progress(f"solving {model.name or args.model} with {args.solver}, horizon {args.horizon}")
    start = time.perf_counter()
    load_s = start - loaded
    try:
        result = solver.solve(model)
    except ValueError as exc:   # the model is outside what the solver handles (e.g. entropy for exact VI)
        if _needs_tangents(args, model, str(exc)):
            _refuse_without_tangents(args, model)
        raise UsageError(f"{args.solver}: {exc}") from None
    except Interrupted as exc:  # Ctrl-C: the horizons completed are not lost
        return _interrupted(args, exc, model)
    elapsed = time.perf_counter() - start + float((result.stats or {}).get("pilot_time_s", 0.0))  # exact VI's
    # horizons solved by its estimate's pilot (solver_request) are part of the solve
    values = [float(v) for v in _values_at_b0(result, model)]
    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"{args.solver}: the computed values {values} are not finite (overflow: a reward "
                         "or offset too large in magnitude?)")
    data = {"solver": result.solver, "model": model.name, "horizon": result.horizon,
            "params": result.params, "value": values[-1], "values": values, "seed": result.seed,
            "vectors": [len(p) for p in result.policies], "time_s": elapsed, "time_load_s": load_s}
    if args.out:
        from apverify.formats import write_text

        write_text(args.out, json.dumps(result_to_json(result, model)) + "\n", "--out")
        progress(f"result written to {args.out}")
        data["out"] = args.out
    emit(args, data, _text(result, model, values, elapsed))
    return 0
