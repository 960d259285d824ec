"""``apverify qtable MODEL --horizon H``: Q_H(b, 𝔞) for every subset 𝔞, with marginal gains.

Uses the exhaustive tree solver through the registry. For each subset of the ground set
(sensors, then movements; the actions of a plain POMDP) it prints Q_H(b, 𝔞), whether 𝔞 is a
feasible action, and the marginal gain Δ(e | 𝔞) = Q(𝔞 ∪ {e}) − Q(𝔞) of each element e ∉ 𝔞
(where both sets have a value). ``--kind greedy`` uses V^G_{H−1} after the first step.
"""

from __future__ import annotations

import math

from apverify.commands import add_json_flag, add_model_argument, emit, load_cli_model, parse_belief
from apverify.conventions import TERMINALS
from apverify.kernel import compile_model
from apverify.errors import UsageError
from apverify.model import ActivePerceptionPOMDP
from apverify.results import subset_of

__all__ = ["NAME", "HELP", "configure", "run", "element_names"]

NAME = "qtable"
HELP = "print Q_H(b, a) for every subset of sensors, feasibility and marginal gains (exhaustive tree)"


def configure(parser) -> None:
    add_model_argument(parser)
    parser.add_argument("--horizon", type=int, required=True, help="H >= 1 (Q_H uses V_{H-1} after the first step)")
    parser.add_argument("--belief", metavar="b1,...,bn", help="the belief (default: the model's initial belief)")
    parser.add_argument("--kind", choices=("optimal", "greedy"), default="optimal",
                        help="continue with V* (optimal) or V^G (greedy)")
    parser.add_argument("--terminal", choices=TERMINALS, default=None,
                        help="V_0 = rho or 0 (default: rho with a belief reward, else zero)")
    add_json_flag(parser)


def element_names(model) -> list[str]:
    """Names of the ground set: sensors then movements, or a POMDP's actions."""
    if isinstance(model, ActivePerceptionPOMDP):
        return list(model.sensor_names) + [f"move:{m}" for m in model.movement_names]
    return list(model.actions)


def run(args) -> int:
    from apverify import registry

    if args.horizon < 1:
        raise UsageError(f"--horizon: a Q table needs H >= 1, found {args.horizon}")
    from apverify import resources

    model = load_cli_model(args.model, enumerates=True)
    resources.subsets_request(model)
    resources.tree_request(model, args.horizon)
    b = parse_belief(args.belief, model.n_states)
    tree = registry.get("solver", "tree")(horizon=args.horizon, terminal=args.terminal)
    try:
        table = tree.q_table(model, b, args.horizon, args.kind)
    except ValueError as exc:
        raise UsageError(f"qtable: {exc}") from None
    names = element_names(model)
    q = [float(v) for v in table.values[0]]
    rows = []
    for m in sorted(range(len(q)), key=lambda m: (bin(m).count("1"), subset_of(m))):
        v = q[m]
        if math.isnan(v):
            continue
        gains = {names[e]: q[m | (1 << e)] - v for e in range(table.n_elements)
                 if not (m >> e) & 1 and not math.isnan(q[m | (1 << e)])}
        rows.append({"subset": [names[e] for e in subset_of(m)], "mask": m, "q": v,
                     "feasible": bool(table.feasible[m]), "gains": gains})
    best, best_q = table.best_feasible(0)
    data = {"horizon": args.horizon, "kind": args.kind, "terminal": compile_model(model, args.terminal, views=True).terminal,
            "belief": [float(x) for x in table.beliefs[0]], "elements": names, "subsets": rows,
            "best_feasible": {"subset": [names[e] for e in best], "q": float(best_q)}, "model": model.name}
    width = max(len("+".join(r["subset"]) or "{}") for r in rows)
    lines = [f"Q_{args.horizon} ({args.kind}) at b = {data['belief']}",
             f"{'subset':{width}s}  {'Q':>14s}  feasible  marginal gains"]
    for r in rows:
        label = "+".join(r["subset"]) or "{}"
        gains = " ".join(f"{k}:{g:+.6g}" for k, g in r["gains"].items())
        lines.append(f"{label:{width}s}  {r['q']:14.8f}  {'yes' if r['feasible'] else 'no ':8s}  {gains}")
    lines.append(f"best feasible: {'+'.join(data['best_feasible']['subset']) or '{}'} "
                 f"(Q = {best_q:.10g})")
    emit(args, data, "\n".join(lines))
    return 0
