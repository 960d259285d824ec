"""Tests for apverify.dynamics_view: the exact view reads floats as decimals and checks rows."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from apverify.dynamics_view import to_fraction_array
from tests.naive_tree import optimal_value
from apverify.frameworks import RhoPOMDP
from apverify.problems import ring_tracking
from tests.apverify._framework_cases import unit_vectors


# -- the exact view ------------------------------------------------------------------------------------

def test_exact_view_reads_floats_as_decimals_and_checks_rows():
    view = RhoPOMDP(ring_tracking(4, 1, p=0.5, stay=0.5), unit_vectors(4)).as_exact()
    assert view.exact and view.transition(())[0, 1] == F(1, 4) and view.initial_belief[0] == F(1, 4)
    assert optimal_value(view, 2) == optimal_value(view, 2, exact=True)
    with pytest.raises(ValueError, match="summing to 1 exactly"):  # (1 - 0.7)/2 = 0.15000000000000002
        RhoPOMDP(ring_tracking(3, 1), unit_vectors(3)).as_exact()
    with pytest.raises(ValueError, match="PWLC"):
        RhoPOMDP(ring_tracking(3, 1)).as_exact()
    assert to_fraction_array(np.array([0.1, 2]))[0] == F(1, 10)
