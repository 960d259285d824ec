r"""The conditional-independence hypothesis of Theorems 5-7, decided as the paper states it.

    *If* :math:`\mathfrak z^{t:k}` *is conditionally independent given* :math:`s^k` ...

:math:`\mathfrak z^{t:k}` are the readings received from t steps to go down to k steps to go and
:math:`s^k` is the state at k steps to go; the paper's definition (eq. 16) asks every *pair* of
readings to be independent given that state. Counting steps from the decision: reading j
(j = 1..m) observes :math:`s_j`, the state after j transitions, and the hypothesis for a span of m
steps asks every pair of readings of steps 1..m to be independent given :math:`s_m`. For m = 1 this
is eq. 16 (sensors conditionally independent given the state they observe); for m ≥ 2 it involves
the dynamics.

:func:`decide_multistep_ci` decides it, for every m = 1..horizon:

* **Structure (holds, exact, every belief and every policy).** The per-step sensors are
  conditionally independent (a factored model, or a joint table equal to the product of its
  marginals in exact rational arithmetic) and every transition matrix is a permutation (T = I — a
  static world — included). Then :math:`s_1, \dots, s_m` are functions of :math:`s_m`, each
  reading depends only on its own step's state and sensor, so all readings are jointly
  independent given :math:`s_m`, whatever the policy selects.
* **At the check's beliefs (holds, exact, those beliefs).** The same argument when, at a belief b,
  the law of :math:`(s_j, s_m)` has at most one :math:`s_j` per :math:`s_m` (states determined on
  the support), checked in rational arithmetic.
* **Otherwise (fails, exact).** The joint law of two readings and :math:`s_m` is built from b, T and
  the sensors' matrices; the pair of readings whose factorisation fails most (floats) is re-computed
  in :class:`fractions.Fraction` arithmetic on the model's stored probabilities (binary floats
  converted exactly), and a non-zero difference
  :math:`\Pr(z, z', s_m)\Pr(s_m) - \Pr(z, s_m)\Pr(z', s_m)` is the witness. Pairs of one step need
  both sensors in one action: at the first step any subset is evaluated (the Q tables range over
  every subset); later steps only feasible sets.
* If no pair is dependent although the states are not determined (uninformative sensors, say),
  the hypothesis is **undecided**.

A model with movements is decided per movement held fixed (its transition matrix); the structural
case needs every movement's matrix to be a permutation.
"""

from __future__ import annotations

from fractions import Fraction
from itertools import combinations

import numpy as np

from apverify.claims import Hypothesis

__all__ = ["NAME", "decide_multistep_ci", "per_step_ci_exact", "reading_steps", "frac", "pair_dependence",
           "transitions"]

#: The hypothesis' name in every check that uses it.
NAME = "z^{t:k} conditionally independent given s^k"
#: Which reading of the hypothesis decides it (in every result's scope; docs/claims.md, Theorem 5).
READING = ("sensor model: the readings each sensor would give at steps t..k, independent given s^k whatever set "
           "is selected (the proof applies Lemma 4 to fixed sets of readings); not the paper's literal features, "
           "whose unselected readings are empty and whose selection by an adaptive pi couples them")


def reading_steps(horizon: int, terminal=None) -> int:
    """Reading steps whose posteriors are rewarded in Q_1..Q_horizon: ``horizon`` with V_0 = ρ
    (the default), ``horizon - 1`` with ``terminal="zero"`` (V_0 = 0), at least 1."""
    return max(1, int(horizon) - (1 if terminal == "zero" else 0))


def frac(A) -> np.ndarray:
    """An object array of :class:`Fraction` by apverify's one exactness rule
    (:func:`apverify.dynamics_view.to_fraction_array`: a float is the decimal it prints as, ``0.7`` is 7/10;
    a ``Fraction`` stays itself)."""
    from apverify.dynamics_view import to_fraction_array

    A = np.asarray(A)
    if A.dtype == object:
        return np.vectorize(lambda v: v if isinstance(v, Fraction) else to_fraction_array(np.float64(v))[()],
                            otypes=[object])(A)
    return to_fraction_array(A)


def per_step_ci_exact(model) -> tuple[bool, str]:
    """Eq. 16 in rational arithmetic: a factored model, or a joint table equal to the product of
    its marginals.

    The table and the marginals are read by the one exactness rule (:func:`frac`). The marginals of a
    float joint table were *summed in floats* by the model (:class:`~apverify.model.ActivePerceptionPOMDP`),
    so they carry that rounding: a difference within the model's tolerance ``atol`` (the one
    :meth:`~apverify.model.ActivePerceptionPOMDP.is_conditionally_independent` uses) is equality, as there;
    an exact (``Fraction``) table is compared with no tolerance."""
    if getattr(model, "joint_observation", None) is None:
        return True, "observation model is factored: one matrix per sensor"
    S = model.n_states
    raw = np.asarray(model.joint_observation)
    J = frac(raw.reshape(S, -1))
    indep = np.full((S, 1), Fraction(1), dtype=object)
    for o in model.sensors:
        Of = frac(o)
        indep = (indep[:, :, None] * Of[:, None, :]).reshape(S, -1)
    diff = J - indep
    nz = [(s, c) for s in range(S) for c in range(J.shape[1]) if diff[s, c] != 0]
    if not nz:
        return True, "joint observation table equals the product of its sensor marginals (exact)"
    s, c = max(nz, key=lambda sc: abs(diff[sc]))
    summed = raw.dtype != object
    atol = Fraction(repr(float(getattr(model, "atol", 0.0)))) if summed else Fraction(0)
    if abs(diff[s, c]) <= atol:
        return True, (f"joint observation table equals the product of its sensor marginals within the model's "
                      f"tolerance {float(atol):g} (the marginals were summed in floats; largest difference "
                      f"{float(abs(diff[s, c])):.3g}, exact)")
    return False, (f"eq. 16 fails: Pr(z|s') differs from the product of the sensor marginals by "
                   f"{float(abs(diff[s, c])):.4g} at s'={model.states[s]} (exact"
                   + (f", beyond the model's tolerance {float(atol):g})" if summed else ")"))


def transitions(model) -> list[tuple[str | None, np.ndarray]]:
    """The model's transition matrices as ``(movement name, T)``: one per movement of a mobile-robot model,
    else the one sensing transition with name ``None`` (sensing does not change the state)."""
    if getattr(model, "has_movements", False):
        N = model.n_sensors
        return [(model.movement_names[m], np.asarray(model.transition((N + m,)))) for m in range(model.n_movements)]
    return [(None, np.asarray(model.transition(())))]


def _is_permutation(T) -> bool:
    T = frac(T)
    ones = T == 1
    zeros = T == 0
    return bool(np.all(ones | zeros) and np.all(ones.sum(axis=0) == 1) and np.all(ones.sum(axis=1) == 1))


def _determined(p_j, Tdist) -> bool:
    """Whether s_j is a function of s_m on the support: at most one s_j with positive mass per s_m."""
    joint = p_j[:, None] * Tdist  # Pr(s_j, s_m), exact
    return bool(np.all(((joint != 0).sum(axis=0)) <= 1))


#: Reading pairs (x, y) of two sensors up to which :func:`pair_dependence` loops over them one by one
#: (the numbers it has always reported); larger tables (a sensor with 3000 readings: 9·10^6 pairs, a
#: hang) are evaluated in blocks of products, and their exact confirmation at the float winner only.
PAIR_LOOP_MAX = 4096
#: Floats of one block of the vectorised evaluation (pairs × states).
PAIR_BLOCK_FLOATS = 1 << 22


def pair_dependence(b, T, Oa, ja, Ob, jb, m, exact: bool, only=None):
    """Largest |Pr(z,z',s_m)Pr(s_m) - Pr(z,s_m)Pr(z',s_m)| over values, with its arguments.

    From belief ``b`` under transition ``T``: sensor table ``Oa`` read at step ``ja``, ``Ob`` at step ``jb``
    (ja <= jb <= m), conditioned on the state at step ``m``; ``exact`` evaluates in the arrays' own
    (``Fraction``, :func:`frac`) arithmetic, else floats. Returns ``(d, (x, y, k, Pr(z,z'|s_m=k), Pr(z|s_m=k),
    Pr(z'|s_m=k)))`` for the largest |d|, or ``(0, None)`` when every difference is 0.

    ``only=(x, y)`` evaluates that pair alone (the exact confirmation of a float winner found
    among more than :data:`PAIR_LOOP_MAX` pairs)."""
    from apverify import resources

    if not exact and only is None and Oa.shape[1] * Ob.shape[1] > PAIR_LOOP_MAX:
        return _pair_dependence_blocks(b, T, Oa, ja, Ob, jb, m)
    mp = (lambda A, k: _mpow(A, k)) if exact else (lambda A, k: np.linalg.matrix_power(A, k))
    pa = b @ mp(T, ja)
    pb = b @ mp(T, jb)
    ps = b @ mp(T, m)
    best = (0, None)
    xs = range(Oa.shape[1]) if only is None else [only[0]]
    for x in xs:
        resources.poll("the conditional-independence hypothesis (pairs of readings)")
        va = pa * Oa[:, x]
        ma = va @ mp(T, m - ja)
        for y in (range(Ob.shape[1]) if only is None else [only[1]]):
            mb = (pb * Ob[:, y]) @ mp(T, m - jb)
            joint = ((va @ mp(T, jb - ja)) * Ob[:, y]) @ mp(T, m - jb)
            d = joint * ps - ma * mb
            k = int(np.argmax([abs(v) for v in d]))
            if abs(d[k]) > abs(best[0]):
                best = (d[k], (x, y, k, joint[k] / ps[k] if ps[k] else 0, ma[k] / ps[k] if ps[k] else 0,
                               mb[k] / ps[k] if ps[k] else 0))
    return best


def _pair_dependence_blocks(b, T, Oa, ja, Ob, jb, m):
    """:func:`pair_dependence` in floats over every (x, y) at once, in blocks of rows x: the
    first largest |d| in (x, y, s) order, as the loop finds it."""
    from apverify import resources

    mp = np.linalg.matrix_power
    pa, pb, ps = b @ mp(T, ja), b @ mp(T, jb), b @ mp(T, m)
    Pa, Pab, Pb = mp(T, m - ja), mp(T, jb - ja), mp(T, m - jb)
    VA = (pa[:, None] * Oa).T                  # (X, S)
    MA = VA @ Pa                               # (X, S)
    MB = (pb[:, None] * Ob).T @ Pb             # (Y, S)
    W = VA @ Pab                               # (X, S)
    S, Y = T.shape[0], Ob.shape[1]
    rows = max(1, PAIR_BLOCK_FLOATS // max(1, Y * S))
    best_val, best_at = 0.0, None
    for x0 in range(0, len(VA), rows):
        resources.poll("the conditional-independence hypothesis (pairs of readings)",
                       f"{x0:,} of {len(VA):,} readings")
        Wx = W[x0:x0 + rows]                                           # (x, S)
        joint = np.einsum("xs,sy,sk->xyk", Wx, Ob, Pb)                 # (x, Y, S)
        d = joint * ps - MA[x0:x0 + rows, None, :] * MB[None, :, :]
        flat = int(np.argmax(np.abs(d)))
        v = float(np.abs(d).flat[flat])
        if v > abs(best_val):
            x, y, k = np.unravel_index(flat, d.shape)
            best_val, best_at = d[x, y, k], (int(x0 + x), int(y), int(k), joint[x, y, k])
    if best_at is None:
        return (0, None)
    x, y, k, j = best_at
    return (best_val, (x, y, k, j / ps[k] if ps[k] else 0, MA[x, k] / ps[k] if ps[k] else 0,
                       MB[y, k] / ps[k] if ps[k] else 0))


def _mpow(A, k):
    n = A.shape[0]
    out = np.array([[Fraction(int(i == j)) for j in range(n)] for i in range(n)], dtype=object)
    for _ in range(k):
        out = out @ A
    return out


def decide_multistep_ci(model, beliefs, horizon: int, *, tol: float = 1e-12) -> Hypothesis:
    """Decide "z^{t:k} conditionally independent given s^k" for spans m = 1..horizon (module docstring).

    ``horizon`` is the number of reading steps whose posteriors enter a reward: t for
    :math:`Q_t` with :math:`V_0 = \rho`, t − 1 with :math:`V_0 = 0` (:func:`reading_steps`).
    """
    per_step, why = per_step_ci_exact(model)
    steps = f"1..{horizon}"
    if not per_step:
        return Hypothesis(NAME, "fails", why + "; the readings of one step are already dependent given its state",
                          "exact", {"reading": READING, "policies": "every policy that reads those sensors together", "t": "1"})
    trans = transitions(model)
    if all(_is_permutation(T) for _, T in trans):
        kind = "the identity (a static world)" if all(np.array_equal(frac(T), _mpow(frac(T), 0)) for _, T in trans) \
            else "a permutation"
        return Hypothesis(NAME, "holds",
                          f"{why}, and every transition matrix is {kind}: the states s^t..s^k are functions of s^k, "
                          "so all readings are independent given s^k (structural)", "exact",
                          {"reading": READING, "policies": "every policy", "beliefs": "every belief", "t": steps})
    if horizon <= 1:
        return Hypothesis(NAME, "holds", f"{why}; with one step the hypothesis is eq. 16", "exact",
                          {"reading": READING, "policies": "every policy", "beliefs": "every belief", "t": "1"})
    sensors = [np.asarray(o, float) for o in model.sensors]
    names = list(model.sensor_names)
    pair_ok = (lambda i, k: True) if model.budget >= 2 else (lambda i, k: False)
    B = np.asarray(beliefs, float)
    worst = None
    undetermined = 0
    for m in range(2, horizon + 1):  # the shortest span that fails is reported
        for mv, T in trans:
            Tf, Tx = np.asarray(T, float), frac(T)
            for bi, b in enumerate(B):
                bx = frac(b)
                if all(_determined(bx @ _mpow(Tx, j), _mpow(Tx, m - j)) for j in range(1, m)):
                    continue
                undetermined += 1
                feats = [(i, j) for j in range(1, m + 1) for i in range(len(sensors))]
                for (i, ja), (k, jb) in combinations(feats, 2):
                    if ja == jb and ja > 1 and not pair_ok(i, k):
                        continue
                    d, arg = pair_dependence(b, Tf, sensors[i], ja, sensors[k], jb, m, False)
                    if arg is not None and abs(d) > tol and (worst is None or abs(d) > abs(worst[0])):
                        worst = (d, arg, (mv, m, bi, i, ja, k, jb))
        if worst is not None:
            break
    if worst is not None:
        d, _, (mv, m, bi, i, ja, k, jb) = worst
        Tx = frac(dict(trans)[mv])
        big = model.sensors[i].shape[1] * model.sensors[k].shape[1] > PAIR_LOOP_MAX
        dx, (x, y, s, pj, pa, pb) = pair_dependence(frac(B[bi]), Tx, frac(model.sensors[i]), ja,
                                                     frac(model.sensors[k]), jb, m, True,
                                                     only=worst[1][:2] if big else None)
        if dx != 0:
            where = "" if mv is None else f" with movement {mv} held fixed"
            return Hypothesis(
                NAME, "fails",
                f"at belief b{bi}{where}, reading {names[i]}={x} of step {ja} and {names[k]}={y} of step {jb} are "
                f"dependent given s^k = {model.states[s]} (the state {m} steps ahead): Pr(z,z'|s) = {float(pj):.6g} "
                f"vs Pr(z|s)Pr(z'|s) = {float(pa * pb):.6g} (difference {float(pj - pa * pb):.3g}, exact in rational "
                "arithmetic); the dynamics are not a permutation (a moving target)", "exact",
                {"reading": READING, "policies": "every policy that collects both readings", "beliefs": f"b{bi}", "t": str(m),
                 "belief": [round(float(x), 12) for x in B[bi]],
                 "readings": [[names[i], int(x), int(ja)], [names[k], int(y), int(jb)]],
                 "given_state": model.states[s], "span": int(m), "movement": mv,
                 "pr_joint": float(pj), "pr_product": float(pa * pb)})
    if undetermined == 0:
        return Hypothesis(NAME, "holds",
                          f"{why}, and at each of the {len(B)} beliefs the states s^t..s^k are functions of s^k on the "
                          "support (exact): all readings independent given s^k", "exact",
                          {"reading": READING, "policies": "every policy", "beliefs": f"the check's {len(B)} beliefs", "t": steps})
    return Hypothesis(NAME, "undecided",
                      f"{why}; the states are not determined by s^k, yet no pair of readings was found dependent "
                      f"(largest float difference below {tol:g})", "exact",
                      {"reading": READING, "policies": "every policy", "beliefs": f"the check's {len(B)} beliefs", "t": steps})
