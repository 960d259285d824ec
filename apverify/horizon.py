r"""A finite horizon as part of the model: :func:`fixhorizon` (FiniteHorizonPOMDPs.jl's ``fixhorizon``).

``fixhorizon(model, h, terminal=...)`` is the model solved for h decisions with terminal value
V_0 — the problem a finite-horizon solver solves, written once, next to the model, instead of a
``horizon=``/``terminal=`` pair repeated on every solver::

    from apverify.horizon import fixhorizon
    problem = fixhorizon(ring_tracking(cells=4, k=2), 3, terminal="zero")
    TreeSolver().solve(problem)                       # V_0..V_3 with V_0 = 0
    ExactVISolver().solve(problem)
    PBVISolver(maximizer="greedy", tangents=...).solve(problem)
    BoundsSolver().interval(problem, b)
    apverify.testing.check_solver(MySolver(), [problem])

**Which path is primary.** The wrapped model is the primary form for library code: the problem
carries its horizon and V_0, every solver reads them from it. The solvers' own ``horizon`` and
``terminal`` parameters stay as the backward-compatible path (the command line uses them): a
solver built with them solves a bare model exactly as before. Both paths give bit-identical
results (``tests/apverify/test_horizon.py``). A wrapped model next to an *explicit* solver
parameter that says something else (another horizon, another V_0) is refused with one line
(:class:`~apverify.errors.UsageError`): one of them would be silently ignored. A parameter left at
its default (None), or equal to the wrapper's, is not a conflict.

**Terminal.** V_0 is resolved once, by the kernel (:func:`apverify.kernel.compile_model`, through
:func:`apverify.conventions.resolve_terminal`): ``fixhorizon`` compiles the model to check it,
so that ``terminal="rho"`` on a model without a belief reward (tiger) is refused here, in one
line, and ``terminal=None`` becomes the convention in force ("rho" with a belief reward, else
"zero"). ``terminal`` may also be α-vectors (an (m, S) array: V_0(b) = max_α b·α) or a callable
``B -> values`` (the tree and the bounds engine), as every solver's ``terminal`` parameter.

The wrapper answers every attribute of the model it wraps (``n_states``, ``initial_belief``,
``action_list()``, ...), so code that only reads the model protocol reads it unchanged; solvers
take ``.model``, ``.horizon`` and ``.terminal`` apart through :func:`split` (or :func:`bind`).
"""

from __future__ import annotations

import copy

import numpy as np

from apverify.conventions import check_horizon
from apverify.errors import UsageError
from apverify.kernel import compile_model

__all__ = ["FixedHorizonModel", "fixhorizon", "is_fixed", "split", "bind", "missing_horizon"]


class FixedHorizonModel:
    """A model with a fixed horizon h (decisions) and terminal value V_0 (:func:`fixhorizon`).

    Attributes
    ----------
    model : object
        The model wrapped (anything :func:`apverify.kernel.compile_model` reads, views included).
    horizon : int
        h, the number of decisions.
    terminal : {"rho", "zero"}, ndarray (m, S) or callable
        V_0 as the kernel resolved it (a convention name, never None), or the vectors or callable given.
    """

    #: The attribute the kernel reads (it never tests types): this object fixes a horizon.
    fixes_horizon = True

    def __init__(self, model, horizon: int, terminal):
        self.model = model
        self.horizon = horizon
        self.terminal = terminal

    def __getattr__(self, name):
        # only called for names the wrapper lacks: the model protocol reads through to the model
        if name.startswith("__") or name in ("model", "horizon", "terminal"):
            raise AttributeError(name)
        return getattr(self.model, name)

    def bind(self, horizon=None, terminal=None) -> tuple:
        """``(model, horizon, terminal)``: this wrapper's, after checking that an explicit
        ``horizon``/``terminal`` (not None) says the same; else :class:`UsageError`, one line."""
        if horizon is not None and not _same_horizon(horizon, self.horizon):
            raise UsageError(f"horizon: the solver was given horizon={horizon!r} and the model is "
                             f"fixhorizon(..., {self.horizon}); give the horizon once (drop the solver's "
                             "horizon= or the wrapper)")
        if terminal is not None and not _same_terminal(terminal, self.terminal):
            raise UsageError(f"terminal: the solver was given terminal={_show(terminal)} and the model is "
                             f"fixhorizon(..., terminal={_show(self.terminal)}); give V_0 once (drop the "
                             "solver's terminal= or the wrapper's)")
        return self.model, self.horizon, self.terminal

    def __repr__(self) -> str:
        name = getattr(self.model, "name", None) or type(self.model).__name__
        return f"fixhorizon({name}, {self.horizon}, terminal={_show(self.terminal)})"


def fixhorizon(model, horizon: int, terminal=None) -> FixedHorizonModel:
    """``model`` solved for ``horizon`` decisions with terminal value ``terminal`` (module docstring).

    Parameters
    ----------
    model : object satisfying :class:`apverify.model.Model` (or a framework view)
    horizon : int
        h >= 0, the number of decisions (:mod:`apverify.conventions`).
    terminal : {"rho", "zero"}, None, ndarray (m, S) or callable
        V_0; None: "rho" with a belief reward, else "zero". Resolved by the kernel, now.

    Raises
    ------
    ValueError
        A horizon that is not an integer >= 0, an unknown convention, or vectors of the wrong shape.
    apverify.errors.ConventionError
        ``terminal="rho"`` on a model without a belief reward.
    """
    h = check_horizon(horizon)
    if getattr(model, "fixes_horizon", False):
        model, h0, t0 = model.bind(h, terminal)    # a wrapper of a wrapper: the same h and V_0, or refused
        return FixedHorizonModel(model, h0, t0)
    resolved = compile_model(model, terminal, views=True).terminal
    kept = terminal if resolved in ("vectors", "callable") else resolved
    return FixedHorizonModel(model, h, kept)


def is_fixed(model) -> bool:
    """Whether ``model`` carries its horizon and V_0 (:func:`fixhorizon`)."""
    return bool(getattr(model, "fixes_horizon", False))


def split(model, horizon=None, terminal=None) -> tuple:
    """``(model, horizon, terminal)`` of a solve: a wrapped model's own (an explicit parameter that
    conflicts refused, :meth:`FixedHorizonModel.bind`), else ``model`` and the parameters as given."""
    if is_fixed(model):
        return model.bind(horizon, terminal)
    return model, horizon, terminal


def bind(solver, model):
    """``(solver, model)`` for a solver's ``solve(model)``: a wrapped model gives a copy of the
    solver carrying the wrapper's horizon and terminal (its ``horizon``/``terminal`` attributes,
    after the conflict check of :meth:`FixedHorizonModel.bind`) and the model it wraps; a bare
    model gives ``None`` (solve with the solver's own parameters)."""
    if not is_fixed(model):
        return None
    inner, h, terminal = model.bind(getattr(solver, "horizon", None), getattr(solver, "terminal", None))
    bound = copy.copy(solver)
    bound.horizon, bound.terminal = h, terminal
    return bound, inner


def missing_horizon(horizon, name: str = "horizon") -> int:
    """``horizon`` checked (an integer >= 0); None says how to give one, in one line."""
    if horizon is None:
        raise ValueError(f"{name}: expected an integer >= 0, found None; give the solver horizon= or solve "
                         "apverify.horizon.fixhorizon(model, h)")
    return check_horizon(horizon, name)


def _same_horizon(a, b) -> bool:
    return not isinstance(a, bool) and isinstance(a, (int, np.integer)) and int(a) == int(b)


def _same_terminal(a, b) -> bool:
    if a is b:
        return True
    if isinstance(a, str) or isinstance(b, str):
        return isinstance(a, str) and isinstance(b, str) and a == b
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        return a.shape == b.shape and bool(np.all(a == b))
    return False


def _show(terminal) -> str:
    if isinstance(terminal, np.ndarray):
        return f"<{terminal.shape[0]} vectors>" if terminal.ndim == 2 else "<vectors>"
    if callable(terminal):
        return f"<callable {getattr(terminal, '__name__', type(terminal).__name__)}>"
    return repr(terminal)
