"""The one model protocol (apverify.model.Model): every model and view answers it, unwraps the
same way, and the exact engine gives a view and the model it reads the same values."""

from __future__ import annotations

import numpy as np
import pytest

from apverify.frameworks import RhoPOMDP
from apverify.model import Model
from apverify.problems import ring_tracking
from apverify.reductions import reduce_rho_to_ir
from apverify.rewards import PWLCReward
from apverify.testing import check_model, mobile_line, tiger
from solvers.tree import optimal_values
from tests._protocol_objects import ForeignModel, HalfModel


def _models():
    ring = ring_tracking(cells=3, k=1)
    ring.belief_reward = PWLCReward(np.eye(3))
    rp = RhoPOMDP(ring)
    return {"pomdp": tiger(), "ap": ring, "mobile": mobile_line(), "rho": rp,
            "ir": reduce_rho_to_ir(rp), "rho-of-pomdp": RhoPOMDP(tiger())}


@pytest.mark.parametrize("name", sorted(_models()))
def test_every_model_and_view_satisfies_the_protocol(name):
    m = _models()[name]
    assert isinstance(m, Model)
    base = m.unwrap()
    assert base.unwrap() is base and type(base).__name__ in ("POMDP", "ActivePerceptionPOMDP")
    a = m.action_list()[0]
    assert np.asarray(m.transition(a)).shape == (m.n_states, m.n_states)
    assert np.asarray(m.observation(a)).shape[0] == m.n_states
    R = m.state_reward
    assert R is None or np.asarray(R).shape == (m.n_states, len(m.action_list()))
    check_model(m)


def test_a_view_unwraps_to_the_model_it_reads():
    models = _models()
    assert models["rho"].unwrap() is models["ir"].unwrap()
    assert models["rho-of-pomdp"].unwrap().name == "tiger"


def test_the_ir_belief_reward_is_the_reduction_rho():
    """POMDPIR.belief_reward is ρ(b) = max_{a_p} Σ_s b(s) R(s, a_p): the engine gives the IR
    (decomposed) and the ρPOMDP of that reward the same V*."""
    ir = _models()["ir"]
    back = RhoPOMDP(ir.unwrap(), ir.belief_reward, ir.state_reward)
    B = np.random.default_rng(0).dirichlet(np.ones(3), 4)
    a, b = optimal_values(ir, [1, 2], beliefs=B), optimal_values(back, [1, 2], beliefs=B)
    for t in (1, 2):
        np.testing.assert_allclose(a[t], b[t], rtol=0, atol=1e-12)


def test_negative_control_an_object_without_unwrap_is_not_a_model():
    assert not isinstance(HalfModel(), Model) and isinstance(ForeignModel(), Model)
