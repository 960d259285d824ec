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


# -- classic files: rewritten they read as the same model; mutated, as a model or the reader's error --

from apverify.formats.cassandra import tokenize  # noqa: E402
from apverify.errors import FormatError  # noqa: E402

CLASSIC = ["tiger.95.POMDP", "tiger.aaai.POMDP", "Tiger.sarsop.pomdp", "1d.POMDP", "ejs1.POMDP", "ejs2.POMDP",
           "ejs3.POMDP", "concert.POMDP", "parr95.95.POMDP", "manuel-hartman.2013-09-19.POMDP"]
CLASSIC_TEXTS = {n: (DATA / "peer-models" / n).read_text() for n in CLASSIC}


def _reference(name):
    """The file as read; equal to pomdp-solve's parse of it (benchmarks/reader_differential.py)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return parse_pomdp(CLASSIC_TEXTS[name], source=name)


REFERENCES = {n: _reference(n) for n in CLASSIC}
_NUMBER = r"(?<![\w.+-])([0-9]+\.[0-9]+)(?![\w.])"


@st.composite
def rewrites(draw):
    """A classic file rewritten without changing its meaning under the grammar: line ends, tabs,
    line breaks between tokens, comments, numbers in other spellings (exponents, trailing zeros,
    a trailing point), no final newline."""
    import re

    name = draw(st.sampled_from(CLASSIC))
    text = CLASSIC_TEXTS[name]
    if draw(st.booleans()):      # the same decimal in another spelling reads as the same double
        spans = [m.span(1) for m in re.finditer(_NUMBER, text)]
        for a, b in sorted(draw(st.lists(st.sampled_from(spans), max_size=8, unique=True)) if spans else [],
                           reverse=True):
            whole, frac = text[a:b].split(".")
            form = draw(st.sampled_from(["exp", "zeros", "E"]))
            digits = (whole + frac).lstrip("0") or "0"
            new = {"exp": f"{digits}e-{len(frac)}", "zeros": text[a:b] + "000",
                   "E": f"{whole}{frac}E-{len(frac)}" if whole != "0" else f"{digits}E-{len(frac)}"}[form]
            text = text[:a] + new + text[b:]
    if draw(st.booleans()):      # a line break or a comment after some token
        lines = text.split("\n")
        for i in sorted(draw(st.lists(st.integers(0, len(lines) - 1), max_size=6, unique=True)), reverse=True):
            if "#" not in lines[i] and " " in lines[i].strip():
                j = lines[i].strip().index(" ")
                head, tail = lines[i].strip()[:j], lines[i].strip()[j:]
                lines[i] = head + draw(st.sampled_from(["\n", " # note\n", "\n\n\t"])) + tail
        text = "\n".join(lines)
    if draw(st.booleans()):
        text = text.replace(" ", "\t")
    if draw(st.booleans()):
        text = text.replace("\n", "\r\n")
    if draw(st.booleans()):
        text = text.rstrip("\r\n")
    return name, text


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rewrites())
def test_a_classic_file_rewritten_without_changing_its_meaning_reads_as_the_same_model(case):
    import warnings

    import numpy as np

    name, text = case
    ref = REFERENCES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = parse_pomdp(text, source=name)
    for field in ("T", "O", "R", "initial_belief"):
        assert np.array_equal(getattr(m, field), getattr(ref, field)), field
    assert (m.discount, m.states, m.actions, m.observations) == (ref.discount, ref.states, ref.actions,
                                                               ref.observations)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutants(list(CLASSIC_TEXTS.values())))
def test_a_mutated_classic_file_reads_as_a_model_or_raises_the_readers_error(text):
    """Never another exception: FormatError (naming the line when one applies), or the refusal of a
    declared size over the limits before anything is allocated."""
    import warnings

    with resources.using(LIMITS), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            parse_pomdp(text, source="mutant.pomdp")
        except FormatError as exc:
            assert str(exc).startswith("mutant.pomdp")
            if exc.line is not None:   # a line the file has
                assert 1 <= exc.line <= text.count("\n") + 1
        except ResourceLimitExceeded:
            pass


def test_the_rewrites_change_the_text_and_the_tokenizer_sees_the_same_numbers():
    """Negative control: a spelling the grammar reads differently ('.85', or 0.85 as 0.86) is not a
    rewrite: the model read differs or the file is refused."""
    import numpy as np

    text = CLASSIC_TEXTS["tiger.95.POMDP"]
    assert "0.85" in text and len(tokenize(text)) > 20
    with pytest.raises(FormatError):
        parse_pomdp(text.replace("0.85", ".85"))
    changed = parse_pomdp(text.replace("0.85 0.15", "0.86 0.14"))
    assert not np.array_equal(changed.O, REFERENCES["tiger.95.POMDP"].O)
