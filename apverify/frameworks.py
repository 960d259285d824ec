r"""ρPOMDP and POMDP-IR, the two frameworks of active perception (paper Sections 4.1, 4.2 and 6).

Both frameworks are *views* over one model that supplies the dynamics — a
:class:`~apverify.model.POMDP` (actions are indices) or an
:class:`~apverify.model.ActivePerceptionPOMDP` (actions are sorted tuples of sensors): through
:class:`~apverify.dynamics_view.DynamicsView` they answer ``action_list()``, ``transition(a)``,
``observation(a)``, ``discount``, ``initial_belief`` like the model and add the reward of their
framework. No model is copied.

* :class:`RhoPOMDP` — ⟨S, A, Ω, T, O, Γρ, b0, h⟩: the immediate reward is a belief reward
  ρ(b) (plus an optional state reward Σ_s b(s) R(s, 𝐚) for hybrid tasks).
* :class:`POMDPIR` — actions are pairs ⟨𝐚_n, a_p⟩ of a normal action and a prediction action;
  prediction actions change neither states nor observations, and the reward is
  R(s, ⟨𝐚_n, a_p⟩) = R(s, 𝐚_n) + R(s, a_p) (the paper's pure active perception: R(s, 𝐚_n) = 0).

The reductions of Section 5 between the two, for models and policies, are in
:mod:`apverify.reductions`.

A POMDP-IR is also a plain POMDP with |A_n|·|A_p| joint actions (:meth:`POMDPIR.naive_pomdp`,
writable as a ``.pomdp`` file); the decomposed maximisation of Section 6 takes the max over a_p
apart (:meth:`POMDPIR.decomposed_reward`). Values of both frameworks, with the timing of rewards
spelled out, are computed by the exact engine, :mod:`solvers.tree`.

Tangent sets of ρ = −H (α_c(s) = ln c(s), ``DESIGN.md`` §2), the PWLC Γρ of Section 4.1, for
``--tangents per-state:K``: :func:`tangent_set_from_spec`; the approximation error
η = sup_b |ρ(b) − ρ̃(b)|: :func:`approximation_error`.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction

import numpy as np

from apverify.conventions import EXACT_TIES
from apverify.dynamics_view import DynamicsView, to_fraction_array
from apverify.kernel import is_sensor_model
from apverify.model import POMDP, is_exact
from apverify.rewards import BeliefReward, PWLCReward

__all__ = ["RhoPOMDP", "POMDPIR", "tangent_set_from_spec", "tangent_points", "approximation_error"]


def _as_reward_matrix(R, S: int, n: int, field: str) -> np.ndarray:
    R = np.asarray(R)
    if R.dtype != object:
        R = R.astype(float)
    if R.shape != (S, n):
        raise ValueError(f"{field}: expected shape ({S}, {n}), found {R.shape}")
    return R


def _zeros(S: int, n: int, exact: bool) -> np.ndarray:
    if exact:
        out = np.empty((S, n), dtype=object)
        out[...] = Fraction(0)
        return out
    return np.zeros((S, n))


class RhoPOMDP(DynamicsView):
    r"""A ρPOMDP ⟨S, A, Ω, T, O, Γρ, b0, h⟩ over ``model`` (Section 4.1).

    The immediate reward at belief b for action 𝐚 is

    .. math:: r(b, \mathbf a) = \rho(b) + \sum_s b(s) R(s, \mathbf a),

    where ρ(b) = max_{α ∈ Γρ} Σ_s b(s) α(s) when ρ is PWLC, and the state reward R is zero for
    the paper's pure active perception tasks (it defaults to ``model.R`` for a :class:`POMDP`, to
    zero for an :class:`ActivePerceptionPOMDP`).

    Parameters
    ----------
    model : POMDP or ActivePerceptionPOMDP
        The dynamics.
    rho : BeliefReward, optional
        ρ; ``model.belief_reward`` by default. ``None`` (a plain POMDP) means ρ ≡ 0, the PWLC
        reward with Γρ = {0}.
    state_reward : array_like, shape (S, A), optional
        R(s, 𝐚) for hybrid tasks.
    """

    #: What :mod:`apverify.kernel` reads: a ρPOMDP view (``rho``, ``state_reward``, ``gamma_rho``).
    framework = "rho"

    def __init__(self, model, rho: BeliefReward | None = None, state_reward=None, *, numeric=None):
        super().__init__(model, numeric)
        self.rho = model.belief_reward if rho is None else rho
        if self.rho is not None and not isinstance(self.rho, BeliefReward):
            raise TypeError(f"rho: expected a BeliefReward, found {type(self.rho).__name__}")
        S, A = model.n_states, len(self._actions)
        if state_reward is None:
            state_reward = getattr(model, "R", None)
            if state_reward is None:
                state_reward = _zeros(S, A, getattr(model, "exact", False))
        self._state_reward = _as_reward_matrix(state_reward, S, A, "state_reward")

    @property
    def is_pwlc(self) -> bool:
        """Whether ρ is PWLC (ρ ≡ 0 counts: Γρ = {0})."""
        return self.rho is None or bool(self.rho.is_pwlc)

    @property
    def gamma_rho(self) -> np.ndarray:
        """Γρ as a matrix (m, S); raises for a non-PWLC ρ."""
        if self.rho is None:
            return _zeros(1, self.n_states, getattr(self.model, "exact", False))
        if not self.rho.is_pwlc:
            raise ValueError(f"rho: {self.rho!r} is not PWLC; replace it by a tangent set "
                             "(apverify.frameworks.tangent_set_from_spec, e.g. 'per-state:2')")
        return self._cast(self.rho.vectors, "rho.vectors")

    @property
    def state_reward(self) -> np.ndarray:
        """R(s, 𝐚), shape (S, A)."""
        return self._cast(self._state_reward, "state_reward")

    @property
    def exact(self) -> bool:
        """Whether every number of the view is a ``Fraction`` (decidable without tolerance)."""
        if self._numeric is not None:
            return self._numeric == "exact"
        return (self._rational() and is_exact(self._state_reward)
                and (self.rho is None or (self.rho.is_pwlc and is_exact(self.rho.vectors))))

    def with_reward(self, rho: BeliefReward) -> "RhoPOMDP":
        """The same ρPOMDP with ρ replaced (e.g. by a tangent set of −H)."""
        return RhoPOMDP(self.model, rho, self._state_reward, numeric=self._numeric)

    def as_float(self) -> "RhoPOMDP":
        """A float64 view (ρ kept; a Fraction Γρ is cast)."""
        rho = self.rho
        if rho is not None and rho.is_pwlc and is_exact(rho.vectors):
            rho = PWLCReward(np.asarray(rho.vectors, dtype=float), rho.points)
        return RhoPOMDP(self.model, rho, self._state_reward, numeric="float")

    def as_exact(self) -> "RhoPOMDP":
        """A Fraction view; floats are read as decimals. Raises if ρ is not PWLC or a row no
        longer sums to 1 exactly."""
        if not self.is_pwlc:
            raise ValueError(f"exact arithmetic needs a PWLC ρ with rational vectors; found {self.rho!r}")
        rho = None if self.rho is None else PWLCReward(to_fraction_array(self.rho.vectors, "rho.vectors"))
        view = RhoPOMDP(self.model, rho, self._state_reward, numeric="exact")
        view._check_exact_rows()
        return view

    @property
    def belief_reward(self):
        """ρ (the :class:`~apverify.model.Model` protocol's name for :attr:`rho`), or None."""
        return self.rho

    def rho_values(self, B) -> np.ndarray:
        """ρ at each belief of ``B[..., S]`` (0 when ρ ≡ 0)."""
        B = np.asarray(B)
        if self.rho is None:
            return B @ _zeros(self.n_states, 1, B.dtype == object)[:, 0]
        if self.rho.is_pwlc:
            vals = B @ self.gamma_rho.T
            return vals.max(axis=-1)
        return self.rho.value(np.asarray(B, dtype=float))

    def reward(self, B, action) -> np.ndarray:
        """r(b, 𝐚) = ρ(b) + Σ_s b(s) R(s, 𝐚) at each belief of ``B[..., S]``."""
        B = np.asarray(B)
        return self.rho_values(B) + B @ self.state_reward[:, self.action_index(action)]

    def reward_matrix(self, B) -> np.ndarray:
        """r(b, 𝐚) for every action, shape (n, A)."""
        B = np.asarray(B)
        return self.rho_values(B)[:, None] + B @ self.state_reward

    def terminal_value(self, B) -> np.ndarray:
        """V_0(b) = ρ(b) (the paper's convention, ``terminal="rho"``)."""
        return self.rho_values(B)

    def to_pomdp(self) -> POMDP:
        """A :class:`POMDP` with these dynamics, R = the state reward and ρ as its belief reward."""
        flat = self.model.to_pomdp() if is_sensor_model(self.model) else self.model
        return POMDP(flat.T, flat.O, self._state_reward, discount=flat.discount,
                     initial_belief=flat.initial_belief, belief_reward=self.rho, states=flat.states,
                     actions=flat.actions, observations=flat.observations, atol=flat.atol,
                     name=f"{flat.name or 'model'} (rhoPOMDP)")

    def __repr__(self):
        return f"<RhoPOMDP over {self.model!r}, rho={self.rho!r}>"


_IDENT = re.compile(r"[^A-Za-z0-9_\-]")


class POMDPIR(DynamicsView):
    r"""A POMDP with information rewards (Section 4.2): actions ⟨𝐚_n, a_p⟩ ∈ A_n × A_p.

    Prediction actions change neither states nor observations; the reward is

    .. math:: R(s, \langle \mathbf a_n, a_p\rangle) = R(s, \mathbf a_n) + R(s, a_p),

    earned at the belief b where the prediction is made: Σ_s b(s) R(s, a_p) is a prediction of
    the *current* state, before the transition (as ρ(b) is in the ρPOMDP).

    Parameters
    ----------
    model : POMDP or ActivePerceptionPOMDP
        The dynamics; its normal actions are ``model.action_list()`` (its belief reward is
        ignored).
    prediction_rewards : array_like, shape (S, |A_p|)
        R(s, a_p); e.g. the identity for the paper's eq. (example), A_p = S.
    normal_rewards : array_like, shape (S, |A_n|), optional
        R(s, 𝐚_n); ``model.R`` for a :class:`POMDP`, zero for an active-perception model.
    prediction_names : sequence of str, optional
    """

    #: What :mod:`apverify.kernel` reads: a POMDP-IR view (``prediction_rewards``, ``normal_rewards``).
    framework = "ir"

    def __init__(self, model, prediction_rewards, normal_rewards=None, *, prediction_names=None,
                 numeric=None):
        super().__init__(model, numeric)
        S, A = model.n_states, len(self._actions)
        Rp = np.asarray(prediction_rewards)
        if Rp.ndim != 2 or Rp.shape[0] != S or Rp.shape[1] == 0:
            raise ValueError(f"prediction_rewards: expected shape ({S}, P) with P >= 1, found {Rp.shape}")
        self._prediction_rewards = _as_reward_matrix(Rp, S, Rp.shape[1], "prediction_rewards")
        if normal_rewards is None:
            normal_rewards = getattr(model, "R", None)
            if normal_rewards is None:
                normal_rewards = _zeros(S, A, getattr(model, "exact", False))
        self._normal_rewards = _as_reward_matrix(normal_rewards, S, A, "normal_rewards")
        P = Rp.shape[1]
        names = [f"p{j}" for j in range(P)] if prediction_names is None else [str(n) for n in prediction_names]
        if len(names) != P:
            raise ValueError(f"prediction_names: expected {P} names, found {len(names)}")
        self.prediction_names = names

    def _like(self, numeric):
        return POMDPIR(self.model, self._prediction_rewards, self._normal_rewards,
                       prediction_names=self.prediction_names, numeric=numeric)

    @property
    def n_predictions(self) -> int:
        return self._prediction_rewards.shape[1]

    def prediction_actions(self) -> list[int]:
        """A_p as indices 0..|A_p|−1."""
        return list(range(self.n_predictions))

    def joint_actions(self) -> list[tuple]:
        """A = A_n × A_p as pairs (normal action label, prediction index), normal-major."""
        return [(a, p) for a in self._actions for p in range(self.n_predictions)]

    @property
    def prediction_rewards(self) -> np.ndarray:
        """R(s, a_p), shape (S, |A_p|)."""
        return self._cast(self._prediction_rewards, "prediction_rewards")

    @property
    def normal_rewards(self) -> np.ndarray:
        """R(s, 𝐚_n), shape (S, |A_n|)."""
        return self._cast(self._normal_rewards, "normal_rewards")

    @property
    def state_reward(self) -> np.ndarray:
        """R(s, 𝐚_n) (the :class:`~apverify.model.Model` protocol's name for :attr:`normal_rewards`)."""
        return self.normal_rewards

    @property
    def belief_reward(self) -> PWLCReward:
        """ρ(b) = max_{a_p} Σ_s b(s) R(s, a_p): the PWLC belief reward the predictions amount to
        (Γρ = {R(·, a_p)}, REDUCE-POMDP-IR-ρ), so that V_0 of ``terminal="rho"`` is the best prediction."""
        return PWLCReward(self.prediction_rewards.T)

    @property
    def exact(self) -> bool:
        if self._numeric is not None:
            return self._numeric == "exact"
        return self._rational() and is_exact(self._prediction_rewards) and is_exact(self._normal_rewards)

    def as_float(self) -> "POMDPIR":
        return self._like("float")

    def as_exact(self) -> "POMDPIR":
        view = self._like("exact")
        view._check_exact_rows()
        return view

    # rewards ------------------------------------------------------------------------------------
    def prediction_reward(self, B) -> np.ndarray:
        """Σ_s b(s) R(s, a_p) for every a_p, shape ``B.shape[:-1] + (|A_p|,)``."""
        return np.asarray(B) @ self.prediction_rewards

    def best_prediction(self, B) -> np.ndarray:
        """argmax_{a_p} Σ_s b(s) R(s, a_p), the first of exactly equal maxima
        (:data:`apverify.conventions.EXACT_TIES`: its reward enters the value, which must be the max)."""
        return EXACT_TIES.first(self.prediction_reward(B), axis=-1)

    def prediction_value(self, B) -> np.ndarray:
        """max_{a_p} Σ_s b(s) R(s, a_p) — the terminal value V_0 of ``terminal="rho"``."""
        return self.prediction_reward(B).max(axis=-1)

    def reward(self, B, action) -> np.ndarray:
        """Σ_s b(s) [R(s, 𝐚_n) + R(s, a_p)] for the pair ``action = (𝐚_n, a_p)``."""
        a_n, a_p = action
        B = np.asarray(B)
        p = int(a_p)
        if not 0 <= p < self.n_predictions:
            raise ValueError(f"prediction action: expected an index in [0, {self.n_predictions}), found {a_p!r}")
        return B @ self.normal_rewards[:, self.action_index(a_n)] + B @ self.prediction_rewards[:, p]

    def joint_reward_matrix(self, B) -> np.ndarray:
        """Σ_s b(s) R(s, ⟨𝐚_n, a_p⟩) for every joint action (normal-major), shape (n, |A_n||A_p|)."""
        B = np.asarray(B)
        both = (B @ self.normal_rewards)[:, :, None] + self.prediction_reward(B)[:, None, :]
        return both.reshape(B.shape[0], -1)

    def decomposed_reward(self, B) -> np.ndarray:
        r"""Section 6's decomposed maximisation, shape (n, |A_n|):

        .. math:: \max_{a_p} \sum_s b(s) R(s, a_p) + \sum_s b(s) R(s, \mathbf a_n),

        the max over a_p taken once per belief instead of once per joint action.
        """
        B = np.asarray(B)
        return (B @ self.normal_rewards) + self.prediction_value(B)[:, None]

    # the naive joint-action POMDP ------------------------------------------------------------------
    def naive_pomdp(self) -> POMDP:
        """The POMDP with |A_n|·|A_p| joint actions and R[s, (𝐚_n, a_p)] = R(s, 𝐚_n) + R(s, a_p).

        Joint action ``i * |A_p| + p`` is ⟨normal action i, prediction p⟩, named
        ``"<normal>-<prediction>"``. It has no belief reward, so ``apverify.io.save_model`` can
        write it as a ``.pomdp`` file; its values use the state-reward convention V_0 = 0.
        """
        flat = self.model.to_pomdp() if is_sensor_model(self.model) else self.model
        P = self.n_predictions
        T = np.repeat(flat.T, P, axis=0)
        O = np.repeat(flat.O, P, axis=0)
        Rn, Rp = self._normal_rewards, self._prediction_rewards
        R = (Rn[:, :, None] + Rp[:, None, :]).reshape(self.n_states, -1)
        normal = [_IDENT.sub("_", str(a)) for a in flat.actions]
        names = [f"{n}-{_IDENT.sub('_', p)}" for n in normal for p in self.prediction_names]
        if len(set(names)) != len(names):
            names = None
        return POMDP(T, O, R, discount=flat.discount, initial_belief=flat.initial_belief,
                     states=flat.states, actions=names, observations=flat.observations, atol=flat.atol,
                     name=f"{flat.name or 'model'} (POMDP-IR, naive joint actions)")

    @classmethod
    def from_naive(cls, pomdp: POMDP, n_predictions: int | None = None) -> "POMDPIR":
        """Read a naive joint-action POMDP back as a POMDP-IR (the inverse of :meth:`naive_pomdp`).

        ``n_predictions`` defaults to the number of distinct ``-<prediction>`` name suffixes.
        T and O must not depend on a_p and R must be separable; R(s, a_p) is taken as
        R[s, (0, a_p)] and R(s, 𝐚_n) as R[s, (𝐚_n, 0)] − R[s, (0, 0)] (any split gives the same values).
        """
        A = pomdp.n_actions
        if n_predictions is None:
            suffixes = [name.rsplit("-", 1)[-1] for name in pomdp.actions if "-" in name]
            n_predictions = len(dict.fromkeys(suffixes)) if len(suffixes) == A else None
            if not n_predictions or A % n_predictions:
                raise ValueError("n_predictions: cannot infer |A_p| from the action names; give it")
        P = int(n_predictions)
        if P < 1 or A % P:
            raise ValueError(f"n_predictions: expected a divisor of {A} joint actions, found {P}")
        n = A // P
        T, O, R = (x.reshape((n, P) + x.shape[1:]) for x in (pomdp.T, pomdp.O, pomdp.R.T))
        for field, arr in (("T", T), ("O", O)):
            if not np.all(arr == arr[:, :1]):
                raise ValueError(f"{field}: depends on the prediction action; not a POMDP-IR")
        sep = R - R[:, :1] - R[:1, :] + R[:1, :1]
        if np.any(np.abs(np.asarray(sep, float)) > 1e-12):
            raise ValueError("R: not separable as R(s, a_n) + R(s, a_p); not a POMDP-IR")
        base = POMDP(T[:, 0], O[:, 0], (R[:, 0] - R[:1, 0]).T, discount=pomdp.discount,
                     initial_belief=pomdp.initial_belief, states=pomdp.states,
                     actions=[name.rsplit("-", 1)[0] for name in pomdp.actions[::P]]
                     if len(set(x.rsplit("-", 1)[0] for x in pomdp.actions[::P])) == n else None,
                     observations=pomdp.observations, atol=pomdp.atol, name=pomdp.name)
        names = [x.rsplit("-", 1)[-1] for x in pomdp.actions[:P]]
        return cls(base, R[0].T, prediction_names=names if len(set(names)) == P else None)

    def __repr__(self):
        return (f"<POMDPIR over {self.model!r}: {len(self._actions)} normal x "
                f"{self.n_predictions} prediction actions>")


# -- tangent sets of −H ----------------------------------------------------------------------------

def tangent_points(n_states: int, per_state: int) -> np.ndarray:
    """The paper's "K tangents per state" (Section 7), :func:`apverify.tangents.per_state_points`:
    c(s) = q_k and (1 − q_k)/(|S| − 1) elsewhere, q_k = 1/|S| + (1 − 1/|S|)·k/(K + 1);
    shape (|S|·K, S). One state gives the single point c = (1)."""
    if int(per_state) < 1:
        raise ValueError(f"per_state: expected K >= 1 tangents per state, found {per_state}")
    if int(n_states) == 1:
        return np.ones((1, 1))
    from apverify.tangents import per_state_points  # lazily: tangents pulls in sympy

    return np.asarray(per_state_points(int(n_states), int(per_state)), dtype=float)


def tangent_set_from_spec(spec: str, n_states: int, *, exact: bool = False) -> PWLCReward:
    """Γρ̃ of tangents α_c(s) = ln c(s) to ρ = −H at the points named by ``spec``
    (``"per-state:K"``, :func:`tangent_points`).

    With ``exact=True`` every ln c(s) is replaced by a rational within 1e-6
    (``Fraction.limit_denominator(10**6)``): still a PWLC ρ̃ — the equivalence theorems hold for
    any — but tangent only approximately.
    """
    m = re.fullmatch(r"\s*per-state\s*:\s*(\d+)\s*", str(spec))
    if not m or int(m.group(1)) < 1:
        raise ValueError(f"tangents: expected 'per-state:K' with K >= 1 (K tangents per state), found {spec!r}")
    points = tangent_points(n_states, int(m.group(1)))
    vectors = np.log(points)
    if exact:
        vectors = np.vectorize(lambda v: Fraction(v).limit_denominator(10 ** 6), otypes=[object])(vectors)
    return PWLCReward(vectors, points)


def approximation_error(rho: BeliefReward, rho_tilde: PWLCReward, *, seed=0) -> tuple[float, str]:
    """η = sup_b |ρ(b) − ρ̃(b)| for the bound |V^ρ_t − V^ρ̃_t| ≤ η Σ_{k=0}^{t} γ^k, and its source.

    The proven upper bound of :func:`apverify.tangent_error.approximation_error` (closed form
    for two states, certified by cell-vertex enumeration otherwise); when no bound is proven
    (or the certified method fails), the **sampled lower estimate** of
    :func:`apverify.tangent_error.eta_sampled` with ``seed``, labelled as such.
    """
    from apverify.tangent_error import approximation_error as eta_of, eta_sampled

    gamma = PWLCReward(np.asarray(rho_tilde.vectors, dtype=float), rho_tilde.points)
    try:
        res = eta_of(rho, gamma, seed=seed)
        if math.isfinite(res.bound):
            return float(res.bound), f"apverify.tangent_error ({res.method}, proven upper bound)"
    except (ValueError, RuntimeError, ArithmeticError):
        pass
    res = eta_sampled(rho, gamma, seed=seed)
    return float(res.value), f"sampled lower estimate over {res.evaluations} beliefs (seed {seed})"
