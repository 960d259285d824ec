r"""One policy type for every evaluator, simulator, check and command.

A :class:`Policy` answers ``action(belief, t, history=())``: the action at ``belief`` with ``t``
decisions to go (:mod:`apverify.conventions`: t = h at the root, 1 at the last decision; ``None``
when the caller does not count), after the action-observation ``history`` (a tuple of
(normal action, observation index) pairs from the root). Its batched form
``batch(B, t, histories=None)`` returns one action per row of ``B`` (override it where a policy
can decide many beliefs at once, as alpha vectors can).

Two flags tell an evaluator what a policy reads, so that the exact tree can merge nodes safely:
``uses_history`` (the action depends on the history: nodes with equal beliefs must not be merged)
and ``uses_t`` (the action depends on the steps to go: each horizon has its own tree).

An action is what the model calls an action: an index of a :class:`~apverify.model.POMDP`, a sorted
tuple of sensors of an :class:`~apverify.model.ActivePerceptionPOMDP`, a pair (normal action,
prediction index) of a :class:`~apverify.frameworks.POMDPIR`.

:func:`as_policy` makes a Policy of anything the toolkit accepts (a Policy, a callable of the
belief or of (belief, t), a dict from history to action, a sequence of policies indexed by steps
to go, a solver's result); :func:`load_policy` reads one a user names on the command line — a
Python entry point ``module:attr`` or an alpha-vector file (:func:`save_alpha_vectors`).
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
import inspect
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from apverify.conventions import EXACT_TIES

__all__ = ["Policy", "FunctionPolicy", "SequencePolicy", "AlphaVectorPolicy", "Decision", "as_policy", "belief_policy",
           "history_policy", "belief_history_policy", "table_policy", "random_history_policy",
           "random_belief_policy", "load_policy", "save_alpha_vectors", "load_alpha_vectors",
           "with_user_policy", "ALPHA_FORMAT"]

#: The ``format`` tag of apverify's alpha-vector files.
ALPHA_FORMAT = "apverify/alpha@1"


class Policy(ABC):
    """π(b, t, h) → action (module docstring). Subclasses implement :meth:`action` (abstract: a
    class that does not cannot be instantiated)."""

    description = "policy"
    #: The action depends on the history (an evaluator must not merge equal beliefs).
    uses_history = False
    #: The action depends on the steps to go (an evaluator builds one tree per horizon).
    uses_t = False

    @abstractmethod
    def action(self, belief, t=None, history=()):
        """The action at ``belief`` with ``t`` decisions to go after ``history``."""

    def batch(self, B, t=None, histories=None) -> list:
        """One action per row of ``B`` (``histories[i]`` the history of row i)."""
        hs = [()] * len(B) if histories is None else histories
        return [self.action(b, t, h) for b, h in zip(B, hs)]

    def __call__(self, belief, history=()):
        """``action(belief, None, history)``: the node's action when steps to go are not counted."""
        return self.action(belief, None, tuple(history))

    def __repr__(self):
        return f"{type(self).__name__}({self.description})"


_ARGS = ("belief", "t", "history")


class FunctionPolicy(Policy):
    """A policy from a function of some of (belief, t, history), named by ``args`` in call order."""

    def __init__(self, fn: Callable, args: Sequence[str] = ("belief",), description: str | None = None, *,
                 uses_history: bool | None = None, uses_t: bool | None = None):
        args = tuple(args)
        if not args or any(a not in _ARGS for a in args) or len(set(args)) != len(args):
            raise ValueError(f"args: expected distinct names among {_ARGS}, found {args!r}")
        self.fn, self.args = fn, args
        self.description = description or getattr(fn, "__name__", "policy")
        # a function passed t or the history may still ignore it (a policy built from another)
        self.uses_history = "history" in args if uses_history is None else bool(uses_history)
        self.uses_t = "t" in args if uses_t is None else bool(uses_t)

    def action(self, belief, t=None, history=()):
        given = {"belief": belief, "t": t, "history": tuple(history)}
        return self.fn(*(given[a] for a in self.args))


class SequencePolicy(Policy):
    """``policies[t]`` decides with t steps to go (value iteration's V_t, t = 0..h)."""

    uses_t = True

    def __init__(self, policies: Sequence, description: str = "policy per steps to go"):
        self.policies = [as_policy(p) for p in policies]
        self.description = description
        self.uses_history = any(p.uses_history for p in self.policies)

    def action(self, belief, t=None, history=()):
        if t is None:
            raise ValueError("a policy per steps to go needs t (the decisions to go)")
        if not 0 <= int(t) < len(self.policies):
            raise ValueError(f"t: this policy covers t = 0..{len(self.policies) - 1}, found {t}")
        return self.policies[int(t)].action(belief, t, history)

    def batch(self, B, t=None, histories=None) -> list:
        if t is None:
            raise ValueError("a policy per steps to go needs t (the decisions to go)")
        return self.policies[int(t)].batch(B, t, histories)


@dataclass
class AlphaVectorPolicy(Policy):
    """V(b) = max_i b·α_i; the action at b is the action of the maximising vector (a
    :class:`~apverify.policy.Policy` of the belief alone).

    Attributes
    ----------
    vectors : ndarray, shape (n, S)
    actions : list
        ``actions[i]`` is the action of vector i (an index for a POMDP, a sorted tuple for an
        active-perception model, a pair (normal, prediction) for a POMDP-IR).
    horizon : int
        Number of decisions this value function plans for (t).
    """

    vectors: np.ndarray
    actions: list
    horizon: int = 0

    def __post_init__(self):
        self.vectors = np.atleast_2d(np.asarray(self.vectors))
        if len(self.actions) != len(self.vectors):
            raise ValueError(f"AlphaVectorPolicy: {len(self.vectors)} vectors but {len(self.actions)} actions")

    def __len__(self) -> int:
        return len(self.vectors)

    def values(self, B) -> np.ndarray:
        """V at each belief of ``B[..., S]``."""
        return (np.asarray(B) @ self.vectors.T).max(axis=-1)

    def value(self, b) -> float:
        return float(self.values(np.asarray(b, float)[None])[0])

    def best(self, B) -> np.ndarray:
        """Index of the maximising vector at each belief: the first of exactly equal maxima
        (:data:`apverify.conventions.EXACT_TIES`: the chosen vector's b·α is V(b) itself, and the
        solvers' own tie rule already decided which vectors exist)."""
        return EXACT_TIES.first(np.asarray(B) @ self.vectors.T, axis=-1)

    def action(self, b, t=None, history=()):
        """The action of the maximising vector at belief ``b``."""
        return self.actions[int(self.best(np.asarray(b, dtype=float)[None])[0])]

    def batch(self, B, t=None, histories=None) -> list:
        """The action at each belief of ``B[n, S]`` (one product for all)."""
        return [self.actions[i] for i in self.best(np.asarray(B, dtype=float))]

    @property
    def description(self) -> str:
        return f"alpha vectors ({len(self)}, t={self.horizon})"

    def __call__(self, b, history=()):
        return self.action(b)


@dataclass
class Decision:
    """One decision node visited by an evaluator (for hypothesis tests of the policy)."""

    root: int
    depth: int
    belief: np.ndarray
    history: tuple
    action: Any


def belief_policy(fn, description: str | None = None) -> Policy:
    """A policy of the belief only: π(b)."""
    return FunctionPolicy(fn, ("belief",), description or getattr(fn, "__name__", "belief policy"))


def history_policy(fn, description: str | None = None) -> Policy:
    """A policy of the action-observation history only: π(h)."""
    return FunctionPolicy(fn, ("history",), description or getattr(fn, "__name__", "history policy"))


def belief_history_policy(fn, description: str | None = None) -> Policy:
    """A policy of the belief and the history: π(b, h)."""
    return FunctionPolicy(fn, ("belief", "history"), description or getattr(fn, "__name__", "policy"))


def table_policy(table: dict, default=None, description: str = "table policy") -> Policy:
    """A policy given as a dict from history tuple to action (``default`` for missing keys)."""
    def act(h):
        if h in table:
            return table[h]
        if default is None:
            raise KeyError(f"table policy: no action for history {h!r}")
        return default
    return FunctionPolicy(act, ("history",), description)


def _history_key(history, index_of) -> list[int]:
    out = [len(history)]
    for a, z in history:
        out += [index_of(a), int(z)]
    return out


def random_history_policy(actions, seed: int = 0, description: str | None = None, *,
                          history_actions=None) -> Policy:
    """A fixed random deterministic function of the history, drawn from ``seed``.

    π(h) = actions[i] with i drawn by ``default_rng([seed, len(h), a_1, z_1, ...])`` (a_k the
    index of the k-th action of the history in ``history_actions``, which defaults to
    ``actions``): the same history gets the same action whatever the order of queries.
    """
    acts = list(actions)
    hist_acts = acts if history_actions is None else list(history_actions)
    index = {(tuple(a) if isinstance(a, (list, tuple)) else a): i for i, a in enumerate(hist_acts)}

    def index_of(a):
        return index[tuple(a) if isinstance(a, (list, tuple)) else a]

    def act(h):
        rng = np.random.default_rng([int(seed)] + _history_key(h, index_of))
        return acts[int(rng.integers(len(acts)))]
    return FunctionPolicy(act, ("history",), description or f"random history policy (seed {seed})")


def random_belief_policy(actions, n_states: int, seed: int = 0) -> Policy:
    """A fixed random deterministic function of the belief: π(b) = actions[argmax_i W_i · b] for a
    matrix W ~ N(0, 1) of shape (|A|, S) drawn from ``seed`` (ties to the lowest index)."""
    acts = list(actions)
    W = np.random.default_rng(seed).standard_normal((len(acts), n_states))
    return FunctionPolicy(lambda b: acts[int(np.argmax(W @ np.asarray(b, dtype=float)))], ("belief",),
                          f"random belief policy (seed {seed})")


def _n_positional(fn) -> int:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return 1
    params = list(sig.parameters.values())
    if any(p.kind == p.VAR_POSITIONAL for p in params):
        return 2
    return len([p for p in params if p.default is inspect.Parameter.empty
                and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)])


def as_policy(obj) -> Policy:
    """A :class:`Policy` from a Policy; a dict (history → action); a sequence of policies indexed
    by steps to go; a solver result with ``policies``; or a callable of the belief (one argument)
    or of (belief, t) (two)."""
    if isinstance(obj, Policy):
        return obj
    if obj is None:
        raise ValueError("policy: expected a policy, found None")
    if isinstance(obj, dict):
        return table_policy(obj)
    pols = getattr(obj, "policies", None)
    if pols is not None and not isinstance(obj, (list, tuple)) and not callable(obj):
        if not pols:
            raise ValueError(f"{getattr(obj, 'solver', 'result')}: no alpha-vector policies to follow")
        return SequencePolicy(pols, f"{getattr(obj, 'solver', 'solver')} policy")
    if isinstance(obj, Sequence) and not isinstance(obj, (str, bytes)):
        return SequencePolicy(obj)
    if callable(obj):
        args = ("belief", "t") if _n_positional(obj) >= 2 else ("belief",)
        return FunctionPolicy(obj, args, getattr(obj, "__name__", "policy"))
    raise TypeError(f"policy: expected a Policy, dict, sequence or callable, found {type(obj).__name__}")


# -- policies users name on the command line -----------------------------------------------------

def _json_action(a):
    if isinstance(a, (tuple, list, np.ndarray)):
        return [_json_action(x) for x in a]
    return int(a) if isinstance(a, (int, np.integer)) else a


def _read_action(a):
    return tuple(int(x) for x in a) if isinstance(a, list) else a


def save_alpha_vectors(path, policy, *, model_name: str | None = None) -> None:
    """Write an :class:`~apverify.results.AlphaVectorPolicy` (vectors and their actions) as JSON
    ``{"format": "apverify/alpha@1", "vectors": [[...]], "actions": [...], "horizon": h}``;
    a sensor-set action is a list of sensor indices."""
    data = {"format": ALPHA_FORMAT, "model": model_name, "horizon": int(getattr(policy, "horizon", 0)),
            "vectors": np.asarray(policy.vectors, dtype=float).tolist(),
            "actions": [_json_action(a) for a in policy.actions]}
    Path(path).write_text(json.dumps(data, indent=1) + "\n")


def _alpha_matrix(rows, where: str) -> np.ndarray:
    """``rows`` as an (n, S) float array of finite numbers; a ValueError naming ``where`` otherwise."""
    if not isinstance(rows, list) or not rows or not all(isinstance(r, list) for r in rows):
        raise ValueError(f"{where}: expected a non-empty list of vectors (lists of numbers)")
    width = len(rows[0])
    for i, r in enumerate(rows):
        if len(r) != width:
            raise ValueError(f"{where}: vector {i} has {len(r)} entries, vector 0 has {width}")
        for j, x in enumerate(r):
            if not isinstance(x, (int, float)) or isinstance(x, bool) or not np.isfinite(x):
                raise ValueError(f"{where}: entry {j} of vector {i} is {x!r}, expected a finite number")
    if width == 0:
        raise ValueError(f"{where}: vectors have no entries")
    return np.asarray(rows, dtype=float)


def _json_alpha_action(a, i: int, where: str):
    """An action of an alpha file: an integer index, or a list of integer sensor indices."""
    if isinstance(a, int) and not isinstance(a, bool):
        return a
    if isinstance(a, list) and all(isinstance(x, int) and not isinstance(x, bool) for x in a):
        return tuple(a)
    raise ValueError(f"{where}: actions[{i}] is {json.dumps(a)[:60]}, expected an action index or a list of "
                     "sensor indices")


def load_alpha_vectors(path):
    """Read an alpha-vector file: apverify JSON (:func:`save_alpha_vectors`) or pomdp-solve's
    ``.alpha`` (pairs of lines: the action index, then the vector).

    The file is data: every vector must have the same number of finite entries, every action
    must be an index (>= 0 in a ``.alpha``) or a list of indices, ``horizon`` an integer >= 0.
    Whether the widths and actions fit a model is checked by :mod:`apverify.user_policy`.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{p}: not UTF-8 text (byte at offset {exc.start}); expected an alpha-vector file") from None
    if text.lstrip().startswith("{"):
        try:
            data = json.loads(text, parse_constant=lambda c: float(c))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{p}:{exc.lineno}: invalid JSON: {exc.msg}") from None
        except (ValueError, RecursionError):
            raise ValueError(f"{p}: invalid JSON (a number too long or nesting too deep)") from None
        if not isinstance(data, dict):  # pragma: no cover - starts with "{"
            raise ValueError(f"{p}: expected a JSON object")
        if data.get("format") != ALPHA_FORMAT:
            raise ValueError(f"{p}: expected format {ALPHA_FORMAT!r}, found {data.get('format')!r}")
        vectors, actions = data.get("vectors"), data.get("actions")
        M = _alpha_matrix(vectors, str(p))
        if not isinstance(actions, list) or len(actions) != len(M):
            raise ValueError(f"{p}: expected a list of as many actions as vectors ({len(M)})")
        acts = [_json_alpha_action(a, i, str(p)) for i, a in enumerate(actions)]
        horizon = data.get("horizon", 0)
        horizon = 0 if horizon is None else horizon
        if not isinstance(horizon, int) or isinstance(horizon, bool) or not 0 <= horizon <= 10**6:
            raise ValueError(f"{p}: horizon is {json.dumps(horizon)[:60]}, expected an integer in [0, 1000000]")
        return AlphaVectorPolicy(M, acts, horizon)
    tokens = [line.split() for line in text.splitlines() if line.strip()]
    if len(tokens) % 2 or not tokens:
        raise ValueError(f"{p}: expected pairs of lines (action index, vector) as pomdp-solve writes")
    actions, rows = [], []
    for k in range(0, len(tokens), 2):
        head = tokens[k]
        if len(head) != 1 or not head[0].isdigit():
            raise ValueError(f"{p}: vector {k // 2}: expected an action index >= 0 on its own line, found "
                             f"{' '.join(head)[:60]!r}")
        actions.append(int(head[0]))
        try:
            rows.append([float(x) for x in tokens[k + 1]])
        except ValueError as exc:
            raise ValueError(f"{p}: vector {k // 2}: {exc}") from None
    return AlphaVectorPolicy(_alpha_matrix(rows, str(p)), actions)


def _import_user_module(mod_name: str):
    """Import the module a user names (this runs its code: that is what ``module:attr`` means).

    ``path/to/file.py`` is loaded from that file; a module name is looked up in the current
    directory first (as ``python -m`` does), then on ``sys.path``. Anything the import raises
    (a SyntaxError, an exception, ``sys.exit``) is the user's error, a ValueError naming it.
    """
    import importlib.util
    import os
    import sys

    try:
        if mod_name.endswith(".py"):
            path = Path(mod_name)
            if not path.is_file():
                raise ValueError(f"policy: {mod_name}: no such file")
            name = "apverify_user_policy_" + path.stem.replace("-", "_")
            spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                sys.modules.pop(name, None)
                raise
            return module
        cwd = os.getcwd()
        added = cwd not in sys.path and "" not in sys.path
        if added:
            sys.path.insert(0, cwd)
        try:
            return importlib.import_module(mod_name)
        finally:
            if added:
                sys.path.remove(cwd)
    except ValueError:
        raise
    except ModuleNotFoundError as exc:
        if exc.name is not None and mod_name.split(".")[0] == exc.name.split(".")[0] or exc.name == mod_name:
            raise ValueError(f"policy: cannot import {mod_name!r} (no module named {exc.name!r} in the current "
                             "directory or on sys.path; set PYTHONPATH, or name a file: path/to/file.py:attr)") from None
        raise ValueError(f"policy: importing {mod_name!r} failed: {exc}") from None
    except SyntaxError as exc:
        raise ValueError(f"policy: importing {mod_name!r} failed: SyntaxError: {exc.msg} "
                         f"({Path(exc.filename or mod_name).name}, line {exc.lineno})") from None
    except SystemExit as exc:
        raise ValueError(f"policy: importing {mod_name!r} called sys.exit({exc.code!r})") from None
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's module failed to import: their error
        detail = " ".join(str(exc).split())[:200]
        raise ValueError(f"policy: importing {mod_name!r} failed: {type(exc).__name__}"
                         f"{': ' + detail if detail else ''}") from None


def _check_callable(obj, spec: str) -> None:
    """A function policy must be callable as f(belief) or f(belief, t) (``as_policy``'s forms)."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return                       # a builtin without a signature: its first call decides
    params = list(sig.parameters.values())
    kw_only = [p.name for p in params if p.kind == p.KEYWORD_ONLY and p.default is inspect.Parameter.empty]
    if kw_only:
        raise ValueError(f"policy: {spec}: has required keyword-only argument(s) {', '.join(kw_only)}; expected "
                         "a function of (belief) or (belief, t)")
    for args in (("belief",), ("belief", "t")):
        try:
            sig.bind(*args)
            return
        except TypeError:
            continue
    raise ValueError(f"policy: {spec}: takes {sig}; expected a function of (belief) or (belief, t)")


def load_policy(spec: str) -> Policy:
    """The policy a user names: an existing file is an alpha-vector file; otherwise ``module:attr``
    names a Python object (a Policy, or anything :func:`as_policy` accepts). Naming a module
    imports it, which runs its code (:func:`_import_user_module`); the model-aware checks of each
    decision are :func:`apverify.user_policy.load_user_policy`'s."""
    spec = str(spec)
    path = Path(spec)
    if path.is_file():
        return as_policy(load_alpha_vectors(path))
    if ":" not in spec:
        if path.suffix.lower() in (".json", ".alpha") or "/" in spec:
            raise ValueError(f"policy: {spec}: no such file")
        raise ValueError(f"policy: expected an alpha-vector file or a Python entry point 'module:attr', found {spec!r}")
    mod_name, _, attr = spec.partition(":")
    if not mod_name or not attr:
        raise ValueError(f"policy: expected 'module:attr', found {spec!r}")
    obj = _import_user_module(mod_name)
    for part in attr.split("."):
        if not part.isidentifier() or not hasattr(obj, part):
            raise ValueError(f"policy: {mod_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if isinstance(obj, (Policy, dict, list, tuple)) or getattr(obj, "policies", None) is not None:
        try:
            return as_policy(obj)
        except TypeError as exc:
            raise ValueError(f"{spec}: {exc}") from None
    if isinstance(obj, type) or not callable(obj):
        kind = "a class" if isinstance(obj, type) else f"{type(obj).__name__}"
        raise ValueError(f"policy: {spec}: is {kind} {_short_repr(obj)}; expected a Policy or a function of (belief) or (belief, t)")
    _check_callable(obj, spec)
    return as_policy(obj)


def _short_repr(obj) -> str:
    text = repr(obj)
    return text if len(text) <= 40 else text[:37] + "..."


def with_user_policy(options: dict, check, load=None) -> dict:
    """A check's options with ``policy=SPEC`` (:func:`load_policy`) turned into its ``policies``
    option: the families it measures (the given ``policies``, else its default) plus the user's
    policy, which the check then treats as one more π of its "for all π". ``load`` reads the spec
    (:func:`load_policy` by default; the command line passes :func:`apverify.user_policy.load_user_policy`)."""
    options = dict(options)
    spec = options.pop("policy")
    params = inspect.signature(check).parameters
    if "policies" not in params or not isinstance(params["policies"].default, str):
        raise ValueError("policy: this check takes no families of policies to add one to")
    families = options.get("policies", params["policies"].default)
    options["policies"] = [families, spec if isinstance(spec, Policy) else (load or load_policy)(spec)]
    return options
