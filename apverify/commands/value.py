"""``apverify value MODEL --horizon H [--belief b1,...,bn] [--policy SPEC]``: V_H at one belief.

Without ``--policy``: V*_H (or the named solver's value). With ``--policy SPEC``: V^π_H of the
user's policy on the exact tree (:mod:`apverify.policy`: an alpha-vector file, or a Python entry
point ``module:attr``)."""

from __future__ import annotations

import math
import sys
import time
from fractions import Fraction

from apverify.commands import add_json_flag, add_model_argument, emit, load_cli_model, parse_belief
from apverify.commands.solve import add_solver_options, build_solver
from apverify.kernel import compile_model
from apverify.errors import Interrupted, UsageError
from apverify.commands.solve import solver_request
from apverify.user_policy import load_user_policy

__all__ = ["NAME", "HELP", "configure", "run"]

NAME = "value"
HELP = "print V_H(b) of a model at a belief (the initial belief by default), by a registered solver"


def configure(parser) -> None:
    add_model_argument(parser)
    add_solver_options(parser, default_solver="tree")
    parser.add_argument("--belief", metavar="b1,...,bn", help="the belief (default: the model's initial belief)")
    parser.add_argument("--policy", metavar="FILE|module:attr", default=None,
                        help="evaluate this policy (an alpha-vector file or a Python entry point) "
                             "instead of optimising, on the exact tree")
    parser.add_argument("--budget-seconds", type=float, default=None, metavar="S",
                        help="--solver bounds: stop refining after S seconds (default 60) and print the "
                             "certified interval reached")
    add_json_flag(parser)


def run(args) -> int:
    model = load_cli_model(args.model, enumerates=True)   # the tree lists every set
    b = parse_belief(args.belief, model.n_states)
    if b is None:
        b = model.initial_belief
    if args.solver == "bounds":
        return _run_bounds(args, model, b)
    if getattr(args, "policy", None):
        if getattr(args, "tangents", None):
            raise UsageError("--tangents: not used with --policy (V^pi is evaluated on the model's own rewards)")
        return _run_policy(args, model, b)
    if getattr(args, "budget_seconds", None) is not None:
        raise UsageError("--budget-seconds: only with --solver bounds")
    solver = build_solver(args)
    solver_request(model, args, solver)
    if getattr(args, "tangents", None) and "tangents" not in vars(solver):
        from apverify.commands.solve import with_tangents   # as `apverify solve`: the PWLC model

        model = with_tangents(model, args.tangents)
    try:
        t0 = time.perf_counter()
        result = solver.solve(model)
        solve_time = time.perf_counter() - t0 + float((result.stats or {}).get("pilot_time_s", 0.0))  # exact VI's
        # horizons solved by its estimate's pilot (solver_request) are part of the solve
        raw = result.value_fn(b, args.horizon) if result.value_fn is not None else result.value(b, args.horizon)
    except ValueError as exc:
        raise UsageError(f"{args.solver}: {exc}") from None
    except Interrupted as exc:      # Ctrl-C: say how far it got, and V there
        done = exc.partial.horizon
        sys.stderr.write(f"apverify: interrupted after horizon {done} of {exc.requested}; "
                         f"V_{done}(b) = {float(exc.partial.value(b, done)):.12g}\n")
        return 130
    data = {"horizon": args.horizon, "solver": result.solver,
            "terminal": result.params.get("terminal"), "belief": [float(x) for x in b], "model": model.name,
            "solve_time_s": solve_time}
    if "epsilon" in (result.params or {}):         # exact-vi's pruning margin (--epsilon or the model's)
        data["epsilon"] = result.params["epsilon"]
        data["epsilon_source"] = result.params.get("epsilon_source", "--epsilon")
    if "vectors" in (result.stats or {}):          # α-vector solvers (exact-vi): |Γ_t| per epoch and at H
        data["vectors_per_epoch"] = [int(n) for n in result.stats["vectors"]]
        data["vectors"] = data["vectors_per_epoch"][args.horizon]
    return _emit_value(args, data, raw)


def _run_bounds(args, model, b) -> int:
    """``--solver bounds``: certified ``lower <= V_H(b) <= upper`` (V* by default, V^G with
    ``--maximizer greedy``), refined until ``--budget-seconds``."""
    from apverify import registry

    if args.horizon is None or args.horizon < 0:
        raise UsageError(f"--horizon: expected an integer >= 0, found {args.horizon}")
    for flag in ("beliefs", "tangents", "epsilon"):
        if getattr(args, flag, None) is not None:
            raise UsageError(f"--{flag}: not used by --solver bounds")
    policy = None
    if getattr(args, "policy", None):
        if args.maximizer not in (None, "exhaustive"):
            raise UsageError("--policy: a policy's value V^pi has no maximizer; drop --maximizer")
        policy = load_user_policy(args.policy, model, "--policy")
    budget = 60.0 if args.budget_seconds is None else args.budget_seconds
    if not budget > 0:
        raise UsageError(f"--budget-seconds: expected a number > 0, found {budget:g}")
    from apverify.resources import seconds_left

    left = seconds_left()
    if left is not None:        # anytime: --max-seconds caps the budget, the interval reached is the answer
        budget = max(min(budget, 0.9 * left), 1e-3)
    try:
        from apverify import resources

        lim = resources.current()
        solver = registry.get("solver", "bounds")(horizon=args.horizon, terminal=args.terminal,
                                                  maximizer=args.maximizer, budget_seconds=budget,
                                                  max_nodes=min(lim.max_nodes, 3_000_000),
                                                  max_memory=lim.max_memory)
        res = solver.interval(model, b, policy=policy)
    except ValueError as exc:
        raise UsageError(f"bounds: {exc}") from None
    except KeyboardInterrupt:
        sys.stderr.write("apverify: interrupted before the first exact level completed\n")
        return 130
    for key in ("lower", "upper"):
        if not math.isfinite(res[key]):
            raise UsageError(f"bounds: {key} bound {res[key]} is not finite")
    data = {"lower": res["lower"], "upper": res["upper"], "width": res["width"], "value_of": res["value_of"],
            "horizon": args.horizon, "solver": "bounds", "terminal": res["terminal"],
            "belief": [float(x) for x in b], "model": model.name, "depth": res["depth"],
            "complete": res["complete"], "nodes": res["nodes"], "solve_time_s": res["seconds"],
            "budget_seconds": budget, **({"policy": args.policy} if policy is not None else {})}
    text = (f"{res['value_of']}_{args.horizon}(b) in [{res['lower']:.12g}, {res['upper']:.12g}] "
            f"(width {res['width']:.3g}; exact levels {res['depth']}{'' if res['complete'] else ', budget reached'})")
    emit(args, data, text)
    return 0


def _run_policy(args, model, b) -> int:
    from apverify import registry

    if args.horizon is None or args.horizon < 0:
        raise UsageError(f"--horizon: expected an integer >= 0, found {args.horizon}")
    policy = load_user_policy(args.policy, model, "--policy")
    tree = registry.get("solver", "tree")(horizon=args.horizon, terminal=args.terminal)
    try:
        t0 = time.perf_counter()
        raw = tree.evaluate(model, policy, b, args.horizon)[0]
        solve_time = time.perf_counter() - t0
    except ValueError as exc:
        raise UsageError(f"--policy: {exc}") from None
    data = {"horizon": args.horizon, "solver": "tree", "policy": args.policy,
            "terminal": compile_model(model, args.terminal, views=True).terminal,
            "belief": [float(x) for x in b], "model": model.name, "solve_time_s": solve_time}
    return _emit_value(args, data, raw)


def _emit_value(args, data: dict, raw) -> int:
    value = float(raw)
    if not math.isfinite(value):
        raise UsageError(f"value: V_{args.horizon}(b) = {value} is not finite (overflow: a reward or "
                         "offset too large in magnitude?)")
    data = {"value": value, **data}
    if isinstance(raw, Fraction):
        data["exact_value"] = str(raw)
    text = f"value {value:.12g}" + (f"  (exactly {raw})" if isinstance(raw, Fraction) else "")
    emit(args, data, text)
    return 0
