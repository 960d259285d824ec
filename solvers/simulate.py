"""Seeded trajectories of a policy in a model: cumulative reward, predictions, belief traces.

One episode of ``steps`` steps (the paper: 100 episodes of 50 steps)::

    s_0 ~ b_0
    for t = 0 .. steps-1:
        a_t     = policy(b_t)
        s_{t+1} ~ T[a_t, s_t, ·]
        z_t     ~ O[a_t, s_{t+1}, ·]
        b_{t+1} = Bayes update of b_t with (a_t, z_t)
        record ρ(b_{t+1}), the prediction of s_{t+1} from b_{t+1}, max b_{t+1}

Per step, the *prediction* is the argmax of the marginal of b_{t+1} over the model's feature of
interest (``model.feature_of_state``, the state itself by default; ties to the lowest index) and
it is correct when it equals the feature of s_{t+1}. The *prediction reward* is the POMDP-IR
reward of the best prediction action: for a PWLC ρ = max_α b·α it is α*(s_{t+1}) with α* the
maximising vector at b_{t+1} (for the unit vectors α_i(s) = [s = i] that is +1 for a correct
prediction, and 0 for the zero vector "no prediction" of the important-cells model); otherwise
it is 1 for a correct prediction. ρ(b_0) is recorded apart (``initial_reward``), so
``cumulative_reward`` sums the ``steps`` rewards after decisions, undiscounted.

Randomness: ``numpy.random.SeedSequence(seed)`` spawns one stream for the environment, from
which every uniform variate is drawn up front (per episode, step and person; states and
observations are sampled by inverse CDF), and one stream per episode for the policy (given to
``policy.reset(rng)``). So the same seed gives the same trajectories, and two policies simulated
with the same seed face the same random numbers (common random numbers). Policies without
``reset`` are taken to depend on the belief only and are evaluated for all episodes at once
(``policy.batch``); stateful ones episode by episode.

Multiple people (:class:`~apverify.variants.MultiPersonModel`): every person moves and is
observed independently by the chosen sensors; the policy sees the factored belief (P, S); the
belief reward and the prediction reward are summed over persons, and ``correct`` counts each
person's prediction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from apverify.kernel import is_sensor_model, normalize_posteriors, people_of
from apverify.results import AlphaVectorPolicy, SolveResult
from apverify.rewards import PWLCReward
from apverify.variants import multi_person

__all__ = ["SimulationResult", "simulate", "simulate_multi", "summary_stats"]


def summary_stats(x) -> dict:
    """mean, std (ddof 1), stderr, min, max of per-episode values."""
    x = np.asarray(x, dtype=float).reshape(-1)
    n = x.size
    std = float(x.std(ddof=1)) if n > 1 else 0.0
    return {"mean": float(x.mean()) if n else float("nan"), "std": std,
            "stderr": std / float(np.sqrt(n)) if n else float("nan"),
            "min": float(x.min()) if n else float("nan"), "max": float(x.max()) if n else float("nan"),
            "n": int(n)}


@dataclass
class SimulationResult:
    """Trajectories of ``episodes`` episodes of ``steps`` steps.

    Arrays have a trailing person axis of length ``people`` for a multi-person model and none
    otherwise. ``action_list[action_index[e, t]]`` is the action of step t of episode e.

    Attributes
    ----------
    states : int array (E, steps+1[, P])
        s_0 .. s_steps.
    action_index : int array (E, steps)
    observations : int array (E, steps[, P])
        Observation index (column of the action's observation matrix).
    belief_reward : float array (E, steps)
        ρ(b_{t+1}), summed over persons.
    prediction_reward : float array (E, steps)
        The POMDP-IR reward of the best prediction, summed over persons.
    correct : bool array (E, steps[, P])
        Whether argmax of the feature marginal of b_{t+1} is the feature of s_{t+1}.
    belief_max : float array (E, steps+1[, P])
        max of the feature marginal of b_t (the paper's belief traces).
    covered : bool array (E, steps[, P]) or None
        Whether the chosen sensors detect the person in s_{t+1} with probability >= 1/2 (the
        paper's blue lines); None when the model has no coverage table.
    initial_reward : float array (E,)
        ρ(b_0), summed over persons.
    beliefs : float array (E, steps+1[, P], S) or None
        With ``record_beliefs=True``.
    """

    model: str
    policy: str
    seed: object
    episodes: int
    steps: int
    people: int
    multi: bool
    action_list: list
    states: np.ndarray
    action_index: np.ndarray
    observations: np.ndarray
    belief_reward: np.ndarray
    prediction_reward: np.ndarray
    correct: np.ndarray
    belief_max: np.ndarray
    initial_reward: np.ndarray
    covered: np.ndarray | None = None
    beliefs: np.ndarray | None = None
    stats: dict = field(default_factory=dict)

    @property
    def cumulative_reward(self) -> np.ndarray:
        """Σ_t ρ(b_{t+1}) per episode (undiscounted)."""
        return self.belief_reward.sum(axis=1)

    @property
    def cumulative_prediction_reward(self) -> np.ndarray:
        return self.prediction_reward.sum(axis=1)

    @property
    def correct_predictions(self) -> np.ndarray:
        """Number of correct predictions per episode (over steps and persons)."""
        return self.correct.reshape(self.episodes, -1).sum(axis=1)

    def actions(self, episode: int) -> list:
        """The actions of one episode."""
        return [self.action_list[i] for i in self.action_index[episode]]

    def summary(self) -> dict:
        """Mean / std / stderr over episodes of the per-episode totals."""
        out = {"cumulative_reward": summary_stats(self.cumulative_reward),
               "correct_predictions": summary_stats(self.correct_predictions),
               "prediction_reward": summary_stats(self.cumulative_prediction_reward),
               "mean_belief_max": summary_stats(self.belief_max[:, 1 if self.steps else 0:]
                                                .reshape(self.episodes, -1).mean(1))}
        if self.covered is not None and self.steps:
            out["covered_fraction"] = summary_stats(self.covered.reshape(self.episodes, -1).mean(1))
        return out

    def to_json(self, per_episode: bool = True) -> dict:
        out = {"model": self.model, "policy": self.policy, "seed": self.seed,
               "episodes": self.episodes, "steps": self.steps, "people": self.people,
               "summary": self.summary(), "stats": self.stats}
        if per_episode:
            out["per_episode"] = {"cumulative_reward": self.cumulative_reward.tolist(),
                                  "correct_predictions": self.correct_predictions.tolist(),
                                  "prediction_reward": self.cumulative_prediction_reward.tolist()}
        return out


def _inverse_cdf(cum: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Index drawn from rows of cumulative sums ``cum[..., K]`` with uniforms ``u[...]``.

    Returns the first j with cum[j] > u · cum[-1], which always has positive probability.
    """
    x = u[..., None] * cum[..., -1:]
    return np.minimum((x >= cum).sum(axis=-1), cum.shape[-1] - 1)


def _action_key(model, a):
    if is_sensor_model(model):
        key = tuple(sorted(int(e) for e in a))
        if model.has_movements and not any(e >= model.n_sensors for e in key):
            key = key + (model.n_sensors + model.default_movement,)
        return key
    return int(a)


def _choose(policy, B) -> list:
    if isinstance(policy, AlphaVectorPolicy) and B.ndim == 2:
        return [policy.actions[i] for i in policy.best(B)]
    if hasattr(policy, "batch"):
        return list(policy.batch(B))
    return [policy(b) for b in B]


def _coverage(model):
    from solvers.baselines import coverage_matrix

    try:
        return coverage_matrix(model)
    except ValueError:
        return None


def _seed_sequence(seed):
    if isinstance(seed, np.random.Generator):
        seed = int(seed.integers(2 ** 63))
    return np.random.SeedSequence(seed), seed


def simulate(model, policy, episodes: int = 100, steps: int = 50, seed=0, *, b0=None,
             record_beliefs: bool = False) -> SimulationResult:
    """Simulate ``policy`` in ``model`` for ``episodes`` seeded episodes of ``steps`` steps.

    Parameters
    ----------
    model : ActivePerceptionPOMDP, POMDP or MultiPersonModel
    policy : callable or SolveResult
        ``policy(b) -> action`` (see :mod:`solvers.baselines` for the protocol), an
        :class:`~apverify.results.AlphaVectorPolicy`, or a :class:`SolveResult` (turned into a
        policy by :func:`solvers.baselines.policy_from_result`).
    episodes, steps : int
    seed : int, None or numpy.random.Generator
        Recorded in the result (a Generator is first turned into an int seed).
    b0 : array_like, optional
        Initial belief (and distribution of s_0); the model's by default.
    record_beliefs : bool
        Keep every belief (memory E · (steps+1) · P · S floats).
    """
    if isinstance(policy, SolveResult):
        from solvers.baselines import policy_from_result

        policy = policy_from_result(model, policy)
    if isinstance(episodes, bool) or int(episodes) != episodes or episodes < 1:
        raise ValueError(f"episodes: expected an integer >= 1, found {episodes!r}")
    if isinstance(steps, bool) or int(steps) != steps or steps < 0:
        raise ValueError(f"steps: expected an integer >= 0, found {steps!r}")
    return _simulate(model, policy, int(episodes), int(steps), seed, b0, record_beliefs)


def simulate_multi(model, policy, people: int | None = None, episodes: int = 100, steps: int = 50,
                   seed=0, *, b0=None, record_beliefs: bool = False) -> SimulationResult:
    """Simulate several independent people (see :func:`simulate`).

    ``model`` is a :class:`~apverify.variants.MultiPersonModel`, or a single-person model and
    ``people``. The policy receives factored beliefs of shape (people, S).
    """
    multi = people_of(model) is not None
    if not multi or (people is not None and people != model.people):
        base = model.base if multi else model
        if people is None:
            raise ValueError("people: required when the model is a single-person model")
        model = multi_person(base, people)
    return simulate(model, policy, episodes, steps, seed, b0=b0, record_beliefs=record_beliefs)


class _Record:
    """What a simulation records, per episode, step and person: states, actions, observations, the
    belief and prediction rewards, whether the prediction was right, the belief's max, coverage and
    (optionally) the beliefs; filled by :meth:`record` after every update."""

    def __init__(self, model, E: int, steps: int, P: int, record_beliefs: bool):
        S = model.n_states
        self.feature = np.asarray(getattr(model, "feature_of_state", np.arange(S)), dtype=int)
        self.onehot = np.zeros((S, self.feature.max() + 1))
        self.onehot[np.arange(S), self.feature] = 1.0
        self.rho = model.belief_reward
        self.pwlc = np.asarray(self.rho.vectors, float) if isinstance(self.rho, PWLCReward) else None
        self.C = _coverage(model)
        self.states = np.zeros((E, steps + 1, P), dtype=int)
        self.action_index = np.zeros((E, steps), dtype=int)
        self.obs = np.zeros((E, steps, P), dtype=int)
        self.belief_reward = np.zeros((E, steps))
        self.prediction_reward = np.zeros((E, steps))
        self.correct = np.zeros((E, steps, P), dtype=bool)
        self.belief_max = np.zeros((E, steps + 1, P))
        self.covered = None if self.C is None else np.zeros((E, steps, P), dtype=bool)
        self.beliefs = np.zeros((E, steps + 1, P, S)) if record_beliefs else None
        self.initial_reward = np.zeros(E)
        self.zero_prob = 0

    def value(self, B):
        return np.zeros(B.shape[:-1]) if self.rho is None else np.asarray(self.rho.value(B), float)

    def record(self, rows, t, B, s) -> None:
        M = B @ self.onehot
        self.belief_max[rows, t] = M.max(axis=-1)
        if self.beliefs is not None:
            self.beliefs[rows, t] = B
        if t == 0:
            self.initial_reward[rows] = self.value(B).sum(axis=1)
            return
        hit = M.argmax(axis=-1) == self.feature[s]
        self.correct[rows, t - 1] = hit
        self.belief_reward[rows, t - 1] = self.value(B).sum(axis=1)
        if self.pwlc is None:
            self.prediction_reward[rows, t - 1] = hit.sum(axis=1)
        else:
            best = (B @ self.pwlc.T).argmax(axis=-1)
            self.prediction_reward[rows, t - 1] = self.pwlc[best, s].sum(axis=1)


def _action_indices(model, chosen, index) -> np.ndarray:
    """The index of each chosen action in ``model.action_list()``; a ValueError names a foreign one."""
    try:
        return np.array([index[_action_key(model, a)] for a in chosen], dtype=int)
    except (KeyError, TypeError):
        bad = next(a for a in chosen if _safe_key(model, a) not in index)
        raise ValueError(f"policy returned {bad!r}, which is not an action of {model.name}") from None


def _simulate(model, policy, E, steps, seed, b0, record_beliefs) -> SimulationResult:
    """Episodes in lock step (or one at a time for a policy with ``reset``): states, readings and the
    belief update per chosen action, recorded by :class:`_Record`."""
    t_start = time.perf_counter()
    multi = people_of(model) is not None
    P = model.people if multi else 1
    S = model.n_states
    acts = model.action_list()
    index = {_action_key(model, a): i for i, a in enumerate(acts)}
    b0 = np.asarray(model.initial_belief if b0 is None else b0, dtype=float)
    if b0.shape != (S,):
        raise ValueError(f"b0: expected {S} entries, found shape {b0.shape}")
    rec = _Record(model, E, steps, P, record_beliefs)
    C = rec.C

    ss, seed_used = _seed_sequence(seed)
    env_ss, pol_ss = ss.spawn(2)
    env = np.random.default_rng(env_ss)
    u0, ut, uz = env.random((E, P)), env.random((E, steps, P)), env.random((E, steps, P))
    tables: dict[int, tuple] = {}

    def table(ai):
        if ai not in tables:
            a = acts[ai]
            T = np.asarray(model.transition(a), float)
            O = np.asarray(model.observation(a), float)
            tables[ai] = (T, O, np.cumsum(T, axis=1), np.cumsum(O, axis=1))
        return tables[ai]

    def run(rows):
        rows = np.asarray(rows)
        n = rows.size
        B = np.tile(b0, (n, P, 1))
        s = _inverse_cdf(np.broadcast_to(np.cumsum(b0), (n, P, S)), u0[rows])
        rec.states[rows, 0] = s
        rec.record(rows, 0, B, s)
        for t in range(steps):
            ai = _action_indices(model, _choose(policy, B if multi else B[:, 0]), index)
            rec.action_index[rows, t] = ai
            for a_idx in np.unique(ai):
                sel = np.flatnonzero(ai == a_idx)
                T, O, cT, cO = table(int(a_idx))
                s_next = _inverse_cdf(cT[s[sel]], ut[rows[sel], t])
                z = _inverse_cdf(cO[s_next], uz[rows[sel], t])
                pred = B[sel] @ T
                B[sel], norm = normalize_posteriors(pred * O.T[z], pred)
                rec.zero_prob += int((norm <= 0).sum())
                s[sel] = s_next
                rec.obs[rows[sel], t] = z
                if C is not None:
                    rec.covered[rows[sel], t] = C[s_next, a_idx] >= 0.5
            rec.states[rows, t + 1] = s
            rec.record(rows, t + 1, B, s)

    if hasattr(policy, "reset"):
        for e, child in enumerate(pol_ss.spawn(E)):
            policy.reset(np.random.default_rng(child))
            run([e])
    else:
        run(np.arange(E))

    squeeze = (lambda x: x) if multi else (lambda x: None if x is None else x[..., 0] if x.ndim != 4 else x[:, :, 0])
    name = getattr(policy, "label", "") or type(policy).__name__
    return SimulationResult(
        model=model.name, policy=name, seed=seed_used, episodes=E, steps=steps, people=P,
        multi=multi, action_list=acts, states=squeeze(rec.states), action_index=rec.action_index,
        observations=squeeze(rec.obs), belief_reward=rec.belief_reward, prediction_reward=rec.prediction_reward,
        correct=squeeze(rec.correct), belief_max=squeeze(rec.belief_max), initial_reward=rec.initial_reward,
        covered=squeeze(rec.covered), beliefs=squeeze(rec.beliefs),
        stats={"seconds": time.perf_counter() - t_start, "zero_probability_updates": rec.zero_prob,
               "lockstep": not hasattr(policy, "reset")})


def _safe_key(model, a):
    try:
        return _action_key(model, a)
    except (TypeError, ValueError):
        return None
