"""``apverify info MODEL``: sizes, sensors, budget, conditional independence."""

from __future__ import annotations

from apverify import resources
from apverify.conventions import feasible_sizes
from apverify.commands import add_json_flag, add_model_argument, emit, load_cli_model
from apverify.model import ActivePerceptionPOMDP

NAME = "info"
HELP = "describe a model: sizes, sensors, budget, whether sensors are conditionally independent"


def configure(parser) -> None:
    add_model_argument(parser)
    add_json_flag(parser)


def describe(model) -> dict:
    """The facts ``apverify info`` prints, as a dict."""
    out = {"name": model.name, "states": model.n_states, "discount": model.discount,
           "initial_belief": model.initial_belief,
           "belief_reward": None if model.belief_reward is None else model.belief_reward.to_json(),
           "exact": model.exact}
    if isinstance(model, ActivePerceptionPOMDP):
        ci, reason = model.is_conditionally_independent()
        # counted, not enumerated: C(N, <=K) sets can be far too many to list
        N, K, mode = model.n_sensors, model.budget, model.budget_mode
        sets = resources.sensor_set_count(N, K, mode)
        top = sorted(model.sensor_sizes, reverse=True)[:K]
        flat_obs = 1
        for r in top:
            flat_obs *= r
        moves = max(model.n_movements, 1)
        out.update({
            "kind": "active-perception", "sensors": model.n_sensors,
            "sensor_names": model.sensor_names, "sensor_readings": model.sensor_sizes,
            "budget": model.budget, "budget_mode": model.budget_mode,
            "movements": model.n_movements, "actions": sets * moves,
            # the paper's A = {𝔞 : |𝔞| <= K} contains the empty set; this counts the others
            "nonempty_actions": (sets - (1 if 0 in feasible_sizes(K, mode) else 0)) * moves,
            "observations": flat_obs,
            "conditionally_independent": ci, "conditional_independence_reason": reason,
        })
    else:
        out.update({"kind": "pomdp", "actions": model.n_actions,
                    "observations": model.n_observations, "action_names": model.actions,
                    "state_names": model.states, "observation_names": model.observations})
    return out


def _text(d: dict) -> str:
    lines = [f"model        {d['name'] or '(unnamed)'}", f"kind         {d['kind']}",
             f"states       {d['states']}", f"actions      {d['actions']}",
             f"observations {d['observations']}", f"discount     {d['discount']}"]
    if d["kind"] == "active-perception":
        lines += [f"sensors      {d['sensors']} (readings {d['sensor_readings']})",
                  f"budget       {d['budget']} ({d['budget_mode']})"]
        if d["movements"]:
            lines.append(f"movements    {d['movements']}")
        lines.append(f"cond. indep. {'yes' if d['conditionally_independent'] else 'no'}: "
                     f"{d['conditional_independence_reason']}")
    reward = d["belief_reward"]
    lines.append(f"reward       {reward['kind'] if reward else 'state reward R[s, a]'}")
    if d["exact"]:
        lines.append("arithmetic   exact (Fraction entries)")
    return "\n".join(lines)


def run(args) -> int:
    model = load_cli_model(args.model)
    d = describe(model)
    emit(args, d, _text(d))
    return 0
