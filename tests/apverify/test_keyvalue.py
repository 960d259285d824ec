"""The one KEY=VALUE parser (apverify.keyvalue): round trip, typing, and every refusal."""

import json
import math

import pytest
from hypothesis import given, strategies as st

from apverify.errors import UsageError
from apverify.keyvalue import parse_assignments, parse_value, split_assignment

keys = st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True)
json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(st.characters(min_codepoint=97, max_codepoint=122), min_size=1, max_size=6),
    lambda inner: st.lists(inner, max_size=3), max_leaves=6)


@given(st.dictionaries(keys, json_values, max_size=5))
def test_round_trip(d):
    items = [f"{k}={json.dumps(v)}" for k, v in d.items()]
    assert parse_assignments(items, "--option") == d


@given(keys, st.text(st.characters(min_codepoint=97, max_codepoint=122), min_size=1, max_size=8))
def test_plain_words_are_text_or_bools(k, word):
    (key, value), = parse_assignments([f" {k} = {word} "], "--param").items()
    assert key == k
    if word in ("nan", "inf", "infinity"):
        assert isinstance(value, float)
    else:
        assert value == {"true": True, "false": False, "null": None}.get(word, word)   # null is JSON (docstring)


def test_typing():
    assert parse_value("20") == 20 and isinstance(parse_value("20"), int)
    assert parse_value("1e-9") == 1e-9
    assert parse_value("True") is True and parse_value("FALSE") is False
    assert parse_value("[[5, 2]]") == [[5, 2]]
    assert parse_value("greedy") == "greedy"
    assert math.isnan(parse_value("nan")) and parse_value("inf") == math.inf   # refused by the callers' finiteness check
    assert split_assignment("n-beliefs = 5", "--param") == ("n_beliefs", "5")


@pytest.mark.parametrize("items, kw, needle", [
    (["episodes"], {}, "--x: expected KEY=VALUE, found 'episodes'"),
    (["=3"], {}, "expected KEY=VALUE"),
    (["a=1", "a=2"], {}, "--x: key 'a' given twice"),
    (["n-beliefs=1", "n_beliefs=2"], {}, "--x: key 'n_beliefs' given twice"),
    (["cels=5"], {"known": ["cells", "k"]}, "--x: unknown key 'cels' (did you mean 'cells'?); known: cells, k"),
    (["episodes=0"], {"positive": {"episodes"}}, "--x episodes: must be >= 1, found 0"),
])
def test_refusals_one_line(items, kw, needle):
    with pytest.raises(UsageError) as exc:
        parse_assignments(items, "--x", **kw)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_positive_accepts_one_and_non_numbers():
    assert parse_assignments(["episodes=1", "grid=[[5,2]]"], "--param", positive={"episodes", "grid"}) == \
        {"episodes": 1, "grid": [[5, 2]]}


def test_commands_share_the_parser(monkeypatch):
    """The four call sites refuse alike (negative control: a missing '=' everywhere)."""
    import apverify.commands.check as check
    import apverify.commands.experiment as experiment
    import apverify.commands.simulate as simulate
    from apverify.problems import parse_spec

    for fn, flag in ((check.parse_options, "--option"), (experiment._overrides, "--param"),
                     (simulate._solver_options, "--solver-option")):
        with pytest.raises(UsageError, match=f"{flag}: expected KEY=VALUE"):
            fn(["oops"])
        with pytest.raises(UsageError, match="given twice"):
            fn(["a=1", "a=2"])
        assert fn(["maximizer=greedy", "n-beliefs=3"]) == {"maximizer": "greedy", "n_beliefs": 3}
    with pytest.raises(UsageError, match="ring: expected KEY=VALUE"):
        parse_spec("ring:cells")
    with pytest.raises(UsageError, match="ring: key 'cells' given twice"):
        parse_spec("ring:cells=4,cells=5")
    assert parse_spec("ring:cells=4,k=2") == ("ring", {"cells": 4, "k": 2})
