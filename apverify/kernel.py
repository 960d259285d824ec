r"""The model protocol compiled once: every solver's one view of a model.

:func:`compile_model` reads an object that satisfies :class:`apverify.model.Model` — a plain
:class:`~apverify.model.POMDP`, an :class:`~apverify.model.ActivePerceptionPOMDP`, a framework view
(:class:`~apverify.frameworks.RhoPOMDP`, :class:`~apverify.frameworks.POMDPIR`) or any object with
the same accessors, subclass or not — into a :class:`Kernel`. The kernel reads *attributes*, never
types:

* **Framework** — ``model.framework``: ``"rho"`` (a ρPOMDP view: ``rho``, ``state_reward``,
  ``gamma_rho``), ``"ir"`` (a POMDP-IR view: ``prediction_rewards``, ``normal_rewards``), absent or
  None (a model: ``belief_reward``, ``state_reward``). A view also answers ``exact``,
  ``as_exact()``, ``as_float()``; its dynamics are ``unwrap()``'s.
* **Sensor selection** — the dynamics model has ``n_sensors`` and ``budget`` (the paper's
  A = {𝔞 : |𝔞| ≤ K}; ``budget_mode`` "at_most" by default; ``n_movements`` and
  ``default_movement`` for a mobile robot, Section 6.4): actions are sorted tuples of elements
  (sensors ``0..N-1``, then movements), ``transition(𝔞)`` and ``observation(𝔞)`` answer every
  subset with at most one movement, and the feasible sets stay *implicit* (walked in blocks, never
  listed). ``sensors`` (one O_i[s', z_i] per sensor; by default the single-sensor observations) and
  ``joint_observation`` (None: conditionally independent sensors) serve the factored backups.
  Otherwise actions are ``action_list()``'s, addressed by their index.

It holds the transition and observation kernel of each action (cached, built on demand, in float64
or exact ``Fraction`` arithmetic), ρ and R, and the terminal value V_0 with the convention resolved
once (:func:`apverify.conventions.resolve_terminal`; ``"rho"`` on a model without a belief reward
is refused there, in one line): as values (:meth:`Kernel.terminal_values`) and, where V_0 is PWLC,
as α-vectors (:meth:`Kernel.terminal_vectors`). :func:`bayes_update` is **the** Bayes update of the
toolkit (batched, float and Fraction)

.. math:: u_{\mathbf z}(s') = \sum_s b(s) T(s, s') O(s', \mathbf z), \qquad
          \Pr(\mathbf z \mid b, \mathfrak a) = \textstyle\sum_{s'} u_{\mathbf z}(s'), \qquad
          b^{\mathfrak a, \mathbf z} = u_{\mathbf z} / \Pr(\mathbf z \mid b, \mathfrak a),

and :meth:`Kernel.expand` **the** level expansion of every belief tree (the exact engine's levels,
its policy trees, :func:`apverify.beliefs.belief_tree`).
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction
from math import comb
from typing import Iterator

import numpy as np

from apverify.conventions import feasible_sizes, resolve_terminal
from apverify.errors import ResourceLimitExceeded, TreeTooLarge, UsageError
from apverify.model import is_exact
from apverify.sensor_sets import SensorSets

__all__ = ["Kernel", "compile_model", "bayes_update", "normalize_posteriors", "framework_of", "is_sensor_model", "people_of", "n_sets_up_to",
           "readings_sum", "sets_of_size", "sets_up_to", "to_fraction", "to_fraction_array"]

#: The framework views the kernel reads (``model.framework``).
FRAMEWORKS = ("rho", "ir")


def n_sets_up_to(n: int, k: int) -> int:
    """Σ_{j ≤ k} C(n, j): the number of subsets of at most k of n elements."""
    return sum(comb(n, j) for j in range(min(k, n) + 1))


def readings_sum(reading_counts, k: int, sizes=None) -> int:
    """Σ_𝔞 |Z_𝔞| = Σ_𝔞 Π_{i∈𝔞} n_i over the sets of at most k sensors (only the set sizes in ``sizes``,
    when given): the children of one belief under every such set, from the sensors' reading counts
    n_i by the elementary symmetric polynomials e_j(n), never by listing the sets."""
    e = [1] + [0] * int(k)
    for z in reading_counts:
        for j in range(int(k), 0, -1):
            e[j] += e[j - 1] * int(z)
    return int(sum(e[j] for j in (range(int(k) + 1) if sizes is None else sizes) if 0 <= j <= k))


def sets_of_size(n: int, k: int, block: int = 4096) -> Iterator[list[tuple[int, ...]]]:
    """The k-subsets of range(n) in lexicographic order, in blocks of at most ``block`` tuples."""
    it = itertools.combinations(range(n), k)
    while True:
        chunk = list(itertools.islice(it, block))
        if not chunk:
            return
        yield chunk


def sets_up_to(n: int, k: int, block: int = 4096) -> Iterator[list[tuple[int, ...]]]:
    """Every subset of at most k of n elements, by size then lexicographically, in blocks."""
    for j in range(min(k, n) + 1):
        yield from sets_of_size(n, j, block)


def to_fraction(x) -> Fraction:
    """A number as a Fraction; floats are read as their shortest decimal (0.99 → 99/100)."""
    if isinstance(x, Fraction):
        return x
    if isinstance(x, (int, np.integer)):
        return Fraction(int(x))
    return Fraction(repr(float(x)))


def to_fraction_array(arr, field: str = "array") -> np.ndarray:
    """``arr`` as an object array of ``Fraction``; floats are read as the decimals they print as.

    ``0.7`` becomes ``7/10`` (``Fraction(repr(x))``), not the binary value of the float, so that a
    model written with decimals becomes the rational model its author meant.
    """
    a = np.asarray(arr)
    if is_exact(a):
        return a
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{field}: expected numbers, found dtype {a.dtype}")
    out = np.empty(a.shape, dtype=object)
    for idx, v in np.ndenumerate(a):
        if not math.isfinite(float(v)):
            raise ValueError(f"{field}[{idx}]: expected a finite number, found {v}")
        out[idx] = Fraction(repr(float(v))) if a.dtype.kind == "f" else Fraction(int(v))
    return out


def framework_of(model) -> str | None:
    """``"rho"`` or ``"ir"`` for a framework view (its ``framework`` attribute), else None."""
    fw = getattr(model, "framework", None)
    return fw if fw in FRAMEWORKS else None


def people_of(model) -> int | None:
    """The persons of a multi-person model (its ``people`` attribute: independent copies of the
    per-person model ``model.base``, factored beliefs of shape (people, S)), else None."""
    people = getattr(model, "people", None)
    return None if people is None else int(people)


def is_sensor_model(model) -> bool:
    """Whether the dynamics of ``model`` select sensor sets (``n_sensors`` and ``budget``)."""
    m = model.unwrap() if hasattr(model, "unwrap") else model
    return hasattr(m, "n_sensors") and hasattr(m, "budget")


def _positive(probs, min_prob=0):
    """``probs > min_prob`` as a bool array (object arrays of Fractions included)."""
    return (probs > min_prob).astype(bool) if probs.dtype == object else probs > min_prob


def normalize_posteriors(U, P, probs=None) -> tuple[np.ndarray, np.ndarray]:
    """b^{a,z} = u_z / Pr(z | b, a) from unnormalised posteriors ``U[..., S]`` (float or Fraction):
    ``(posteriors, probs)``, probs = Σ_s U (or ``probs`` as given, summed by the caller). Where
    Pr(z | b, a) = 0 the posterior is undefined; it is the prediction ``P`` (broadcast against
    ``U``), so that every row is a distribution. The one place the toolkit divides by Pr(z | b, a)."""
    probs = np.asarray(U.sum(axis=-1) if probs is None else probs)
    if U.dtype == object:
        zero = np.vectorize(lambda p: p == 0, otypes=[bool])(probs) if probs.size else probs.astype(bool)
        safe = probs.copy()
        safe[zero] = 1
        post = U / safe[..., None]
        if zero.any():
            post[zero] = np.broadcast_to(P, U.shape)[zero]
        return post, probs
    safe = np.where(probs > 0, probs, 1.0)
    post = np.where((probs > 0)[..., None], U / safe[..., None], P)
    return post, probs


def bayes_update(B, T, O, cache: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The Bayes update of every belief of ``B[..., S]`` for every observation (float or Fraction).

    Returns ``(posteriors, probs)`` of shapes ``B.shape[:-1] + (Z, S)`` and ``B.shape[:-1] + (Z,)``:
    b^{a,z} and Pr(z | b, a) (:func:`normalize_posteriors`: the prediction ``b T`` where
    Pr(z | b, a) = 0). ``cache`` maps ``id(T)`` to ``B T`` for one ``B`` (actions that share a
    transition compute the prediction once).
    """
    B = np.asarray(B)
    if cache is None:
        P = B @ T
    else:
        P = cache.get(id(T))
        if P is None:
            P = cache[id(T)] = B @ T
    return normalize_posteriors(P[..., None, :] * O.T, P[..., None, :])


def _nonzero(R, exact) -> bool:
    return any(v != 0 for v in R.reshape(-1)) if exact else bool(np.any(R != 0))


class Kernel:
    """A model compiled once (float64 or exact Fraction arithmetic): what every solver reads.

    Attributes
    ----------
    model, base : object
        The object compiled, and the dynamics model under it (``model.unwrap()``).
    framework : {None, "rho", "ir"}
    exact : bool
        Arrays are object arrays of ``Fraction`` (then γ is a Fraction too).
    n_states, discount, terminal : int, float or Fraction, str
        ``terminal`` is "rho", "zero", "vectors" (V_0 given as α-vectors) or "callable".
    is_sensor_model, has_movements : bool
        Actions are sets of elements (sensors, then movements) of an active-perception POMDP.
    n_sensors, n_movements, n_elements, budget, budget_mode, sizes : int, int, int, int, str, list
        Sensor models only.
    n_actions : int
        Flat models: the number of actions (addressed by index).
    belief_reward : BeliefReward or None
        ρ (None for a POMDP-IR: its reward is its predictions).
    rho_vectors : ndarray (m, S) or None
        Γρ when ρ is PWLC (a POMDP-IR: {R(·, a_p)}; ``gamma_rho`` given: those vectors).
    prediction_rewards : ndarray (S, P) or None
        R(s, a_p) of a POMDP-IR.
    state_reward : ndarray (S, A) or None
        R(s, 𝔞) when it is not identically zero (A in action-index order).
    has_belief_reward : bool
        ρ or a POMDP-IR's predictions (what ``terminal="rho"`` needs).
    R : ndarray (S, A) or None
        Float state reward of a flat model (zeros when there is none; None for a sensor model).
    horizon : int or None
        The horizon of a model wrapped by :func:`apverify.horizon.fixhorizon` (:func:`compile_model`).
    """

    horizon = None

    def __init__(self, model, terminal=None, *, exact=False, gamma_rho=None):
        self.model = model
        m = model.unwrap() if hasattr(model, "unwrap") else model
        self.base = m
        self.framework = framework_of(model)
        self.n_states = S = int(m.n_states)
        self.is_sensor_model = is_sensor_model(m)
        rho, rho_vectors, pred, Rs = self._read_rewards(model, exact)
        self.exact = bool(self.exact)
        self.discount = to_fraction(m.discount) if self.exact else float(m.discount)
        self.belief_reward = self.rho_fn = rho
        self.prediction_rewards = None if pred is None else self.array(pred)
        if gamma_rho is not None:
            rho_vectors = gamma_rho
        self.rho_vectors = None if rho_vectors is None else self.array(rho_vectors)
        self.has_belief_reward = rho is not None or pred is not None or gamma_rho is not None
        self.state_reward = None if Rs is None else self.array(Rs)
        if self.state_reward is not None and not _nonzero(self.state_reward, self.exact):
            self.state_reward = None
        self._read_terminal(terminal)
        self._kernels: dict = {}
        self._index = None
        self._transitions: dict = {}
        self._obs: dict = {}
        self._T: dict = {}
        if self.is_sensor_model:
            self.n_sensors = int(m.n_sensors)
            self.n_movements = int(getattr(m, "n_movements", 0))
            self.has_movements = bool(getattr(m, "has_movements", self.n_movements > 0))
            self.n_elements = self.n_sensors + self.n_movements
            self.budget = int(m.budget)
            self.budget_mode = str(getattr(m, "budget_mode", "at_most"))
            self.sizes = list(feasible_sizes(self.budget, self.budget_mode))
            self.default_movement = int(getattr(m, "default_movement", 0) or 0)
            self.action_independent_transition = not self.has_movements
            self._T0 = np.asarray(m.transition(()), float) if not self.has_movements else None
            self.R = None
        else:
            self.has_movements = False
            self._labels = list(m.action_list())
            self.n_actions = self.n_elements = len(self._labels)
            T = self.flat_transitions() if not self.exact else None
            self.action_independent_transition = bool(T is not None and np.all(T == T[0]))
            self._T0 = T[0] if self.action_independent_transition else None
            R = getattr(m, "R", None)
            if R is None:
                R = getattr(m, "state_reward", None)
            self.R = np.asarray(R if R is not None else np.zeros((S, self.n_actions)), float)
        if self.exact and not getattr(m, "exact", False) and not self.is_sensor_model and self.framework is None:
            for name, field in (("T", "transition"), ("O", "observation")):
                for lab in self._labels:
                    sums = self.array(getattr(m, field)(lab)).sum(axis=-1)
                    if any(v != 1 for v in sums.reshape(-1)):
                        raise ValueError(f"{name}: a row does not sum to 1 exactly after reading floats as decimals")

    # ----------------------------------------------------------------------------- reading
    def _read_rewards(self, model, exact):
        """(ρ, Γρ or None, prediction rewards or None, state reward or None); sets ``self.exact``."""
        if self.framework is not None:
            self.exact = bool(model.exact) if exact is None else bool(exact)
            view = model.as_exact() if self.exact else model.as_float()
            if self.framework == "ir":
                return None, view.prediction_rewards.T, view.prediction_rewards, view.normal_rewards
            rho = model.rho
            vectors = view.gamma_rho if (rho is not None and rho.is_pwlc) else None
            return rho, vectors, None, view.state_reward
        rho = getattr(model, "belief_reward", None)
        pwlc = rho is None or bool(getattr(rho, "is_pwlc", False))
        self.exact = (bool(getattr(model, "exact", False)) and pwlc) if exact is None else bool(exact)
        vectors = rho.vectors if (rho is not None and getattr(rho, "is_pwlc", False)) else None
        Rs = getattr(model, "state_reward", None)
        if Rs is None and not self.is_sensor_model:
            Rs = getattr(model, "R", None)
        return rho, vectors, None, Rs

    def _read_terminal(self, terminal):
        """V_0, resolved once: a convention name or None (:func:`resolve_terminal`), α-vectors
        (an (m, S) array: V_0(b) = max_α b·α), or a callable ``B -> values``."""
        self._terminal_fn = self._terminal_vectors = None
        if callable(terminal):
            self._terminal_fn, self.terminal = terminal, "callable"
        elif isinstance(terminal, np.ndarray):
            V = np.atleast_2d(self.array(terminal))
            if V.ndim != 2 or V.shape[1] != self.n_states:
                raise ValueError(f"terminal: expected vectors of shape (m, {self.n_states}), found {V.shape}")
            self._terminal_vectors, self.terminal = V, "vectors"
        else:
            self.terminal = resolve_terminal(terminal, self.has_belief_reward)

    # ----------------------------------------------------------------------------- arithmetic
    def array(self, a) -> np.ndarray:
        """``a`` in this kernel's arithmetic (float64, or an object array of Fractions)."""
        return to_fraction_array(a) if self.exact else np.asarray(a, dtype=float)

    def zeros(self, shape) -> np.ndarray:
        if self.exact:
            out = np.empty(shape, dtype=object)
            out.reshape(-1)[:] = [Fraction(0)] * out.size
            return out
        return np.zeros(shape)

    # ----------------------------------------------------------------------------- actions
    def action_list(self) -> list:
        """The actions: sorted element tuples (sensor models; lists them) or indices 0..A-1."""
        if not self.is_sensor_model:
            return list(range(self.n_actions))
        return list(self.base.action_list())

    def index_of(self, label) -> int:
        """The index of a flat model's action as ``action_list()`` names it."""
        return self._labels.index(label)

    def label(self, index: int):
        """A flat model's action ``index`` as ``action_list()`` of the model names it."""
        return self._labels[int(index)]

    def is_feasible(self, elements) -> bool:
        """Whether an element set is an action: |𝔞 ∩ sensors| in ``sizes``, exactly one movement
        with movements (none without)."""
        elements = set(int(e) for e in elements)
        n_moves = sum(1 for e in elements if e >= self.n_sensors)
        if len(elements) - n_moves not in self.sizes:
            return False
        return n_moves == 1 if self.has_movements else n_moves == 0

    def sensor_set_space(self) -> SensorSets:
        """The feasible sensor sets, implicit (``ActivePerceptionPOMDP.sensor_sets()`` order)."""
        space = getattr(self.base, "sensor_set_space", None)
        return space() if space is not None else SensorSets(self.n_sensors, self.sizes)

    def feasible_blocks(self, block: int = 4096) -> Iterator[list]:
        """The actions in blocks: sensor sets by size (each sorted tuple), or POMDP action indices."""
        if not self.is_sensor_model:
            yield list(range(self.n_actions))
            return
        for k in self.sizes:
            yield from sets_of_size(self.n_sensors, k, block)

    # ----------------------------------------------------------------------------- kernels
    def _key(self, action):
        return tuple(action) if self.is_sensor_model else int(action)

    def _dyn(self, field: str, key):
        return getattr(self.base, field)(key if self.is_sensor_model else self._labels[key])

    def transition(self, action) -> np.ndarray:
        """T[s, s'] of an action, float64 (the bounds engine's view)."""
        if self._T0 is not None:
            return self._T0
        key = self._key(action)
        T = self._T.get(key)
        if T is None:
            T = self._T[key] = np.asarray(self._dyn("transition", key), float)
        return T

    def observation(self, action) -> np.ndarray:
        """O[s', z] of an action (a sensor set: the joint readings of its sensors), float64."""
        key = self._key(action)
        O = self._obs.get(key)
        if O is None:
            O = np.asarray(self._dyn("observation", key), float)
            if len(self._obs) > 50_000:
                self._obs.clear()
            self._obs[key] = O
        return O

    def kernel(self, action):
        """(T, O, R column or None) of an action in this kernel's arithmetic; equal transitions
        are one object, so that b T is computed once for all of them (:func:`bayes_update`)."""
        key = self._key(action)
        out = self._kernels.get(key)
        if out is None:
            R = None
            if self.state_reward is not None:            # columns in action_list() order
                if self._index is None:
                    self._index = {a: i for i, a in enumerate(self.action_list())}
                if key not in self._index:
                    raise ValueError(f"{key!r} is not an action of the model, and the model has a state reward")
                R = self.state_reward[:, self._index[key]]
            T, O = self.array(self._dyn("transition", key)), self.array(self._dyn("observation", key))
            tkey = tuple(T.ravel().tolist()) if self.exact else (T.shape, T.tobytes())
            out = (self._transitions.setdefault(tkey, T), O, R)
            self._kernels[key] = out
        return out

    def flat_transitions(self) -> np.ndarray:
        """T[a, s, s'] of a flat model, float64."""
        return np.stack([np.asarray(self._dyn("transition", i), float) for i in range(self.n_actions)])

    def flat_arrays(self):
        """(T (A, S, S), O (A, S, Z), R (S, A), γ, action labels) in float64: the model as a flat
        POMDP (a sensor model: one action per feasible set, in ``action_list()`` order, its joint
        observations in the first Z_𝔞 columns, the rest probability 0), the form of exact VI."""
        if self.is_sensor_model:
            labels = self.action_list()
            keys = labels
        else:
            labels, keys = list(self._labels), range(self.n_actions)
        T = np.stack([np.asarray(self._dyn("transition", k), float) for k in keys])
        mats = [np.asarray(self._dyn("observation", k), float) for k in keys]
        O = np.zeros((len(mats), self.n_states, max(o.shape[1] for o in mats)))
        for k, o in enumerate(mats):
            O[k, :, : o.shape[1]] = o
        R = np.zeros((self.n_states, len(labels))) if self.state_reward is None else \
            np.asarray(self.state_reward, float)
        return T, O, R, float(self.discount), labels

    # ----------------------------------------------------------------------------- sensor models
    def sensor_matrices(self) -> list:
        """O_i[s', z_i] of every sensor, float64 (``sensors``, else the single-sensor observations)."""
        sensors = getattr(self.base, "sensors", None)
        if sensors is None:
            sensors = [self.base.observation((i,)) for i in range(self.n_sensors)]
        return [np.asarray(o, float) for o in sensors]

    @property
    def joint_observation(self):
        """The joint observation table of correlated sensors, or None (conditionally independent)."""
        return getattr(self.base, "joint_observation", None)

    def movement_transitions(self) -> np.ndarray:
        """T[m, s, s'] for each movement (one matrix without movements), float64."""
        T = getattr(self.base, "T", None)
        if T is not None:
            return np.asarray(T, float)
        if not self.has_movements:
            return np.asarray(self.base.transition(()), float)[None]
        N = self.n_sensors
        return np.stack([np.asarray(self.base.transition((N + j,)), float) for j in range(self.n_movements)])

    # ----------------------------------------------------------------------------- rewards
    def rho(self, B) -> np.ndarray:
        """ρ at each belief of ``B[..., S]`` (zeros without a belief reward; ρ's own ``value``)."""
        B = np.asarray(B, float)
        if self.rho_fn is None:
            return np.zeros(B.shape[:-1])
        return np.asarray(self.rho_fn.value(B), float)

    def terminal_values(self, B) -> np.ndarray:
        """V_0 at each belief of ``B[..., S]``."""
        if self._terminal_fn is not None:
            return np.asarray(self._terminal_fn(B))
        if self._terminal_vectors is not None:
            return (np.asarray(B) @ self._terminal_vectors.T).max(axis=-1)
        if self.terminal == "zero":
            return self.zeros(np.shape(B)[:-1])
        return self.rho(B)

    @property
    def zero_terminal(self) -> bool:
        """Whether V_0 ≡ 0 (the ``"zero"`` convention, or α-vectors that are all zero)."""
        if self._terminal_vectors is not None:
            return not _nonzero(self._terminal_vectors, self.exact)
        return self.terminal == "zero"

    def terminal_vectors(self) -> np.ndarray:
        """Γ_0, the α-vectors of V_0: Γρ (``"rho"``), {0} (``"zero"``) or the vectors given."""
        if self._terminal_vectors is not None:
            return self._terminal_vectors.copy()
        if self.terminal == "zero":
            return self.zeros((1, self.n_states))
        if self.terminal == "rho" and self.rho_vectors is not None:
            return self.rho_vectors.copy()
        raise ValueError(f"terminal {self.terminal!r}: V_0 has no α-vectors here (ρ is not PWLC); give a "
                         "tangent set Γρ")

    def n_rewards(self, t: int) -> int:
        """Rewards earned by V_t: t + 1 with V_0 = ρ, t with V_0 = 0."""
        return t + 1 if self.terminal == "rho" else t

    # ----------------------------------------------------------------------------- Bayes
    def update(self, B, action) -> tuple[np.ndarray, np.ndarray]:
        """Posteriors ``(n, Z, S)`` and probabilities ``(n, Z)`` of ``B[n, S]`` under an action,
        float64 (:func:`bayes_update`)."""
        return bayes_update(np.asarray(B, float), self.transition(action), self.observation(action))

    def expand(self, B, actions, *, rows=None, max_nodes: int | None = None, unique=None, min_prob=0,
               what: str = "belief tree", depth: int = 0, stop_early: bool = True, poll=None,
               max_bytes: float | None = None):
        """One level of a belief tree: the children of beliefs under actions (one batched
        :func:`bayes_update` per action), deduplicated when ``unique`` is given.

        ``rows[k]`` (optional) are the beliefs of ``B`` that take ``actions[k]`` (a policy's tree);
        else every belief takes every action. Returns ``(children, [(idx, probs)] per action)``:
        ``idx[i, z]`` is the child of belief i and observation z (−1 where Pr(z | b, a) ≤
        ``min_prob``). ``unique(children) -> (distinct, inverse)`` merges equal beliefs; without
        it every live branch is a node, in (action, belief, observation) order. More than
        ``max_nodes`` live branches raise :class:`TreeTooLarge` (``depth`` = the levels that fit;
        ``stop_early``: as soon as the count is exceeded). ``poll(what, completed)`` is called per
        action (the limits in force while the work runs, :func:`apverify.resources.poll`); a level
        whose kept children and the next action's scratch exceed ``max_bytes`` is stopped
        (:class:`~apverify.errors.ResourceLimitExceeded`, ``--max-memory``).
        """
        parts, layout, total, held = [], [], 0, 0
        cache = {} if rows is None else None
        for k, a in enumerate(actions):
            if poll is not None:
                poll(f"the {what}: building level {depth + 1}", f"{depth} level(s) built")
            T, O, _ = self.kernel(a)
            Bk = B if rows is None else B[rows[k]]
            scratch = 3 * 8 * len(Bk) * O.shape[1] * self.n_states     # U, the posteriors, the mask
            if max_bytes is not None and held + scratch > max_bytes:
                raise ResourceLimitExceeded(
                    f"the {what}: level {depth + 1} needs more than --max-memory {max_bytes / 2 ** 20:,.0f} MiB "
                    f"({(held + scratch) / 2 ** 20:,.0f} MiB held while building it); stopped with {depth} "
                    "level(s) built; use a shorter horizon or raise --max-memory")
            post, probs = bayes_update(Bk, T, O, cache)
            live = _positive(probs, min_prob)
            parts.append(post[live])
            layout.append((live, probs))
            held += parts[-1].nbytes + probs.nbytes
            del post
            total += len(parts[-1])
            if stop_early and max_nodes is not None and total > max_nodes:
                break
        if max_nodes is not None and total > max_nodes:
            raise TreeTooLarge(f"{what}: level {depth + 1} would hold {total} nodes before deduplication "
                               f"(max_nodes={max_nodes}); use a shorter horizon or raise max_nodes",
                               depth=depth, nodes=total, max_nodes=max_nodes)
        kids = np.concatenate(parts) if parts else B[:0]
        if unique is not None:
            kids, inv = unique(kids)
        else:
            inv = np.arange(len(kids))
        out, off = [], 0
        for live, probs in layout:
            idx = np.full(probs.shape, -1, dtype=np.intp)
            cnt = int(live.sum())
            idx[live] = inv[off:off + cnt]
            off += cnt
            out.append((idx, probs))
        return kids, out


def compile_model(model, terminal=None, *, exact=False, gamma_rho=None, views: bool = False) -> Kernel:
    """The :class:`Kernel` of ``model`` (any object satisfying :class:`apverify.model.Model`).

    ``exact``: Fraction arithmetic (None: when every number is rational and ρ absent or PWLC);
    ``terminal``: "rho", "zero", None (:func:`apverify.conventions.resolve_terminal`), α-vectors or
    a callable; ``gamma_rho``: a PWLC Γρ that stands for ρ (a tangent set of −H, PBVI);
    ``views``: accept a framework view (else a view is refused: compile the model it wraps).
    A model wrapped by :func:`apverify.horizon.fixhorizon` (it has ``fixes_horizon``) is compiled
    with its own V_0 (a different explicit ``terminal`` is refused in one line) and the kernel
    keeps its ``horizon``; else ``kernel.horizon`` is None.
    """
    horizon = None
    if getattr(model, "fixes_horizon", False):
        model, horizon, terminal = model.bind(None, terminal)
    for attr in ("n_states", "discount"):
        if not hasattr(model, attr):
            raise UsageError(f"model: expected an object with {attr!r} (the apverify.model.Model protocol), "
                             f"found {type(model).__name__}")
    if not views and hasattr(model, "unwrap") and model.unwrap() is not model:
        raise UsageError(f"model: {type(model).__name__} is a view of another model (a ρPOMDP or POMDP-IR "
                         "reduction); compile the model it wraps, or use the tree for the view")
    kernel = Kernel(model, terminal, exact=exact, gamma_rho=gamma_rho)
    kernel.horizon = horizon
    return kernel
