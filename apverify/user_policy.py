r"""The one loader of the policies users name: ``value --policy SPEC`` and ``check -o policy=SPEC``.

:func:`load_user_policy` reads ``SPEC`` (an alpha-vector file or a Python entry point
``module:attr``, :func:`apverify.policy.load_policy`), checks it against the model it will run
on, and returns a :class:`~apverify.policy.Policy` whose every decision is checked too
(:class:`CheckedPolicy`). Whatever the user's policy does wrong is refused in one line naming the
policy (exit 2, :class:`~apverify.errors.PolicyError`), never evaluated as something else:

* at load time: a file that is not an alpha-vector file, vectors of the wrong width or with
  ``null``/``NaN`` entries, an action that is not one of the model's, a ``horizon`` that is not an
  integer >= 0; a module that cannot be imported (not found, a SyntaxError, an exception while
  importing), an attribute that is not a policy (``policy = 42``), a function that cannot be called
  with (belief) or (belief, t) (keyword-only or more required arguments, ``os:getcwd``);
* at each decision: an action that is not one of the model's — ``None``, ``'foo'``, ``(99,)``, a set
  over the budget, a tuple not sorted, an index that is not an integer (``(0.5,)`` is refused, not
  truncated to ``(0,)``) — an exception the policy raises, and ``sys.exit()`` inside it (apverify
  does not exit 0 with no output because the user's code asked to).

Security note: naming a module *runs its code* (importing it) — that is what ``--policy
module:attr`` means, as ``python -m module`` does; the module is looked up in the current
directory first, then on ``sys.path``; ``path/to/file.py:attr`` names a file. Nothing else a user
writes is run: alpha files are data, and expressions go through :mod:`apverify.expr`.
"""

from __future__ import annotations

import numbers

import numpy as np

from apverify.errors import PolicyError, TimeLimitExceeded
from apverify.policy import AlphaVectorPolicy, Policy, load_policy

__all__ = ["load_user_policy", "CheckedPolicy", "check_action", "check_alpha_vectors", "PolicyError"]


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_index(x) -> bool:
    return isinstance(x, (numbers.Integral, np.integer)) and not isinstance(x, (bool, np.bool_))


def check_action(model, action):
    """``action`` as the model's own action, or a ``ValueError`` saying why it is not one.

    An active-perception model takes a tuple (or list, or 1-D integer array) of element indices
    in strictly increasing order (or a ``set``/``frozenset``), feasible under the budget; a flat
    POMDP an integer index or an action name. Indices must be integers: ``0.5`` is refused.
    """
    from apverify.model import ActivePerceptionPOMDP

    if isinstance(model, ActivePerceptionPOMDP):
        n = model.n_elements
        if isinstance(action, (set, frozenset)):
            items = sorted(action, key=lambda e: (not _is_index(e), e if _is_index(e) else 0))
        elif isinstance(action, (tuple, list)) or (isinstance(action, np.ndarray) and action.ndim == 1):
            items = list(action)
        else:
            raise ValueError(f"returned {_shown(action)}; expected a sorted tuple of sensor indices in [0, {n}), "
                             "e.g. (0, 2)")
        for e in items:
            if not _is_index(e):
                raise ValueError(f"returned {_shown(action)}: sensor indices must be integers, found "
                                 f"{_shown(e)} ({type(e).__name__})")
            if not 0 <= int(e) < n:
                raise ValueError(f"returned {_shown(action)}: sensor index {int(e)} is outside [0, {n})")
        key = tuple(int(e) for e in items)
        if any(a >= b for a, b in zip(key, key[1:])):
            raise ValueError(f"returned {_shown(action)}: sensor indices must be strictly increasing "
                             f"(a sorted tuple, e.g. {tuple(sorted(set(key)))})")
        if not model.is_feasible(key):
            mode = "at most" if model.budget_mode == "at_most" else "exactly"
            raise ValueError(f"returned {key}, which is not a feasible action of the model "
                             f"({mode} {model.budget} sensor(s))")
        return key
    n = model.n_actions
    if _is_index(action):
        if 0 <= int(action) < n:
            return int(action)
        raise ValueError(f"returned {int(action)}; expected an action index in [0, {n})")
    names = list(getattr(model, "actions", None) or [])
    if isinstance(action, str) and action in names:
        return names.index(action)
    raise ValueError(f"returned {_shown(action)}; expected an action index in [0, {n})"
                     + (f" or a name among {', '.join(map(str, names[:5]))}{', ...' if n > 5 else ''}" if names else ""))


def check_alpha_vectors(policy: AlphaVectorPolicy, model, name: str) -> AlphaVectorPolicy:
    """An alpha-vector policy checked against ``model``: one entry per state, every action the
    model's (:func:`check_action`); the actions replaced by the model's own form."""
    width = policy.vectors.shape[1]
    if width != model.n_states:
        raise PolicyError(f"{name}: vectors have {width} entries, expected {model.n_states} (one per state of "
                          f"{model.name})")
    actions = []
    for i, a in enumerate(policy.actions):
        try:
            actions.append(check_action(model, a))
        except ValueError as exc:
            raise PolicyError(f"{name}: vector {i}'s action {str(exc).removeprefix('returned ')}") from None
    return AlphaVectorPolicy(policy.vectors, actions, policy.horizon)


class CheckedPolicy(Policy):
    """A user's policy whose every decision is checked (:func:`check_action`) and whose failures
    are the user's (:class:`~apverify.errors.PolicyError` naming the policy): an exception it
    raises, or ``SystemExit``. ``KeyboardInterrupt`` passes through (Ctrl-C stops apverify)."""

    def __init__(self, inner: Policy, model, name: str):
        self.inner, self.model, self.name = inner, model, name
        self.uses_history, self.uses_t = inner.uses_history, inner.uses_t
        self.description = f"{name} ({inner.description})"

    def _decide(self, call, where: str):
        try:
            return call()
        except SystemExit as exc:
            raise PolicyError(f"{self.name}: the policy called sys.exit({exc.code!r}){' ' + where if where else ''}; "
                              "a policy returns an action") from None
        except (KeyboardInterrupt, PolicyError, TimeLimitExceeded):
            raise                  # Ctrl-C, and --max-seconds reached inside the policy, are not its errors
        except Exception as exc:  # noqa: BLE001 - the user's code failed: their error, named
            detail = " ".join(str(exc).split())
            raise PolicyError(f"{self.name}: the policy raised {type(exc).__name__}"
                              f"{' (' + _shown_text(detail) + ')' if detail else ''}{' ' + where if where else ''}") from None

    def _checked(self, action, where: str):
        try:
            return check_action(self.model, action)
        except ValueError as exc:
            raise PolicyError(f"{self.name}: the policy {exc}{' ' + where if where else ''}") from None

    def action(self, belief, t=None, history=()):
        where = "" if t is None else f"at t = {t}"
        return self._checked(self._decide(lambda: self.inner.action(belief, t, history), where), where)

    def batch(self, B, t=None, histories=None, **_ignored) -> list:
        where = "" if t is None else f"at t = {t}"
        acts = self._decide(lambda: self.inner.batch(B, t, histories), where)
        try:
            acts = list(acts)
        except TypeError:
            raise PolicyError(f"{self.name}: the policy's batch returned {_shown(acts)}, expected a list of "
                              "actions") from None
        if len(acts) != len(B):
            raise PolicyError(f"{self.name}: the policy's batch returned {len(acts)} actions for {len(B)} beliefs")
        return [self._checked(a, where) for a in acts]


def _shown_text(text: str) -> str:
    return text if len(text) <= 200 else text[:197] + "..."


def load_user_policy(spec: str, model, flag: str = "--policy") -> Policy:
    """The policy ``spec`` names, checked against ``model`` (module docstring); a
    :class:`~apverify.errors.PolicyError` ``FLAG SPEC: reason`` otherwise (``flag`` the option
    that named it: ``--policy``, ``-o policy``)."""
    from pathlib import Path

    name = f"{flag} {spec}"
    is_file = Path(str(spec)).is_file()
    try:
        policy = load_policy(spec)
    except ValueError as exc:   # a file's errors name the file (and line) already
        detail = str(exc).removeprefix("policy: ")
        detail = detail if is_file else detail.removeprefix(f"{spec}: ")
        raise PolicyError(f"{flag if is_file else name}: {detail}") from None
    except OSError as exc:
        raise PolicyError(f"{name}: {exc.strerror or exc}") from None
    if isinstance(policy, AlphaVectorPolicy):
        return check_alpha_vectors(policy, model, name)
    return CheckedPolicy(policy, model, name)
