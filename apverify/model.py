"""Tabular POMDPs and active-perception POMDPs (paper Sections 3 and 6).

Conventions (``DESIGN.md`` §2):

* ``T[a, s, s']`` transition, ``O[a, s', z]`` observation, ``R[s, a]`` expected state reward,
  beliefs are 1-D arrays over states summing to 1.
* An :class:`ActivePerceptionPOMDP` keeps its observation model factored, one matrix
  ``O_i[s', z_i]`` per sensor, or a joint table ``P[s', z_1, ..., z_N]`` for correlated sensors.
  Its actions are sets of sensors, represented as sorted tuples of element indices.
* Arrays of ``fractions.Fraction`` (``dtype=object``) are kept as they are, so that small models
  given with rational entries can be evaluated exactly; validation then compares sums exactly.

Validation happens at construction, and every error names the field, the index, the expected
and the found value (:class:`ModelError`).
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction
from typing import Any, Iterable, Protocol, Sequence, runtime_checkable

import numpy as np

from apverify.conventions import BUDGET_MODES, feasible_sizes
from apverify.rewards import BeliefReward, NegativeEntropy
from apverify.sensor_sets import SensorSets

__all__ = [
    "Model",
    "ModelError",
    "POMDP",
    "ActivePerceptionPOMDP",
    "DEFAULT_ATOL",
    "is_exact",
]

#: Default tolerance on row sums of stochastic matrices. Model files carry 6 decimals
#: (Cassandra's files print ``%f``), so a row may be off by ~1e-6 times its length.
DEFAULT_ATOL = 1e-5


class ModelError(ValueError):
    """A model failed validation.

    Attributes
    ----------
    field : str
        The field, e.g. ``"T"`` or ``"sensors[2]"``.
    index : tuple or None
        The offending index into the field (``None`` for whole-field errors).
    expected, found : str
        What was expected and what was found, as text.
    """

    def __init__(self, field: str, index, expected: str, found: str):
        self.field = field
        self.index = index
        self.expected = expected
        self.found = found
        where = field if index is None else f"{field}[{_fmt_index(index)}]"
        super().__init__(f"{where}: expected {expected}, found {found}")


def _fmt_index(index) -> str:
    if isinstance(index, tuple):
        return ", ".join(":" if i is None else str(i) for i in index)
    return str(index)


def is_exact(arr) -> bool:
    """True when ``arr`` holds Python numbers (``Fraction``/``int``) rather than floats."""
    return isinstance(arr, np.ndarray) and arr.dtype == object


def _as_array(field: str, value, ndim: int | None = None) -> np.ndarray:
    """Convert to an array; keep Fractions as ``object`` dtype, anything else as float64."""
    if value is None:
        raise ModelError(field, None, "an array", "None")
    arr = np.asarray(value)
    if arr.dtype == object:
        flat = arr.reshape(-1)
        if all(isinstance(v, (Fraction, int)) and not isinstance(v, bool) for v in flat):
            arr = np.vectorize(Fraction, otypes=[object])(arr) if arr.size else arr
        else:
            try:
                arr = arr.astype(float)
            except (TypeError, ValueError) as exc:
                raise ModelError(field, None, "numbers", f"non-numeric entries ({exc})") from None
    elif arr.dtype.kind in "biuf":
        arr = arr.astype(float)
    else:
        raise ModelError(field, None, "numbers", f"dtype {arr.dtype}")
    if ndim is not None and arr.ndim != ndim:
        raise ModelError(field, None, f"{ndim} dimensions", f"shape {arr.shape}")
    if not is_exact(arr):
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            idx = tuple(int(i) for i in bad[0])
            raise ModelError(field, idx, "a finite number", str(arr[idx]))
    return arr


def _check_nonnegative(field: str, arr: np.ndarray) -> None:
    neg = np.argwhere(np.vectorize(lambda v: v < 0, otypes=[bool])(arr) if is_exact(arr) else arr < 0)
    if neg.size:
        idx = tuple(int(i) for i in neg[0])
        raise ModelError(field, idx, "a probability >= 0", str(arr[idx]))


def _check_stochastic(field: str, arr: np.ndarray, atol: float) -> None:
    """Every slice along the last axis must be a distribution."""
    _check_nonnegative(field, arr)
    if arr.shape[-1] == 0:
        raise ModelError(field, None, "a non-empty last axis", f"shape {arr.shape}")
    sums = np.asarray(arr.sum(axis=-1), dtype=object if is_exact(arr) else float)
    flat = np.atleast_1d(sums)
    if is_exact(arr):
        badmask = np.vectorize(lambda v: v != 1, otypes=[bool])(flat)
    else:
        badmask = np.abs(flat - 1.0) > atol
    bad = np.argwhere(badmask)
    if bad.size:
        pos = tuple(int(i) for i in bad[0]) if sums.ndim else ()
        found = sums[pos] if sums.ndim else sums
        raise ModelError(field, pos + (None,), f"a row summing to 1 (atol {atol:g})", f"sum {found}")


def _check_names(field: str, names, n: int) -> list[str]:
    if names is None:
        return [str(i) for i in range(n)]
    names = [str(x) for x in names]
    if len(names) != n:
        raise ModelError(field, None, f"{n} names", f"{len(names)}")
    if len(set(names)) != n:
        dup = next(x for x in names if names.count(x) > 1)
        raise ModelError(field, None, "distinct names", f"duplicate {dup!r}")
    return names


def _check_belief(field: str, b, n_states: int, atol: float, exact: bool = False) -> np.ndarray:
    if b is None:  # uniform, in the model's arithmetic
        if exact:
            return np.array([Fraction(1, n_states)] * n_states, dtype=object)
        return np.full(n_states, 1.0 / n_states)
    arr = _as_array(field, b, ndim=1)
    if arr.shape[0] != n_states:
        raise ModelError(field, None, f"{n_states} entries", f"{arr.shape[0]}")
    _check_stochastic(field, arr, atol)
    return arr


def _check_discount(discount) -> float | Fraction:
    if isinstance(discount, Fraction):
        d = discount
    else:
        try:
            d = float(discount)
        except (TypeError, ValueError):
            raise ModelError("discount", None, "a number in (0, 1]", repr(discount)) from None
    if not (0 < d <= 1) or (isinstance(d, float) and not math.isfinite(d)):
        raise ModelError("discount", None, "a number in (0, 1]", str(discount))
    return d


@runtime_checkable
class Model(Protocol):
    """What a solver, evaluator, check or command may ask of a model or a view of one.

    :class:`POMDP`, :class:`ActivePerceptionPOMDP` and the views of :mod:`apverify.frameworks`
    (:class:`~apverify.frameworks.RhoPOMDP`, :class:`~apverify.frameworks.POMDPIR`) satisfy it:

    * ``n_states``, ``discount``, ``initial_belief``, ``exact`` (every number a ``Fraction``);
    * ``action_list()`` — the actions (indices, sensor tuples); ``transition(a)`` (S, S) and
      ``observation(a)`` (S, Z_a), rows distributions;
    * ``belief_reward`` — ρ as a :class:`~apverify.rewards.BeliefReward`, or ``None``;
      ``state_reward`` — R(s, a) as an (S, |A|) array, or ``None``;
    * ``unwrap()`` — the :class:`POMDP` or :class:`ActivePerceptionPOMDP` that holds the dynamics
      (the model itself, or the model under a view): the one way to unwrap.

    ``apverify.testing.check_model`` checks a user's model against it.
    """

    n_states: int
    discount: Any
    initial_belief: Any
    belief_reward: Any

    def action_list(self) -> list: ...

    def transition(self, action) -> np.ndarray: ...

    def observation(self, action) -> np.ndarray: ...

    def unwrap(self): ...


class POMDP:
    """A validated tabular POMDP.

    Parameters
    ----------
    T : array_like, shape (A, S, S)
        ``T[a, s, s'] = Pr(s' | s, a)``.
    O : array_like, shape (A, S, Z)
        ``O[a, s', z] = Pr(z | s', a)``.
    R : array_like, shape (S, A), optional
        Expected immediate state reward. Zero when omitted (pure belief-reward model).
    discount : float
        γ in (0, 1].
    initial_belief : array_like, shape (S,), optional
        ``b0``; uniform when omitted.
    belief_reward : BeliefReward, optional
        A reward on beliefs ρ(b) (ρPOMDP); added to the state reward.
    states, actions, observations : sequence of str, optional
        Names; indices as strings when omitted.
    atol : float
        Tolerance on row sums (ignored for exact ``Fraction`` models, which must sum to 1 exactly).
    name : str, optional
        A label for reports.
    """

    def __init__(self, T, O, R=None, *, discount, initial_belief=None, belief_reward=None,
                 states=None, actions=None, observations=None, atol: float = DEFAULT_ATOL,
                 name: str | None = None):
        T = _as_array("T", T, ndim=3)
        A, S, S2 = T.shape
        if S != S2 or S == 0 or A == 0:
            raise ModelError("T", None, "shape (A, S, S) with A, S >= 1", f"shape {T.shape}")
        _check_stochastic("T", T, atol)
        O = _as_array("O", O, ndim=3)
        if O.shape[:2] != (A, S) or O.shape[2] == 0:
            raise ModelError("O", None, f"shape ({A}, {S}, Z)", f"shape {O.shape}")
        _check_stochastic("O", O, atol)
        if R is None:
            R = np.zeros((S, A), dtype=object) if is_exact(T) else np.zeros((S, A))
            if is_exact(T):
                R[...] = Fraction(0)
        R = _as_array("R", R, ndim=2)
        if R.shape != (S, A):
            raise ModelError("R", None, f"shape ({S}, {A})", f"shape {R.shape}")
        if belief_reward is not None and not isinstance(belief_reward, BeliefReward):
            raise ModelError("belief_reward", None, "a BeliefReward", type(belief_reward).__name__)
        self.T, self.O, self.R = T, O, R
        self.discount = _check_discount(discount)
        self.initial_belief = _check_belief("initial_belief", initial_belief, S, atol, is_exact(T))
        self.belief_reward = belief_reward
        self.states = _check_names("states", states, S)
        self.actions = _check_names("actions", actions, A)
        self.observations = _check_names("observations", observations, O.shape[2])
        self.atol = atol
        self.name = name

    # sizes -------------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return self.T.shape[1]

    @property
    def n_actions(self) -> int:
        return self.T.shape[0]

    @property
    def n_observations(self) -> int:
        return self.O.shape[2]

    @property
    def exact(self) -> bool:
        """True when the model's arrays hold ``Fraction`` entries."""
        return is_exact(self.T)

    def transition(self, a: int) -> np.ndarray:
        """``T[a]``, shape (S, S)."""
        return self.T[a]

    def action_list(self) -> list[int]:
        """The actions, as indices (``ActivePerceptionPOMDP.action_list`` gives sensor sets;
        ``actions`` holds their names)."""
        return list(range(self.n_actions))

    @property
    def state_reward(self) -> np.ndarray:
        """R(s, a), shape (S, A) (the :class:`Model` protocol's name for ``R``)."""
        return self.R

    def unwrap(self) -> "POMDP":
        """The model itself (:class:`Model` protocol)."""
        return self

    def observation(self, a: int) -> np.ndarray:
        """``O[a]``, shape (S, Z)."""
        return self.O[a]

    def to_float(self) -> "POMDP":
        """A float64 copy of an exact model (the model itself when already float)."""
        if not self.exact:
            return self
        return POMDP(self.T.astype(float), self.O.astype(float), self.R.astype(float),
                     discount=float(self.discount), initial_belief=self.initial_belief.astype(float),
                     belief_reward=self.belief_reward, states=self.states, actions=self.actions,
                     observations=self.observations, atol=self.atol, name=self.name)

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        return (f"<POMDP{label}: {self.n_states} states, {self.n_actions} actions, "
                f"{self.n_observations} observations, discount {self.discount}>")


class ActivePerceptionPOMDP:
    """An active-perception POMDP: choose a set of at most (or exactly) K of N sensors per step.

    The ground set of the set functions of the paper is ``range(n_elements)``: elements
    ``0..N-1`` are sensors and, for a mobile robot, elements ``N..N+M-1`` are the M movement
    actions. A feasible action is a sorted tuple of elements with at most ``budget`` sensors
    (exactly ``budget`` when ``budget_mode == "exactly"``) and, with movements, exactly one
    movement — the partition matroid of the paper's Section 6.4. Sets without a movement (the
    partition matroid's independent sets that the greedy algorithm passes through) use
    ``default_movement``.

    Parameters
    ----------
    transition : array_like, shape (S, S) or (M, S, S)
        ``Pr(s' | s)`` (sensor selection does not affect the state), or ``Pr(s' | s, m)`` for
        movement action m of a mobile robot.
    sensors : sequence of array_like, shape (S, n_i) each, optional
        ``O_i[s', z_i]``, conditionally independent given s'. Derived from ``joint_observation``
        (as its marginals) when that is given instead.
    budget : int
        K.
    budget_mode : {"at_most", "exactly"}
        The paper's A = {𝔞 : |𝔞| ≤ K} (``"at_most"``) or |𝔞| = K.
    discount : float
        γ; the paper uses 0.99.
    initial_belief : array_like, optional
        Uniform when omitted.
    belief_reward : BeliefReward, optional
        ρ; negative entropy (ρ(b) = Σ b ln b) when omitted.
    joint_observation : array_like, shape (S, n_1, ..., n_N), optional
        ``Pr(z_1, ..., z_N | s')`` for correlated sensors (XOR, occlusion). When given, a set of
        sensors observes the marginal of its readings.
    states, sensor_names, movement_names : sequence of str, optional
    default_movement : int
        Movement used by element sets that contain none.
    atol : float
    name : str, optional
    """

    def __init__(self, transition, sensors=None, *, budget: int, budget_mode: str = "at_most",
                 discount=0.99, initial_belief=None, belief_reward: BeliefReward | None = None,
                 joint_observation=None, states=None, sensor_names=None, movement_names=None,
                 default_movement: int = 0, atol: float = DEFAULT_ATOL, name: str | None = None):
        T = _as_array("transition", transition)
        if T.ndim == 2:
            T = T[None]
            self.has_movements = False
        elif T.ndim == 3:
            self.has_movements = True
        else:
            raise ModelError("transition", None, "shape (S, S) or (M, S, S)", f"shape {T.shape}")
        M, S, S2 = T.shape
        if S != S2 or S == 0 or M == 0:
            raise ModelError("transition", None, "square matrices over S >= 1 states", f"shape {T.shape}")
        if states is not None and not isinstance(states, (int, np.integer)) and len(states) != S:
            # the states are named: the transition is the odd one out, not the first sensor
            n = len(states)
            raise ModelError("transition", None, f"shape ({n}, {n}) for the {n} states named in states",
                             f"shape {T.shape if self.has_movements else T.shape[1:]}")
        _check_stochastic("transition", T, atol)
        self.T = T

        if joint_observation is not None:
            J = _as_array("joint_observation", joint_observation)
            if J.ndim < 2 or J.shape[0] != S:
                raise ModelError("joint_observation", None, f"shape ({S}, n_1, ..., n_N)", f"shape {J.shape}")
            _check_nonnegative("joint_observation", J)
            flat = J.reshape(S, -1)
            _check_stochastic("joint_observation", flat, atol)
            self.joint_observation = J
            N = J.ndim - 1
            marg = [J.sum(axis=tuple(ax for ax in range(1, N + 1) if ax != i + 1)) for i in range(N)]
            if sensors is not None:
                given = [_as_array(f"sensors[{i}]", o, ndim=2) for i, o in enumerate(sensors)]
                if len(given) != N:
                    raise ModelError("sensors", None, f"{N} sensors (as in joint_observation)", f"{len(given)}")
                for i, (g, m) in enumerate(zip(given, marg)):
                    if g.shape != m.shape or not _close(g, m, atol):
                        raise ModelError(f"sensors[{i}]", None, "the marginal of joint_observation",
                                         "a different matrix")
            self.sensors = marg
        else:
            if sensors is None or len(sensors) == 0:
                raise ModelError("sensors", None, "at least one sensor matrix O_i[s', z_i]", "none")
            self.joint_observation = None
            self.sensors = []
            for i, o in enumerate(sensors):
                o = _as_array(f"sensors[{i}]", o, ndim=2)
                if o.shape[0] != S or o.shape[1] == 0:
                    raise ModelError(f"sensors[{i}]", None, f"shape ({S}, n_{i})", f"shape {o.shape}")
                _check_stochastic(f"sensors[{i}]", o, atol)
                self.sensors.append(o)
        N = len(self.sensors)

        if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)):
            raise ModelError("budget", None, "an integer K", repr(budget))
        if not 0 <= budget <= N:
            raise ModelError("budget", None, f"0 <= K <= {N} (number of sensors)", str(budget))
        if budget_mode not in BUDGET_MODES:
            raise ModelError("budget_mode", None, " or ".join(BUDGET_MODES), repr(budget_mode))
        self.budget = int(budget)
        self.budget_mode = budget_mode
        self.discount = _check_discount(discount)
        self.initial_belief = _check_belief("initial_belief", initial_belief, S, atol, is_exact(T))
        if belief_reward is None:
            belief_reward = NegativeEntropy()
        if not isinstance(belief_reward, BeliefReward):
            raise ModelError("belief_reward", None, "a BeliefReward", type(belief_reward).__name__)
        self.belief_reward = belief_reward
        self.states = _check_names("states", states, S)
        self.sensor_names = _check_names("sensor_names", sensor_names, N)
        if not self.has_movements and movement_names is not None:
            raise ModelError("movement_names", None, "no names (transition has no movement axis)",
                             f"{len(movement_names)} names")
        self.movement_names = _check_names("movement_names", movement_names, M) if self.has_movements else []
        if not 0 <= default_movement < M:
            raise ModelError("default_movement", None, f"an index in [0, {M})", str(default_movement))
        self.default_movement = int(default_movement)
        self.atol = atol
        self.name = name
        self._obs_cache: dict[tuple[int, ...], np.ndarray] = {}

    # sizes -------------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return self.T.shape[1]

    @property
    def n_sensors(self) -> int:
        return len(self.sensors)

    @property
    def n_movements(self) -> int:
        return self.T.shape[0] if self.has_movements else 0

    @property
    def n_elements(self) -> int:
        """Size of the ground set: sensors, then movements."""
        return self.n_sensors + self.n_movements

    @property
    def exact(self) -> bool:
        return is_exact(self.T)

    @property
    def sensor_sizes(self) -> list[int]:
        return [o.shape[1] for o in self.sensors]

    # actions -----------------------------------------------------------------------------
    def split(self, elements: Iterable[int]) -> tuple[tuple[int, ...], int]:
        """Split an element set into (sorted sensors, movement index)."""
        elements = sorted(set(int(e) for e in elements))
        N = self.n_sensors
        for e in elements:
            if not 0 <= e < self.n_elements:
                raise ModelError("action", None, f"elements in [0, {self.n_elements})", str(e))
        sensors = tuple(e for e in elements if e < N)
        moves = [e - N for e in elements if e >= N]
        if len(moves) > 1:
            raise ModelError("action", None, "at most one movement", f"movements {moves}")
        return sensors, (moves[0] if moves else self.default_movement)

    def is_feasible(self, elements: Iterable[int]) -> bool:
        """Whether a set of elements is an action (|sensors| within budget, one movement if any)."""
        elements = set(elements)
        sensors = [e for e in elements if e < self.n_sensors]
        moves = [e for e in elements if e >= self.n_sensors]
        if len(sensors) not in feasible_sizes(self.budget, self.budget_mode):
            return False
        return len(moves) == 1 if self.has_movements else not moves

    def sensor_sets(self) -> list[tuple[int, ...]]:
        """Feasible sensor sets, by size then lexicographically (a list: C(N, ≤K) tuples; see
        :meth:`sensor_set_space` for the implicit sequence)."""
        return list(self.sensor_set_space())

    def sensor_set_space(self) -> SensorSets:
        """The feasible sensor sets as an implicit sequence (length, index ↔ set, blocks),
        in :meth:`sensor_sets` order, without listing them."""
        K = self.budget
        key = (self.n_sensors, K, self.budget_mode)
        hit = self.__dict__.get("_sensor_set_space")
        if hit is None or hit[0] != key:
            hit = self._sensor_set_space = (key, SensorSets(self.n_sensors, feasible_sizes(K, self.budget_mode)))
        return hit[1]

    def action_at(self, index: int) -> tuple[int, ...]:
        """``action_list()[index]`` without building the list."""
        space = self.sensor_set_space()
        m, i = divmod(int(index), len(space))
        if not 0 <= index < self.n_actions:
            raise IndexError(f"action index {index} out of range for {self.n_actions} actions")
        return space[i] + ((self.n_sensors + m,) if self.has_movements else ())

    def actions(self) -> list[tuple[int, ...]]:
        """Every feasible action as a sorted tuple of elements.

        Without movements: the sensor sets. With movements: each sensor set plus one movement.
        """
        sets = self.sensor_sets()
        if not self.has_movements:
            return sets
        N = self.n_sensors
        return [c + (N + m,) for m in range(self.n_movements) for c in sets]

    @property
    def n_actions(self) -> int:
        return len(self.sensor_set_space()) * max(1, self.n_movements)

    def action_list(self) -> list[tuple[int, ...]]:
        """Same as :meth:`actions` (the common name with :class:`POMDP`)."""
        return self.actions()

    #: No state reward (the :class:`Model` protocol): the reward is ``belief_reward`` alone.
    state_reward = None

    def unwrap(self) -> "ActivePerceptionPOMDP":
        """The model itself (:class:`Model` protocol)."""
        return self

    def action_name(self, action: Sequence[int]) -> str:
        sensors, move = self.split(action)
        parts = [self.sensor_names[i] for i in sensors] or ["none"]
        if self.has_movements:
            parts = [f"move:{self.movement_names[move]}"] + parts
        return "+".join(parts)

    # dynamics ----------------------------------------------------------------------------
    def transition(self, action: Sequence[int] = ()) -> np.ndarray:
        """``Pr(s' | s, 𝔞)``, shape (S, S): depends on the movement only."""
        return self.T[self.split(action)[1]]

    def observation_matrix(self, action: Sequence[int]) -> np.ndarray:
        """``Pr(𝐳 | s', 𝔞)``, shape (S, Z_𝔞), joint readings of the selected sensors.

        Column index is the mixed-radix number of the readings in sensor order (the first
        selected sensor most significant), as :meth:`observation_labels` lists them. The empty
        set has a single, uninformative observation.
        """
        sensors, _ = self.split(action)
        cached = self._obs_cache.get(sensors)
        if cached is not None:
            return cached
        S = self.n_states
        if self.joint_observation is not None:
            N = self.n_sensors
            drop = tuple(ax + 1 for ax in range(N) if ax not in sensors)
            marg = self.joint_observation.sum(axis=drop) if drop else self.joint_observation
            if drop and marg.dtype != object:
                # a sum of probabilities rounds above 1 by an ulp when one reading takes all the mass
                # (the empty set: 1.0000000000000002); a probability is at most 1, or the .pomdp of
                # its reduction is refused by every reader, pomdp-solve's and ours (issue 24)
                marg = np.minimum(marg, 1.0)
            out = marg.reshape(S, -1)
        else:
            out = np.ones((S, 1), dtype=self.T.dtype)
            if self.exact:
                out[...] = Fraction(1)
            for i in sensors:
                o = self.sensors[i]
                out = (out[:, :, None] * o[:, None, :]).reshape(S, -1)
        out.setflags(write=False)
        self._obs_cache[sensors] = out
        return out

    def observation(self, action: Sequence[int]) -> np.ndarray:
        """Alias of :meth:`observation_matrix`, matching :meth:`POMDP.observation`."""
        return self.observation_matrix(action)

    def observation_labels(self, action: Sequence[int]) -> list[tuple[int, ...]]:
        """Readings ``(z_i for i in sensors)`` of each column of :meth:`observation_matrix`."""
        sensors, _ = self.split(action)
        return list(itertools.product(*[range(self.sensors[i].shape[1]) for i in sensors]))

    def is_conditionally_independent(self, atol: float | None = None) -> tuple[bool, str]:
        """Whether sensors are conditionally independent given the state (paper, eq. 16).

        Returns ``(holds, reason)``. Factored models hold by construction; a joint table is
        compared with the product of its marginals.
        """
        if self.joint_observation is None:
            return True, "observation model is factored: one matrix per sensor"
        atol = self.atol if atol is None else atol
        J = self.joint_observation.reshape(self.n_states, -1)
        indep = np.ones((self.n_states, 1))
        for o in self.sensors:
            indep = (indep[:, :, None] * np.asarray(o, float)[:, None, :]).reshape(self.n_states, -1)
        gap = np.abs(np.asarray(J, float) - indep)
        worst = float(gap.max())
        if worst <= atol:
            return True, f"joint table equals the product of marginals (max gap {worst:.3g})"
        s, col = np.unravel_index(int(gap.argmax()), gap.shape)
        z = np.unravel_index(col, [o.shape[1] for o in self.sensors])
        return False, (f"Pr(z|s') differs from the product of sensor marginals by {worst:.4g} "
                       f"at s'={self.states[s]}, z={tuple(int(v) for v in z)}")

    # flattening --------------------------------------------------------------------------
    def to_pomdp(self) -> POMDP:
        """The flat POMDP with one action per feasible set and joint observations.

        The observation axis has ``max_𝔞 Z_𝔞`` entries; action 𝔞 uses the first ``Z_𝔞`` of them
        (in :meth:`observation_labels` order), the rest have probability 0. The belief reward is
        carried over; the state reward is zero.
        """
        acts = self.actions()
        S = self.n_states
        mats = [self.observation_matrix(a) for a in acts]
        Z = max(m.shape[1] for m in mats)
        dtype = self.T.dtype
        O = np.zeros((len(acts), S, Z), dtype=dtype)
        if self.exact:
            O[...] = Fraction(0)
        for k, m in enumerate(mats):
            O[k, :, : m.shape[1]] = m
        T = np.stack([self.transition(a) for a in acts])
        return POMDP(T, O, None, discount=self.discount, initial_belief=self.initial_belief,
                     belief_reward=self.belief_reward, states=self.states,
                     actions=[self.action_name(a) for a in acts],
                     observations=[f"z{i}" for i in range(Z)], atol=self.atol, name=self.name)

    def __repr__(self) -> str:
        label = f" {self.name!r}" if self.name else ""
        mv = f", {self.n_movements} movements" if self.has_movements else ""
        return (f"<ActivePerceptionPOMDP{label}: {self.n_states} states, {self.n_sensors} sensors{mv}, "
                f"budget {self.budget} ({self.budget_mode}), {self.n_actions} actions>")


def _close(a: np.ndarray, b: np.ndarray, atol: float) -> bool:
    if is_exact(a) and is_exact(b):
        return bool(np.all(a == b))
    return bool(np.allclose(np.asarray(a, float), np.asarray(b, float), atol=atol, rtol=0))
