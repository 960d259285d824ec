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
