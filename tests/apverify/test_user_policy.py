"""The one loader of users' policies (``apverify.user_policy``): ``value --policy`` and
``check -o policy=`` refuse every bad policy alike, exit 2, one line naming the policy."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from apverify.cli import main
from apverify.errors import PolicyError
from apverify.problems import ring_tracking as ring
from apverify.user_policy import check_action, load_user_policy

RING = "ring:cells=3,k=1"

POLICIES = '''
import sys
def p99(b): return (99,)
def pnone(b): return None
def pfoo(b): return 'foo'
def pover(b): return (0, 1)
def punsorted(b): return (1, 0)
def phalf(b): return (0.5,)
def pbool(b): return (True,)
def praise(b): raise RuntimeError("boom")
def pexit(b): sys.exit(0)
def pkw(*, belief): return (0,)
def p4(a, b, c, d): return (0,)
def good(b): return (0,)
def good_t(b, t): return (0,) if t % 2 else (1,)
def good_set(b): return {0}
def good_array(b):
    import numpy as np
    return np.array([0])
policy = 42
class K: pass
'''

#: (label, spec, words of the message); every one refused by value and check alike
BAD = [
    ("returns (99,)", "upols:p99", ["(99,)", "outside [0, 3)"]),
    ("returns None", "upols:pnone", ["returned None"]),
    ("returns 'foo'", "upols:pfoo", ["'foo'"]),
    ("over budget", "upols:pover", ["(0, 1)", "not a feasible action", "at most 1"]),
    ("unsorted", "upols:punsorted", ["(1, 0)", "strictly increasing"]),
    ("(0.5,) not truncated to (0,)", "upols:phalf", ["0.5", "integers"]),
    ("(True,) is not an index", "upols:pbool", ["True", "integers"]),
    ("raises", "upols:praise", ["raised RuntimeError", "boom"]),
    ("sys.exit(0)", "upols:pexit", ["sys.exit(0)"]),
    ("keyword-only", "upols:pkw", ["keyword-only", "belief"]),
    ("four arguments", "upols:p4", ["(a, b, c, d)"]),
    ("policy = 42", "upols:policy", ["int 42"]),
    ("a class", "upols:K", ["a class"]),
    ("os:getcwd", "os:getcwd", ["takes ()"]),
    ("SyntaxError", "usyntax:f", ["SyntaxError", "usyntax.py, line 1"]),
    ("raises on import", "uraising:f", ["RuntimeError", "broken"]),
    ("exits on import", "uexiting:f", ["sys.exit(3)"]),
    ("no such module", "nosuch_module_xyz:f", ["no module named 'nosuch_module_xyz'", "current directory",
                                               "path/to/file.py:attr"]),
    ("no such attribute", "upols:nothing", ["no attribute 'nothing'"]),
    ("no such file", "nosuch.json", ["no such file"]),
]

ALPHA = "apverify/alpha@1"
#: (label, file name, text, words); alpha-vector files, JSON and pomdp-solve's .alpha
BAD_ALPHA = [
    ("wrong width", "w.json", {"vectors": [[1, 2]], "actions": [[0]]}, ["2 entries, expected 3"]),
    ("ragged", "r.json", {"vectors": [[1, 2, 3], [1, 2]], "actions": [[0], [1]]}, ["vector 1 has 2 entries"]),
    ("action [7]", "a7.json", {"vectors": [[1, 2, 3]], "actions": [[7]]}, ["sensor index 7"]),
    ("action 'x'", "ax.json", {"vectors": [[1, 2, 3]], "actions": ["x"]}, ['actions[0] is "x"']),
    ("action {'a': 1}", "ad.json", {"vectors": [[1, 2, 3]], "actions": [{"a": 1}]}, ['{"a": 1}']),
    ("null entry", "n.json", {"vectors": [[1, None, 3]], "actions": [[0]]}, ["entry 1 of vector 0 is None"]),
    ("NaN entry", "nan.json", '{"format": "apverify/alpha@1", "vectors": [[1, NaN, 3]], "actions": [[0]]}',
     ["entry 1 of vector 0 is nan"]),
    ("horizon 1e400", "h.json", '{"format": "apverify/alpha@1", "vectors": [[1, 2, 3]], "actions": [[0]], '
     '"horizon": 1e400}', ["horizon is Infinity"]),
    ("horizon [1]", "hl.json", {"vectors": [[1, 2, 3]], "actions": [[0]], "horizon": [1]}, ["horizon is [1]"]),
    ("actions not a list", "al.json", {"vectors": [[1, 2, 3]], "actions": 0}, ["as many actions as vectors"]),
    (".alpha action -1", "m.alpha", "-1\n1 2 3\n", ["action index >= 0", "'-1'"]),
    (".alpha wrong widths", "w.alpha", "0\n1 2 3\n\n1\n1 2\n", ["vector 1 has 2 entries"]),
    (".alpha width of another model", "w2.alpha", "0\n1 2\n", ["2 entries, expected 3"]),
]


@pytest.fixture
def user_dir(tmp_path, monkeypatch):
    (tmp_path / "upols.py").write_text(POLICIES)
    (tmp_path / "usyntax.py").write_text("def f(:\n")
    (tmp_path / "uraising.py").write_text("raise RuntimeError('module is broken')\n")
    (tmp_path / "uexiting.py").write_text("import sys\nsys.exit(3)\n")
    for label, name, body, _ in BAD_ALPHA:
        text = body if isinstance(body, str) else json.dumps(dict(format=ALPHA, **body))
        (tmp_path / name).write_text(text)
    monkeypatch.chdir(tmp_path)           # as a user runs `apverify ... --policy upols:good` there
    for m in ("upols", "usyntax", "uraising", "uexiting"):
        sys.modules.pop(m, None)
    yield tmp_path
    for m in ("upols", "usyntax", "uraising", "uexiting"):
        sys.modules.pop(m, None)


def _one_error(capsys, argv) -> tuple[int, str]:
    code = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("apverify: error: "), captured.err
    assert "Traceback" not in captured.err
    return code, lines[0]


COMMANDS = {
    "value": lambda spec: ["value", RING, "--horizon", "2", "--policy", spec],
    "value-bounds": lambda spec: ["value", RING, "--horizon", "2", "--solver", "bounds", "--budget-seconds", "5",
                                  "--policy", spec],
    "check": lambda spec: ["check", "thm5-submodular", RING, "--horizon", "2", "-o", f"policy={spec}"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("label, spec, words", BAD, ids=[b[0] for b in BAD])
def test_a_bad_policy_is_refused_in_one_line_naming_it(user_dir, capsys, command, label, spec, words):
    code, line = _one_error(capsys, COMMANDS[command](spec))
    assert code == 2, line
    assert spec in line, line
    for w in words:
        assert w in line, (w, line)


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("label, name, body, words", BAD_ALPHA, ids=[b[0] for b in BAD_ALPHA])
def test_a_bad_alpha_file_is_refused_in_one_line_naming_it(user_dir, capsys, command, label, name, body, words):
    code, line = _one_error(capsys, COMMANDS[command](name))
    assert code == 2 and name in line, line
    for w in words:
        assert w in line, (w, line)


@pytest.mark.parametrize("spec", ["upols:good", "upols:good_t", "upols:good_set", "upols:good_array",
                                  "./upols.py:good"])
def test_good_policies_in_the_current_directory_are_evaluated_by_both_commands(user_dir, capsys, spec):
    """Negative control: a module in the current directory is found (as ``python -m`` finds it)
    and a valid policy is evaluated; both commands exit 0."""
    assert main(COMMANDS["value"](spec)) == 0
    out = capsys.readouterr().out
    assert out.startswith("value ")
    assert main(COMMANDS["check"](spec)) == 0
    capsys.readouterr()


def test_the_value_of_a_valid_policy_is_unchanged_by_the_checking(user_dir):
    """The checked policy decides as the user's function does: V^π equals the unchecked evaluation."""
    from apverify.policy import as_policy
    from solvers.tree import policy_values

    model = ring(cells=3, k=1)
    checked = load_user_policy("upols:good_t", model)
    import upols

    plain = as_policy(upols.good_t)
    assert policy_values(model, checked, [3]) == policy_values(model, plain, [3])


def test_a_valid_alpha_file_round_trips_through_both_commands(user_dir, capsys):
    (user_dir / "ok.json").write_text(json.dumps({"format": ALPHA, "vectors": [[1, 2, 3], [3, 2, 1]],
                                                  "actions": [[0], [2]], "horizon": 2}))
    assert main(COMMANDS["value"]("ok.json")) == 0
    assert main(COMMANDS["check"]("ok.json")) == 0
    capsys.readouterr()


def test_check_action_refuses_what_the_engine_used_to_coerce():
    model = ring(cells=3, k=2)
    assert check_action(model, (0, 2)) == (0, 2) and check_action(model, [1]) == (1,)
    assert check_action(model, np.array([0, 1])) == (0, 1) and check_action(model, ()) == ()
    for bad in [(0.5,), (1, 0), (0, 0), (0, 1, 2), (3,), (-1,), None, "0", 0, (np.float64(1.0),)]:
        with pytest.raises(ValueError):
            check_action(model, bad)


def test_check_o_policy_must_be_a_string(capsys):
    code, line = _one_error(capsys, ["check", "thm5-submodular", RING, "-o", "policy=42"])
    assert code == 2 and "-o policy" in line


def test_policy_error_is_not_swallowed_as_a_model_value_error():
    """A check that turns a model's ValueError into an undecided hypothesis must not turn the
    user's failing policy into a verdict: PolicyError is not a ValueError."""
    assert not issubclass(PolicyError, ValueError)
