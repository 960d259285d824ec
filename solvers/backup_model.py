r"""A float view of a model for point-based backups (``DESIGN.md`` §5).

:class:`BackupModel` holds what every maximizer needs, once per model: the transitions, the
sensors' reading columns (with an identity "sensor" of one certain reading, slot ``N``), the
candidate sensor sets (and movements) in ``model.action_list()`` order, their joint-observation
columns compiled into blocks split into dense, single-state and impossible columns (for the
exhaustive maximizer), and the reward vectors Γρ or the state rewards.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from apverify.conventions import feasible_sizes
from apverify.model import POMDP, ActivePerceptionPOMDP

__all__ = ["BackupModel"]

_CACHE_FLOATS = 1 << 24      # compiled exhaustive blocks are kept when smaller than this (128 MB)
_BLOCK_FLOATS = 1 << 22      # elements of one candidate block / one greedy evaluation chunk


def _as_vectors(tangents, S: int) -> np.ndarray:
    if isinstance(tangents, str):
        from apverify.frameworks import tangent_set_from_spec
        tangents = tangent_set_from_spec(tangents, S)
    V = getattr(tangents, "vectors", tangents)
    V = np.atleast_2d(np.asarray(V, dtype=float))
    if V.ndim != 2 or V.shape[1] != S or V.shape[0] == 0 or not np.all(np.isfinite(V)):
        raise ValueError(f"tangents: expected finite vectors of shape (m, {S}) with m >= 1, found "
                         f"shape {V.shape}" + ("" if np.all(np.isfinite(V)) else " with non-finite entries"))
    return V


@dataclass
class _Block:
    """A block of candidates sharing a transition: their observation columns, classified."""

    group: int          # transition index
    start: int          # index of the first candidate in the action list
    n: int
    D: np.ndarray       # (S, nd) dense columns, candidate-major
    with_dense: np.ndarray  # local indices of candidates that have dense columns
    dstarts: np.ndarray     # start of each such candidate's columns in D
    single: np.ndarray  # (S, n): Σ of each candidate's single-state columns
    branches: np.ndarray    # (n,) joint observations per candidate


class BackupModel:
    """A float view of a model for backups: transitions, sensors, candidates, reward vectors.

    Parameters
    ----------
    model : ActivePerceptionPOMDP, POMDP, RhoPOMDP or POMDPIR
        A ``POMDPIR`` view gives Γρ = {R(·, a_p)} (its prediction actions) and its normal
        rewards; a ``RhoPOMDP`` view its Γρ and state reward.
    tangents : PWLCReward, array (m, S), "per-state:K" or None
        Γρ. Required when ρ is not PWLC (negative entropy): PBVI needs a PWLC reward.
    sparse : bool
        Evaluate single-state posteriors in closed form and skip impossible observations.
    """

    def __init__(self, model, tangents=None, sparse: bool = True):
        base, rho, state_R = model, None, None
        if hasattr(model, "prediction_rewards") and hasattr(model, "model"):   # POMDPIR view
            base = model.model
            rho = np.asarray(model.as_float().prediction_rewards, float).T
            state_R = np.asarray(model.as_float().normal_rewards, float)
        elif hasattr(model, "gamma_rho") and hasattr(model, "model"):          # RhoPOMDP view
            base, rho = model.model, model.rho
            state_R = np.asarray(model.as_float().state_reward, float)
        else:
            rho = getattr(model, "belief_reward", None)
            if isinstance(model, POMDP):
                state_R = np.asarray(model.R, float)
        if not isinstance(base, (POMDP, ActivePerceptionPOMDP)):
            raise TypeError(f"model: expected a POMDP, ActivePerceptionPOMDP, RhoPOMDP or POMDPIR, "
                            f"found {type(model).__name__}")
        self.model, self.sparse, self.S = base, bool(sparse), base.n_states
        if tangents is not None:
            self.rho = _as_vectors(tangents, self.S)
        elif rho is None:
            self.rho = None
        elif isinstance(rho, np.ndarray):
            self.rho = _as_vectors(rho, self.S)
        elif getattr(rho, "is_pwlc", False) and hasattr(rho, "vectors"):
            self.rho = _as_vectors(rho.vectors, self.S)
        else:
            raise ValueError(f"belief reward {rho!r} is not PWLC: PBVI needs a tangent set Γρ; pass "
                             "tangents= (e.g. apverify.tangents.tangent_set(NegativeEntropy(), "
                             "per_state_points(S, 3)), an (m, S) array, or 'per-state:3')")
        if state_R is not None and not np.any(state_R):
            state_R = None
        self.R = state_R
        self.discount = float(base.discount)
        self.active = isinstance(base, ActivePerceptionPOMDP)
        if self.active:
            if self.R is not None:
                raise ValueError("state rewards on an active-perception model are not supported by PBVI; "
                                 "flatten it with model.to_pomdp()")
            self.T = np.asarray(base.T, float)
            self.N, self.M, self.K = base.n_sensors, base.n_movements, base.budget
            self.factored = base.joint_observation is None
            self.sizes = np.array(base.sensor_sizes)
            nz = int(self.sizes.max())
            OS = np.zeros((self.N + 1, self.S, nz))
            for i, o in enumerate(base.sensors):
                OS[i, :, : o.shape[1]] = np.asarray(o, float)
            OS[self.N, :, 0] = 1.0            # the identity "sensor": one certain reading
            self.OS, self.OST = OS, np.ascontiguousarray(OS.transpose(0, 2, 1))
            real = np.zeros((self.N + 1, nz), bool)
            for i, n in enumerate(self.sizes):
                real[i, :n] = True
            real[self.N, 0] = True
            self.real, self.n_real = real, real.sum(axis=1)
            sizes = feasible_sizes(self.K, base.budget_mode)
            self.combos = [np.array(list(combinations(range(self.N), k)), dtype=np.intp).reshape(-1, k)
                           if k else np.zeros((1, 0), np.intp) for k in sizes]
            self.n_sets = sum(len(c) for c in self.combos)
            self.n_candidates = self.n_sets * max(1, self.M)
            self.default_movement = base.default_movement
        else:
            self.T = np.asarray(base.T, float)
            self.O = np.asarray(base.O, float)
            self.N, self.M, self.K, self.factored = 0, 0, 0, False
            self.n_candidates = base.n_actions
        self.n_elements = self.N + self.M
        self._blocks = None
        self.set_names: dict = {}      # bit code of an element set → its sorted tuple (greedy's action names)

    # candidates ------------------------------------------------------------------------------
    def action(self, index: int):
        """The action (as ``model.action_list()`` names it) of candidate ``index``."""
        if not self.active:
            return int(index)
        m, i = divmod(int(index), self.n_sets)
        for c in self.combos:
            if i < len(c):
                s = tuple(int(x) for x in c[i])
                return s + ((self.N + m,) if self.M else ())
            i -= len(c)
        raise IndexError(index)

    def _compile(self, combos: np.ndarray, start: int, group: int) -> _Block:
        n, k = combos.shape
        O = np.ones((n, self.S, 1))
        real = np.ones((n, 1), bool)
        for j in range(k):
            O = (O[:, :, :, None] * self.OS[combos[:, j]][:, :, None, :]).reshape(n, self.S, -1)
            real = (real[:, :, None] & self.real[combos[:, j]][:, None, :]).reshape(n, -1)
        return self._classify(O, real, start, group)

    def _classify(self, O, real, start, group) -> _Block:
        """Split the columns of O (n, S, Z) into dense, single-state and impossible ones."""
        nnz = np.count_nonzero(O, axis=1)
        if self.sparse:
            single, dense = nnz == 1, nnz >= 2
        else:
            single, dense = np.zeros_like(real), real
        S1 = np.einsum("nsz,nz->sn", O, single.astype(float))
        D = np.ascontiguousarray(O.transpose(0, 2, 1)[dense].T)
        owner = np.nonzero(dense)[0]
        with_dense, dstarts = np.unique(owner, return_index=True)
        return _Block(group, start, O.shape[0], D, with_dense, dstarts, S1, real.sum(1))

    def blocks(self):
        """Compiled candidate blocks (cached when they fit in memory)."""
        if self._blocks is not None:
            yield from self._blocks
            return
        out, size = [], 0
        if not self.active:
            for a in range(self.n_candidates):
                O = self.O[a][None]
                out.append(self._classify(O, np.ones(O.shape[::2], bool), a, a))
            self._blocks = out
            yield from out
            return
        cache = True
        for m in range(max(1, self.M)):
            off = m * self.n_sets
            for c in self.combos:
                Z = self.OS.shape[2] ** c.shape[1]
                per = max(1, _BLOCK_FLOATS // (self.S * Z))
                for i in range(0, len(c), per):
                    blk = self._compile(c[i:i + per], off + i, m)
                    size += blk.D.size + blk.single.size
                    cache = cache and size <= _CACHE_FLOATS
                    if cache:
                        out.append(blk)
                    yield blk
                off += len(c)
        if cache:
            self._blocks = out
