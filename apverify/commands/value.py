"""``apverify value MODEL --horizon H [--belief b1,...,bn]``: V_H at one belief."""

from __future__ import annotations

import math
import time
from fractions import Fraction

from apverify.commands import add_json_flag, add_model_argument, emit, load_cli_model, parse_belief
from apverify.commands.solve import add_solver_options, build_solver
from apverify.errors import UsageError
from apverify.commands.solve import solver_request

__all__ = ["NAME", "HELP", "configure", "run"]

NAME = "value"
HELP = "print V_H(b) of a model at a belief (the initial belief by default), by a registered solver"


def configure(parser) -> None:
    add_model_argument(parser)
    add_solver_options(parser, default_solver="tree")
    parser.add_argument("--belief", metavar="b1,...,bn", help="the belief (default: the model's initial belief)")
    add_json_flag(parser)


def run(args) -> int:
    model = load_cli_model(args.model, enumerates=True)   # the tree lists every set
    b = parse_belief(args.belief, model.n_states)
    if b is None:
        b = model.initial_belief
    solver = build_solver(args)
    solver_request(model, args, solver)
    try:
        t0 = time.perf_counter()
        result = solver.solve(model)
        solve_time = time.perf_counter() - t0
        raw = result.value_fn(b, args.horizon) if result.value_fn is not None else result.value(b, args.horizon)
    except ValueError as exc:
        raise UsageError(f"{args.solver}: {exc}") from None
    value = float(raw)
    if not math.isfinite(value):
        raise UsageError(f"value: V_{args.horizon}(b) = {value} is not finite (overflow: a reward or "
                         "offset too large in magnitude?)")
    data = {"value": value, "horizon": args.horizon, "solver": result.solver,
            "terminal": result.params.get("terminal"), "belief": [float(x) for x in b], "model": model.name}
    if isinstance(raw, Fraction):
        data["exact_value"] = str(raw)
    data["solve_time_s"] = solve_time
    if "vectors" in (result.stats or {}):          # α-vector solvers (exact-vi): |Γ_t| per epoch and at H
        data["vectors_per_epoch"] = [int(n) for n in result.stats["vectors"]]
        data["vectors"] = data["vectors_per_epoch"][args.horizon]
    text = f"value {value:.12g}" + (f"  (exactly {raw})" if isinstance(raw, Fraction) else "")
    emit(args, data, text)
    return 0
