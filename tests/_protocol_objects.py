"""Small objects for tests of the :class:`apverify.model.Model` protocol."""

import numpy as np


class HalfModel:
    """Every accessor of the protocol but ``unwrap``: not a Model (a negative control)."""

    n_states, discount, initial_belief, belief_reward = 2, 0.9, np.array([0.5, 0.5]), None

    def action_list(self):
        return [0]

    def transition(self, a):
        return np.eye(2)

    def observation(self, a):
        return np.eye(2)


class ForeignModel(HalfModel):
    """Satisfies the runtime protocol, but is none of apverify's model types."""

    def unwrap(self):
        return self


class ProtocolCopy:
    """A built-in model seen only through the :class:`apverify.model.Model` protocol (and, for a
    sensor-selection model, the attributes :mod:`apverify.kernel` reads: ``n_sensors``, ``budget``,
    ``budget_mode``, ``sensors``): no apverify type, no subclass, no ``T``/``O``/``R`` arrays. Every
    solver must give it the numbers of the model it copies (``tests/test_protocol_models.py``).

    ``perturb`` moves probability mass in the first transition row (a negative control: the
    differential tests must see it)."""

    def __init__(self, model, perturb: float = 0.0):
        self._m = model
        self.exact = bool(model.exact) and not perturb
        self.n_states = model.n_states
        self.discount = model.discount
        self.initial_belief = np.array(model.initial_belief)
        self.belief_reward = model.belief_reward
        self.state_reward = None if model.state_reward is None else np.array(model.state_reward)
        self.name = f"protocol/{getattr(model, 'name', '') or 'model'}"
        self._perturb = perturb
        if hasattr(model, "n_sensors"):
            self.n_sensors, self.budget, self.budget_mode = model.n_sensors, model.budget, model.budget_mode
            self.sensors = [np.array(o) for o in model.sensors]

    def action_list(self):
        return list(self._m.action_list())

    def transition(self, a):
        T = np.array(self._m.transition(a))
        if self._perturb:
            T = T.astype(float)
            T[0, 0] -= self._perturb
            T[0, -1] += self._perturb
        return T

    def observation(self, a):
        return np.array(self._m.observation(a))

    def unwrap(self):
        return self
