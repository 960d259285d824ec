r"""A float view of a model for point-based backups (``DESIGN.md`` §5).

:class:`BackupModel` holds what every maximizer needs, once per model: the transitions, the
sensors' reading columns (with an identity "sensor" of one certain reading, slot ``N``), the
candidate sensor sets (and movements) in ``model.action_list()`` order — implicit, an
:class:`apverify.sensor_sets.SensorSets` that is counted, unranked and walked in blocks, never
listed —, their joint-observation
columns compiled into blocks split into dense, single-state and impossible columns (for the
exhaustive maximizer), and the reward vectors Γρ or the state rewards.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from apverify.frameworks import tangent_set_from_spec
import apverify.tangents  # noqa: F401,E402  (tangent_points imports it lazily: here at import time, not in a timed solve)
from apverify.conventions import first_max
from apverify.kernel import compile_model
from apverify.model import Model

__all__ = ["BackupModel", "padded_sensors"]

_CACHE_FLOATS = 1 << 24      # compiled exhaustive blocks are kept when smaller than this (128 MB)
_BLOCK_FLOATS = 1 << 22      # elements of one candidate block / one greedy evaluation chunk
_LOW_RANK_MIN_STATES = 128   # below this the dense product Γ·u is as fast as the rank-r form (measured, N = 80)
_LOW_RANK_MAX = 2            # at most this many states where a reading column is not constant


def _as_vectors(tangents, S: int) -> np.ndarray:
    if isinstance(tangents, str):
        tangents = tangent_set_from_spec(tangents, S)
    V = getattr(tangents, "vectors", tangents)
    V = np.atleast_2d(np.asarray(V, dtype=float))
    if V.ndim != 2 or V.shape[1] != S or V.shape[0] == 0 or not np.all(np.isfinite(V)):
        raise ValueError(f"tangents: expected finite vectors of shape (m, {S}) with m >= 1, found "
                         f"shape {V.shape}" + ("" if np.all(np.isfinite(V)) else " with non-finite entries"))
    return V


def padded_sensors(sensors, n_states: int | None = None) -> np.ndarray:
    """O_i[s', z] of every sensor (a list of matrices, or a model's ``sensors``), zero-padded to the
    largest reading count, plus slot N: the identity "sensor" of one certain reading; shape
    (N + 1, S, max readings)."""
    if hasattr(sensors, "sensors"):
        sensors, n_states = sensors.sensors, sensors.n_states
    N, S = len(sensors), int(n_states)
    OS = np.zeros((N + 1, S, max(o.shape[1] for o in sensors)))
    for i, o in enumerate(sensors):
        OS[i, :, : o.shape[1]] = np.asarray(o, float)
    OS[N, :, 0] = 1.0
    return OS


def _low_rank(cols: np.ndarray, S: int):
    """Columns cols[e, y] (N + 1, k, S) as c[e, y]·1 + δ[e, y], δ non-zero on at most
    ``_LOW_RANK_MAX`` states: (c (N + 1, k), states (N + 1, k, r), δ values (N + 1, k, r)), or None
    when some column is not of that form. Then (u ∘ col)·α = c (u·α) + Σ_s u(s) δ(s) α(s): one
    product Γ·u per posterior u serves every sensor added to it, at O(r·|Γ|) per pair instead of
    O(S·|Γ|)."""
    c = np.median(cols, axis=2)        # the constant: more than half of the entries equal it
    delta = cols - c[:, :, None]
    nnz = np.count_nonzero(delta, axis=2)
    if int(nnz.max()) > _LOW_RANK_MAX or np.any(S - nnz <= S // 2):
        return None
    r = max(1, int(nnz.max()))
    states = np.argsort(delta == 0, axis=2, kind="stable")[:, :, :r]
    return c, states, np.take_along_axis(delta, states, axis=2)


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

    def __init__(self, model, tangents=None, sparse: bool = True, terminal=None):
        if not isinstance(model, Model):
            raise TypeError(f"model: expected a POMDP, ActivePerceptionPOMDP, RhoPOMDP or POMDPIR "
                            f"(the apverify.model.Model protocol), found {type(model).__name__}")
        S = model.unwrap().n_states
        gamma_rho = None if tangents is None else _as_vectors(tangents, S)
        k = self.kernel = compile_model(model, terminal, gamma_rho=gamma_rho, views=True)
        base = k.base
        self.model, self.sparse, self.S = base, bool(sparse), S
        if k.rho_vectors is not None:
            self.rho = _as_vectors(k.rho_vectors, S)
        elif k.belief_reward is None:
            self.rho = None
        else:
            raise ValueError(f"belief reward {k.belief_reward!r} is not PWLC: PBVI needs a tangent set Γρ; pass "
                             "tangents= (e.g. apverify.tangents.tangent_set(NegativeEntropy(), "
                             "per_state_points(S, 3)), an (m, S) array, or 'per-state:3')")
        self.R = k.state_reward
        self.discount = float(k.discount)
        self.active = k.is_sensor_model
        if self.active:
            if self.R is not None:
                raise ValueError("state rewards on an active-perception model are not supported by PBVI; "
                                 "flatten it with model.to_pomdp()")
            self.T = k.movement_transitions()
            self.N, self.M, self.K = k.n_sensors, k.n_movements, k.budget
            self.factored = k.joint_observation is None
            sensors = k.sensor_matrices()
            self.sizes = np.array([o.shape[1] for o in sensors])
            OS = padded_sensors(sensors, S)
            nz = OS.shape[2]
            self.OS, self.OST = OS, np.ascontiguousarray(OS.transpose(0, 2, 1))
            real = np.zeros((self.N + 1, nz), bool)
            for i, n in enumerate(self.sizes):
                real[i, :n] = True
            real[self.N, 0] = True
            self.real, self.n_real = real, real.sum(axis=1)
            # the feasible sets stay implicit: counted, unranked and walked in blocks, never listed
            self.sets = k.sensor_set_space()
            self.n_sets = len(self.sets)
            self.n_candidates = self.n_sets * max(1, self.M)
            self.default_movement = k.default_movement
        else:
            self.T, self.O, _, _, _ = k.flat_arrays()
            self.N, self.M, self.K, self.factored = 0, 0, 0, False
            self.n_candidates = k.n_actions
        self.n_elements = self.N + self.M
        self._blocks = None
        self._belief_terms = None      # (B, its terms): the beliefs a solve backs up h times
        self._prediction = None        # (Rb, rtol, first_max of Rb) for those terms
        self.set_names: dict = {}      # bit code of an element set → its sorted tuple (greedy's action names)

    def belief_terms(self, B: np.ndarray):
        """(b T_g for every transition g (groups, nB, S), b·α for every reward vector (nB, |Γρ|) —
        a column of zeros without Γρ —, its row max ρ̃(b), b·R (nB, A) or None) of the beliefs B.
        They depend only on B and the model: the terms of the last B are kept (a solve backs up
        the same B at every horizon), read-only, and given back while B is equal to it."""
        c = self._belief_terms
        if c is not None and c[0].shape == B.shape and np.array_equal(c[0], B):
            return c[1:]
        Bp = np.stack([B @ T for T in self.T])
        Rb = B @ self.rho.T if self.rho is not None else np.zeros((B.shape[0], 1))
        r = Rb.max(axis=1)
        R_state = B @ self.R if self.R is not None else None
        for a in (Bp, Rb, r, R_state):
            if a is not None:
                a.flags.writeable = False
        self._belief_terms = (B.copy(), Bp, Rb, r, R_state)
        self._prediction = None
        return Bp, Rb, r, R_state

    def prediction(self, Rb: np.ndarray, rtol: float) -> np.ndarray:
        """``first_max(Rb, axis=1, rtol=rtol)``: the reward vector of each belief's α_b in the
        decomposed form, which depends on B alone — kept while ``Rb`` is the cached terms' (the
        same at every horizon of a solve)."""
        c = self._prediction
        if c is not None and c[0] is Rb and c[1] == rtol:
            return c[2]
        pred = first_max(Rb, axis=1, rtol=rtol)
        pred.flags.writeable = False
        if self._belief_terms is not None and self._belief_terms[2] is Rb:
            self._prediction = (Rb, rtol, pred)
        return pred

    # candidates ------------------------------------------------------------------------------
    def action(self, index: int):
        """The action (as ``model.action_list()`` names it) of candidate ``index``."""
        if not self.active:
            return int(index)
        m, i = divmod(int(index), self.n_sets)
        return self.sets[i] + ((self.N + m,) if self.M else ())

    def actions(self, index) -> list:
        """``[self.action(i) for i in index]``, unranked together (one vectorised call)."""
        index = np.asarray(index, np.int64).reshape(-1)
        if not self.active:
            return index.tolist()
        move, slots, k = self.unrank(index)
        tail = [(self.N + m,) for m in move.tolist()] if self.M else None
        names = [tuple(row[:kk]) for row, kk in zip(slots.tolist(), k.tolist())]
        return [a + b for a, b in zip(names, tail)] if tail is not None else names

    def unrank(self, index) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(movement, sensor slots padded with the identity slot ``N`` (n, K), set sizes) of the
        candidates ``index`` (active models)."""
        m, i = np.divmod(np.asarray(index, np.int64), self.n_sets)
        slots, k = self.sets.unrank(i)
        return m.astype(np.intp), slots, k

    @cached_property
    def reading_low_rank(self):
        """The dense reading columns of every sensor slot (``sensor_split``'s ``Od``) in the form
        c·1 + δ, δ non-zero on at most ``_LOW_RANK_MAX`` states (a camera watching one cell: its
        column is constant elsewhere) — see :func:`_low_rank` — or None."""
        if not self.active or not self.factored or self.S < _LOW_RANK_MIN_STATES:
            return None
        return _low_rank(self.sensor_split[2], self.S)

    @cached_property
    def all_readings_low_rank(self):
        """Every reading column of every sensor slot (``OST``) in the form c·1 + δ, or None."""
        if not self.active or not self.factored or self.S < _LOW_RANK_MIN_STATES:
            return None
        return _low_rank(self.OST, self.S)

    @cached_property
    def column_sums_low_rank(self):
        """``sensor_split``'s Σ of the single-state columns and Σ of all columns, each in the form
        c·1 + δ (:func:`_low_rank`), when the dense readings are (``reading_low_rank``); else None."""
        if self.reading_low_rank is None:
            return None
        osing, osum = self.sensor_split[:2]
        forms = (_low_rank(osum[:, None, :], self.S), _low_rank(osing[:, None, :], self.S))
        return None if None in forms else forms

    @cached_property
    def sensor_split(self):
        """The reading columns of every sensor slot split into single-state and dense ones
        (computed once per model): (Σ of the single-state columns (N + 1, S), Σ of all columns
        (N + 1, S), the dense columns zero-padded (N + 1, k, S), whether every sensor's real
        readings are dense, whether every real reading is positive in every state — then no
        posterior loses support —, whether every dense reading is: then a dense posterior times
        a dense reading is dense)."""
        OST = self.OST
        dcol = np.count_nonzero(OST, axis=2) > 1                       # (N + 1, nz)
        osing = np.where(dcol[:, :, None], 0.0, OST).sum(1)           # (N + 1, S)
        k = max(1, int(dcol.sum(1).max()))
        order = np.argsort(~dcol, axis=1, kind="stable")[:, :k]
        Od = np.take_along_axis(OST, order[:, :, None], axis=1)
        Od *= np.take_along_axis(dcol, order, axis=1)[:, :, None]
        real = self.real[:-1]
        ocols_dense = bool(np.all(dcol[:-1] | ~real))
        positive = bool(np.all((OST[:-1] > 0) | ~real[:, :, None]))
        dense_positive = bool(np.all(OST[dcol] > 0))
        return osing, OST.sum(1), Od, ocols_dense, positive, dense_positive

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
        Zmax = self.OS.shape[2] ** max(self.sets.sizes)
        per = max(1, _BLOCK_FLOATS // (self.S * Zmax))
        for m in range(max(1, self.M)):
            off = m * self.n_sets
            for start, _, c in self.sets.blocks(per):
                blk = self._compile(c, off + start, m)
                size += blk.D.size + blk.single.size
                cache = cache and size <= _CACHE_FLOATS
                if cache:
                    out.append(blk)
                elif out:
                    out = []
                yield blk
        if cache:
            self._blocks = out
