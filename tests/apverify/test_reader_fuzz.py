"""Fuzzing the readers: a mutated ``.pomdp``, JSON model or generator spec is read or refused.

Every mutant either gives a model or raises one of the input errors that ``apverify`` reports as
exit 2 (:data:`apverify.errors.INPUT_ERRORS`, :class:`~apverify.errors.ResourceLimitExceeded`) —
never another exception (IndexError, ZeroDivisionError, RecursionError, numpy's errors, ...).
Mutations: delete a span, insert a hostile token (NaN, inf, 1e400, 1/0, huge counts, keywords,
brackets), replace a number, duplicate a line. ``FUZZ_EXAMPLES`` per reader (``tests/conftest.py``):
10,000 ``.pomdp`` mutants in the ``ci`` hypothesis profile. Marked slow.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from apverify import resources
from apverify.errors import INPUT_ERRORS, ResourceLimitExceeded
from apverify.formats.cassandra import parse_pomdp
from apverify.formats.json_model import model_from_json
from apverify.problems import from_spec
from tests.apverify._bad_inputs import GOOD_AP, GOOD_FLAT, GOOD_POMDP
from tests.conftest import DATA, FUZZ_EXAMPLES

REFUSALS = INPUT_ERRORS + (ResourceLimitExceeded,)
#: Small limits, so that a mutant that declares 3000 states is refused rather than allocated.
LIMITS = resources.Limits(max_memory=64 << 20, max_nodes=100_000)

PEERS = ["tiger.95.POMDP", "1d.POMDP", "Tiger.sarsop.pomdp"]   # small: ~3 ms a parse
POMDP_TEXTS = [GOOD_POMDP] + [(DATA / "peer-models" / n).read_text() for n in PEERS]
JSON_TEXTS = [json.dumps(GOOD_AP), json.dumps(GOOD_FLAT), json.dumps(GOOD_AP, indent=1)]

HOSTILE = ["nan", "NaN", "inf", "-inf", "Infinity", "1e400", "-1e400", "1e308", "1/0", "0/0", "-1", "0",
           "99999", "100000000", "1" * 30, "2.5", "-0", "1e-400", ":", "*", "-", "\n", " ", "#", "T:",
           "O:", "R:", "states:", "actions:", "observations:", "discount:", "start:", "start include:",
           "identity", "uniform", "reset", "values:", "cost", "[", "]", "{", "}", ",", '"', "null", "true",
           '"1/0"', '"kind"', '"budget_mod"', "\x00", "\xff", "é"]


@st.composite
def mutants(draw, texts):
    text = draw(st.sampled_from(texts))
    for _ in range(draw(st.integers(1, 4))):
        n = len(text)
        i = draw(st.integers(0, n))
        op = draw(st.sampled_from(["delete", "insert", "replace", "duplicate"]))
        if op == "delete":
            j = draw(st.integers(i, min(n, i + 40)))
            text = text[:i] + text[j:]
        elif op == "insert":
            tok = draw(st.sampled_from(HOSTILE) | st.text(max_size=6))
            text = text[:i] + tok + text[i:]
        elif op == "replace":
            j = draw(st.integers(i, min(n, i + 8)))
            text = text[:i] + draw(st.sampled_from(HOSTILE)) + text[j:]
        else:
            start = text.rfind("\n", 0, i) + 1
            end = text.find("\n", i)
            end = n if end < 0 else end
            text = text[:end] + "\n" + text[start:end] + text[end:]
    return text


def fuzz(reader: str):
    return settings(max_examples=FUZZ_EXAMPLES[reader], deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.mark.slow
@fuzz("pomdp")
@given(mutants(POMDP_TEXTS))
def test_a_mutated_pomdp_file_is_read_or_refused(text):
    with resources.using(LIMITS):
        try:
            parse_pomdp(text, source="mutant.pomdp")
        except REFUSALS:
            pass


@pytest.mark.slow
@fuzz("json")
@given(mutants(JSON_TEXTS))
def test_a_mutated_json_model_is_read_or_refused(text):
    from apverify.errors import FormatError

    with resources.using(LIMITS):
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, RecursionError):
            return   # read_json_model turns these into a FormatError (test_bad_input_corpus)
        try:
            model_from_json(data, source="mutant.json")
        except REFUSALS:
            pass
        except FormatError:
            pass


SPEC_ALPHABET = "ringmulpaxor:budgetcells=kpstaymodefalse_positivediscountoffsetseed,0123456789.-+e/nanif "


@pytest.mark.slow
@fuzz("spec")
@given(st.sampled_from(["ring:", "random:", "xor:", "parity:", "multi:", "budget:", "robot:", "mall:",
                        "important:", ""]), st.text(SPEC_ALPHABET, max_size=30))
def test_a_random_generator_spec_builds_a_model_or_is_refused(prefix, rest):
    with resources.using(LIMITS):
        try:
            from_spec(prefix + rest)
        except REFUSALS:
            pass


def test_the_fuzzers_exercise_refusals_and_successes():
    """Negative control: the mutants are not all trivially fine or all trivially broken."""
    ok = refused = 0
    for text in [GOOD_POMDP, GOOD_POMDP.replace("0.85", "nan"), GOOD_POMDP.replace("states: left right", "states: 99999")]:
        with resources.using(LIMITS):
            try:
                parse_pomdp(text)
                ok += 1
            except REFUSALS:
                refused += 1
    assert (ok, refused) == (1, 2)
