r"""One model's dynamics seen in one numeric mode: the base of the framework views.

:class:`DynamicsView` wraps a :class:`~apverify.model.POMDP` (actions are indices or names) or an
:class:`~apverify.model.ActivePerceptionPOMDP` (actions are sorted tuples of sensors), or any object of
the :class:`~apverify.model.Model` protocol, and answers
``action_list()``, ``transition(a)``, ``observation(a)``, ``discount`` and ``initial_belief`` like
the model, as stored, as float64 or as exact :class:`~fractions.Fraction` arrays; no model is
copied. :class:`~apverify.frameworks.RhoPOMDP` and :class:`~apverify.frameworks.POMDPIR` add the
reward of their framework to it. :func:`to_fraction_array` reads floats as the decimals they
print as, so a model written with decimals becomes the rational model its author meant.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from apverify.kernel import is_sensor_model, to_fraction_array
from apverify.model import Model, is_exact

__all__ = ["DynamicsView", "to_fraction_array"]


class DynamicsView:
    """Dynamics of ``model`` in one numeric mode: as stored, float64, or exact Fractions."""

    def __init__(self, model, numeric: str | None = None):
        if not isinstance(model, Model):
            raise TypeError(f"model: expected a POMDP, an ActivePerceptionPOMDP or an object of the "
                            f"apverify.model.Model protocol, found {type(model).__name__}")
        self.model = model
        self._numeric = numeric  # None (as stored), "float" or "exact"
        self._actions = list(model.action_list())
        self._index = {a: i for i, a in enumerate(self._actions)}
        names = getattr(model, "actions", None)
        if not is_sensor_model(model) and isinstance(names, (list, tuple)):  # a POMDP's actions by name
            self._index.update({name: i for i, name in enumerate(names) if name not in self._index})
        self._cache: dict = {}

    # the model's interface -------------------------------------------------------------------
    @property
    def numeric(self) -> str | None:
        """The numeric mode: ``None`` (as stored), ``"float"`` or ``"exact"``."""
        return self._numeric

    @property
    def n_states(self) -> int:
        return self.model.n_states

    @property
    def states(self) -> list[str]:
        return self.model.states

    @property
    def name(self):
        return self.model.name

    def action_list(self) -> list:
        """The (normal) actions, as the model names them."""
        return list(self._actions)

    def action_index(self, action) -> int:
        """Index of ``action``: a label of :meth:`action_list`, an index, or a POMDP action name."""
        key = tuple(action) if isinstance(action, (list, tuple)) else action
        if key in self._index:
            return self._index[key]
        if isinstance(key, (int, np.integer)) and 0 <= int(key) < len(self._actions):
            return int(key)
        raise ValueError(f"action: expected one of {self._actions[:8]}{'...' if len(self._actions) > 8 else ''}, "
                         f"found {action!r}")

    def action_label(self, action):
        return self._actions[self.action_index(action)]

    def _cast(self, arr, field):
        if self._numeric == "float":
            return np.asarray(arr, dtype=float)
        if self._numeric == "exact":
            return to_fraction_array(arr, field)
        return arr

    def _cached(self, key, make):
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def transition(self, action) -> np.ndarray:
        """``Pr(s' | s, 𝐚_n)``, shape (S, S)."""
        a = self.action_label(action)
        return self._cached(("T", a), lambda: self._cast(self.model.transition(a), "T"))

    def observation(self, action) -> np.ndarray:
        """``Pr(𝐳 | s', 𝐚_n)``, shape (S, Z_𝐚)."""
        a = self.action_label(action)
        return self._cached(("O", a), lambda: self._cast(self.model.observation(a), "O"))

    @property
    def discount(self):
        d = self.model.discount
        if self._numeric == "float":
            return float(d)
        if self._numeric == "exact" and not isinstance(d, Fraction):
            return Fraction(repr(float(d)))
        return d

    @property
    def initial_belief(self) -> np.ndarray:
        return self._cast(self.model.initial_belief, "initial_belief")

    def unwrap(self):
        """The :class:`~apverify.model.POMDP` or :class:`~apverify.model.ActivePerceptionPOMDP`
        under this view (the :class:`~apverify.model.Model` protocol's one way to unwrap)."""
        return self.model.unwrap()

    def _rational(self) -> bool:
        return getattr(self.model, "exact", False) and is_exact(np.asarray(self.model.initial_belief))

    def _check_exact_rows(self) -> None:
        for a in self._actions:
            for field, mat in (("T", self.transition(a)), ("O", self.observation(a))):
                sums = mat.sum(axis=1)
                bad = [i for i, v in enumerate(sums) if v != 1]
                if bad:
                    raise ValueError(f"{field}[{a!r}][{bad[0]}, :]: expected a row summing to 1 exactly "
                                     f"after reading floats as decimals, found {sums[bad[0]]}")
        if sum(self.initial_belief) != 1:
            raise ValueError("initial_belief: expected entries summing to 1 exactly")
