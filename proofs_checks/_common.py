r"""Machinery shared by the claim checks of Section 6 and its appendix, in rooms of one concern each
(this module re-exports them, so that ``from proofs_checks._common import ...`` keeps working):

* :mod:`proofs_checks._policies` — the value functions and policies a check measures
  (:class:`PolicySpec`, :func:`policy_set`, the open-loop, linear and myopic policies; the myopic
  one maximizes with :class:`apverify.maximize.Exhaustive` and its tie rule);
* :mod:`proofs_checks._cases` — belief sets, the set-up of a check, Q tables as cases, shifts;
* :mod:`proofs_checks._verdicts` — lattice conclusions, per-case verdicts, witnesses;
* :mod:`proofs_checks._convexity` — Jensen chords, midpoint convexity and the "for all π" hypotheses;
* :mod:`proofs_checks._format` — JSON-friendly floats, choice options, belief rows, element names.
"""

from __future__ import annotations

from proofs_checks._cases import (SHIFTS, Case, assumed, belief_set, belief_stream_seed, beliefs_and_policies,
                                  paper_shift_hypothesis, policy_values, q_cases, q_rows, reject_options,
                                  reward_floor, sensor_lattices, shift_amount, shift_weight)
from proofs_checks._convexity import (convexity_for_all_policies, decide_by_structure, jensen_chord,
                                      lemma4_structure, midpoint_convexity, proof_class_convexity,
                                      refute_by_construction, rho_convex, switching_policy_monotonicity)
from proofs_checks._format import belief_rows, element_names, fl, held_word, parse_choice
from proofs_checks._policies import (FAMILIES, PROOF_FAMILIES, LinearBeliefPolicy, MyopicPolicy, OpenLoopPolicy,
                                     PolicySpec, family_option, policy_set)
from proofs_checks._verdicts import (Record, case_witness, conclusion_of, lattice_check, lattice_status,
                                     per_case_verdict)

__all__ = [
    "PolicySpec", "OpenLoopPolicy", "LinearBeliefPolicy", "MyopicPolicy", "policy_set", "family_option",
    "belief_set", "belief_rows", "reject_options", "beliefs_and_policies", "assumed",
    "Case", "q_rows", "q_cases", "sensor_lattices", "shift_weight", "reward_floor", "shift_amount",
    "SHIFTS", "lattice_check", "lattice_status", "conclusion_of", "Record", "per_case_verdict", "case_witness", "policy_values",
    "midpoint_convexity", "jensen_chord", "element_names", "fl", "parse_choice", "FAMILIES", "PROOF_FAMILIES",
    "rho_convex", "convexity_for_all_policies", "proof_class_convexity", "paper_shift_hypothesis",
    "switching_policy_monotonicity", "refute_by_construction", "lemma4_structure", "decide_by_structure",
    "held_word", "belief_stream_seed",
]
