"""``apverify simulate MODEL --policy NAME``: seeded trajectories of a baseline or solved policy.

``NAME`` is a baseline policy of the registry group ``apverify.policies`` (``myopic``,
``myopic-greedy``, ``rotate``, ``coverage``, ``random``, ...) or a solver of
``apverify.solvers`` (e.g. ``pbvi``), which is built with ``horizon=--solver-horizon`` (and
``--solver-option KEY=VALUE``) and solved first; for a multi-person model the single-person
model is solved and the factored value Σ_i V(b^i) is used. The simulator itself is the
``default`` entry of ``apverify.simulators``. With ``--json`` one JSON object: the summary
(mean, std, stderr of cumulative belief reward, correct predictions and prediction reward over
episodes), the per-episode totals and the seed.
"""

from __future__ import annotations

import inspect

from apverify import registry
from apverify.commands import add_json_flag, add_model_argument, check_finite_options, emit, load_cli_model, progress
from apverify.keyvalue import parse_assignments
from apverify.errors import UsageError

NAME = "simulate"
HELP = "simulate a baseline or solved policy: cumulative reward and correct predictions over seeded episodes"


def configure(parser) -> None:
    add_model_argument(parser)
    parser.add_argument("--policy", required=True, metavar="NAME",
                        help="a baseline policy (myopic, myopic-greedy, rotate, coverage, random) or a solver (pbvi)")
    parser.add_argument("--solver-horizon", type=int, default=10, metavar="H",
                        help="planning horizon of a solver policy (default 10, as the paper)")
    parser.add_argument("--solver-option", action="append", default=[], metavar="KEY=VALUE",
                        help="extra solver parameter, e.g. maximizer=greedy or tangents=per-state:3 (repeatable)")
    parser.add_argument("--episodes", type=int, default=100, help="number of episodes (default 100)")
    parser.add_argument("--steps", type=int, default=50, help="steps per episode (default 50)")
    from apverify.commands import seed as seed_type  # >= 0: numpy refuses negative seeds
    parser.add_argument("--seed", type=seed_type, default=0, help="simulation seed (default 0)")
    add_json_flag(parser)


def _solver_options(items) -> dict:
    return check_finite_options(parse_assignments(items, "--solver-option"), "--solver-option")


def _accepts(fn, name: str) -> bool:
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def build_policy(model, args):
    """The policy object named by ``args.policy`` (a solved ``SolveResult`` for a solver)."""
    name = args.policy
    if name in registry.available("policy"):
        return registry.get("policy", name)(model), {}
    if name in registry.available("solver"):
        if args.solver_horizon < 0:
            raise UsageError(f"--solver-horizon: expected >= 0, found {args.solver_horizon}")
        factory = registry.get("solver", name)
        params = {"horizon": args.solver_horizon, **_solver_options(args.solver_option)}
        if _accepts(factory, "seed") and "seed" not in params:
            params["seed"] = args.seed
        try:
            solver = factory(**params)
        except TypeError as exc:
            raise UsageError(f"solver {name}: bad parameters {params}: {exc}") from None
        progress(f"solving {model.name} with {name} (horizon {args.solver_horizon}) ...")
        try:
            return solver.solve(getattr(model, "base", model)), params
        except ValueError as exc:  # the solver rejects this model or these parameters
            raise UsageError(f"solver {name}: {exc}") from None
    known = registry.available("policy") + registry.available("solver")
    raise UsageError(f"unknown policy {name!r}; known policies and solvers: {', '.join(known) or 'none'}")


def _text(d: dict) -> str:
    s = d["summary"]
    lines = [f"model        {d['model']}", f"policy       {d['policy']}",
             f"episodes     {d['episodes']} x {d['steps']} steps (seed {d['seed']})"]
    if d.get("people", 1) > 1:
        lines.append(f"people       {d['people']}")
    for key, label in (("cumulative_reward", "reward"), ("correct_predictions", "correct"),
                       ("prediction_reward", "pred. reward")):
        m = s[key]
        lines.append(f"{label:12s} {m['mean']:.4f} ± {m['stderr']:.4f} (std {m['std']:.4f})")
    return "\n".join(lines)


def run(args) -> int:
    if args.episodes < 1:
        raise UsageError(f"--episodes: expected >= 1, found {args.episodes}")
    if args.steps < 0:
        raise UsageError(f"--steps: expected >= 0, found {args.steps}")
    from apverify import resources

    model = load_cli_model(args.model, people=True)
    resources.check_model(getattr(model, "base", model), f"{args.model}")
    resources.simulate_request(getattr(model, "base", model), args.episodes, args.steps,
                               getattr(model, "people", 1) or 1)
    policy, solver_params = build_policy(model, args)
    simulate = registry.get("simulator", "default")
    result = simulate(model, policy, episodes=args.episodes, steps=args.steps, seed=args.seed)
    d = result.to_json()
    d["policy"] = args.policy
    if solver_params:
        d["solver"] = {"name": args.policy, "params": solver_params}
    emit(args, d, _text(d))
    return 0
