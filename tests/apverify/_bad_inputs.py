"""A corpus of bad inputs for ``apverify`` (files, generator specs, options).

:func:`build_corpus` writes the files into a directory and returns :class:`Case` objects: an
input (a file or a spec) with the commands it is run through, or a whole command line. Every
case must end with exit 2 and a one-line message (``tests/apverify/test_bad_input_corpus.py``).
Inputs that are bad as models run through ``info``, ``value``, ``check``, ``solve`` and
``suite``; inputs that are valid models but too large for a command's work (``ring:cells=20,k=10``
can be described, not solved) run through the commands that do that work.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass, field
from pathlib import Path

ALL = ("info", "value", "check", "solve", "suite")
WORK = ("value", "check", "solve", "suite")

GOOD_POMDP = """discount: 0.95
values: reward
states: left right
actions: listen open
observations: hear-left hear-right
start: uniform
T: listen
identity
T: open
uniform
O: listen
0.85 0.15
0.15 0.85
O: open
uniform
R: listen : * : * : * -1
R: open : left : * : * -100
R: open : right : * : * 10
"""

#: Two T rows of 16 numbers at pomdp-solve's 1e-5 boundary: summed left to right (as its checkProbs
#: does) the first is 1.00001, accepted, the second 1.0000100000000003, refused; numpy's pairwise sums
#: say the opposite (benchmarks/reader_differential.py runs both through pomdp-solve).
EDGE_ROWS = {
    "accepted": [0.08695075725551957, 0.029332687297341942, 0.022395969406753997, 0.06652991342457858,
                 0.08377537849870224, 0.10028123401902543, 0.015663870487832594, 0.050179843254088,
                 0.09310565804748845, 0.04398864203921364, 0.061344589639847596, 0.0025485416548348162,
                 0.07008138405867849, 0.09564192874028027, 0.08604085347246374, 0.09214874870335084],
    "refused": [0.0071023676197353326, 0.05006609372454413, 0.15674363234851524, 0.13263581871942812,
                0.002169180252405641, 0.050146620404887834, 0.0016576583647666036, 0.13988869677986046,
                0.01865836307524228, 0.009713173620128922, 0.165993798827869, 0.07537721826120154,
                0.05382641817998155, 0.008286033960544831, 0.06586363002731496, 0.06188129583357362],
}


#: A valid POMDPX file (the tiger problem; tests/apverify/test_pomdpx.py reads it).
GOOD_POMDPX = """<?xml version="1.0"?>
<pomdpx version="1.0">
<Discount>0.95</Discount>
<Variable>
<StateVar vnamePrev="s0" vnameCurr="s1"><ValueEnum>left right</ValueEnum></StateVar>
<ObsVar vname="z"><ValueEnum>hl hr</ValueEnum></ObsVar>
<ActionVar vname="a"><ValueEnum>listen open</ValueEnum></ActionVar>
<RewardVar vname="rw"/>
</Variable>
<InitialStateBelief><CondProb><Var>s0</Var><Parent>null</Parent>
<Parameter><Entry><Instance>-</Instance><ProbTable>0.5 0.5</ProbTable></Entry></Parameter></CondProb></InitialStateBelief>
<StateTransitionFunction><CondProb><Var>s1</Var><Parent>a s0</Parent><Parameter>
<Entry><Instance>listen - -</Instance><ProbTable>identity</ProbTable></Entry>
<Entry><Instance>open * -</Instance><ProbTable>0.5 0.5</ProbTable></Entry>
</Parameter></CondProb></StateTransitionFunction>
<ObsFunction><CondProb><Var>z</Var><Parent>a s1</Parent><Parameter>
<Entry><Instance>listen - -</Instance><ProbTable>0.85 0.15 0.15 0.85</ProbTable></Entry>
<Entry><Instance>open * -</Instance><ProbTable>0.5 0.5</ProbTable></Entry>
</Parameter></CondProb></ObsFunction>
<RewardFunction><Func><Var>rw</Var><Parent>a s0</Parent><Parameter>
<Entry><Instance>listen *</Instance><ValueTable>-1</ValueTable></Entry>
<Entry><Instance>open -</Instance><ValueTable>-100 10</ValueTable></Entry>
</Parameter></Func></RewardFunction>
</pomdpx>
"""


def _pomdpx_mutants() -> dict[str, str]:
    """Bad POMDPX files: XML, DTD and entities, variables, tables, limits."""
    g = GOOD_POMDPX
    laughs = ('<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;'
              '&lol;&lol;&lol;&lol;&lol;"><!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;'
              '&lol2;">]>\n<pomdpx>&lol3;</pomdpx>\n')
    return {
        "empty": "",
        "not xml": "discount: 0.9\n",
        "malformed": g.replace("</Variable>", "</Variabl>"),
        "billion laughs": laughs,
        "external entity": '<?xml version="1.0"?>\n<!DOCTYPE p [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n<pomdpx>&x;</pomdpx>',
        "wrong root": '<?xml version="1.0"?>\n<pomdp/>\n',
        "no discount": g.replace("<Discount>0.95</Discount>", ""),
        "discount 0": g.replace("<Discount>0.95", "<Discount>0"),
        "unknown variable": g.replace("<Parent>a s1</Parent>", "<Parent>a s7</Parent>"),
        "unknown value": g.replace("open -</Instance>", "opn -</Instance>"),
        "row sum": g.replace("0.85 0.15 0.15 0.85", "0.85 0.15 0.15 0.8"),
        "negative probability": g.replace("0.85 0.15 0.15 0.85", "1.85 -0.85 0.15 0.85"),
        "not a number": g.replace("-100 10", "-100 ten"),
        "infinite reward": g.replace("-100 10", "-100 1e999"),
        "decision diagram": g.replace("<Parent>a s0</Parent><Parameter>", '<Parent>a s0</Parent><Parameter type="DD">'),
        "huge NumValues": g.replace("<ValueEnum>left right</ValueEnum>", "<NumValues>100000000000</NumValues>"),
        "many variables": g.replace('<StateVar vnamePrev="s0"', "".join(
            f'<StateVar vnamePrev="x{i}_0" vnameCurr="x{i}_1"><NumValues>10</NumValues></StateVar>' for i in range(12))
            + '<StateVar vnamePrev="s0"'),
        "deep nesting": '<?xml version="1.0"?>\n' + "<a>" * 200 + "</a>" * 200,
        "latin-1 garbage": g.replace("left right", "left r\udce9ght"),
    }


def edge_row_file(row) -> str:
    """A 16-state file whose T row 0 of action 0 is ``row`` (line 7), every other row the identity."""
    return ("discount: 0.9\nvalues: reward\nstates: 16\nactions: 1\nobservations: 2\nT: 0 identity\nT: 0 : 0 "
            + " ".join(map(repr, row)) + "\nO: 0 uniform\nR: 0 : 0 : * : * 1\n")


def _good_with(line: int, new: str | None) -> str:
    """GOOD_POMDP with line ``line`` (1-based) replaced by ``new`` (None deletes it)."""
    lines = GOOD_POMDP.splitlines()
    lines[line - 1:line] = [] if new is None else [new]
    return "\n".join(lines) + "\n"


#: ``.pomdp`` inputs that pomdp-solve's parser refuses too (benchmarks/reader_differential.py) or that
#: apverify refuses by a documented choice: (label, text, error class, line or None, tokens the
#: message must name). GOOD_POMDP's lines: 1 discount, 2 values, 3 states, 4 actions, 5 observations,
#: 6 start, 7-8 T: listen identity, 9-10 T: open uniform, 11-13 O: listen matrix, 14-15 O: open
#: uniform, 16-18 R.
READER_CASES = [
    ("number with a leading point", _good_with(12, ".85 0.15"), "FormatError", 12, ["'.'", "0.85"]),
    ("form feed", _good_with(12, "0.85\f0.15"), "FormatError", 12, ["'\\x0c'"]),
    ("vertical tab", _good_with(12, "0.85\v0.15"), "FormatError", 12, ["'\\x0b'"]),
    ("non-ASCII name", _good_with(3, "states: left r\u00e9ght"), "FormatError", 3, ["'\u00e9'"]),
    ("start with a name then a number", _good_with(6, "start: left 1.0"), "FormatError", 6, ["'1.0'", "start include:"]),
    ("start reset", _good_with(6, "start: reset"), "FormatError", 6, ["'reset'"]),
    ("start identity", _good_with(6, "start: identity"), "FormatError", 6, ["'identity'"]),
    ("start exclude everything", _good_with(6, "start exclude: *"), "FormatError", 6, ["excludes every state"]),
    ("start after an entry", _good_with(6, None).replace("O: open\n", "start: uniform\nO: open\n"),
     "FormatError", 13, ["'start:'"]),
    ("O identity", _good_with(11, "O: listen identity").replace("0.85 0.15\n0.15 0.85\n", ""),
     "FormatError", 11, ["'identity'", "'O: listen'"]),
    ("O row reset", _good_with(14, "O: open : left reset").replace("O: open : left reset\nuniform\n",
                                                                  "O: open : left reset\nO: open : right uniform\n"),
     "FormatError", 14, ["'reset'", "'O: open : left'"]),
    ("T matrix reset", _good_with(10, "reset"), "FormatError", 10, ["'reset'", "'T: open'"]),
    ("T row identity", _good_with(7, "T: listen : left").replace("T: listen : left\nidentity", "T: listen : left identity"),
     "FormatError", 7, ["'identity'"]),
    ("R uniform", _good_with(16, "R: listen : * uniform"), "FormatError", 16, ["'uniform'"]),
    ("R matrix of MDP syntax", _good_with(16, "R: listen 1 2 3 4"), "FormatError", 16, ["MDP syntax"]),
    ("discount twice, different", _good_with(2, "values: reward\ndiscount: 0.5"), "FormatError", 3,
     ["'discount:'", "0.95", "0.5"]),
    ("states twice as names", _good_with(4, "states: left right\nactions: listen open"), "FormatError", 4,
     ["'states:'", "line 3"]),
    ("no observations (an MDP)", _good_with(5, None), "FormatError", 5, ["observations:", "MDP"]),
    ("discount 0", _good_with(1, "discount: 0"), "FormatError", 1, ["'0'", "(0, 1]"]),
    ("discount negative", _good_with(1, "discount: -0.5"), "FormatError", 1, ["'-0.5'"]),
    ("reward 1e400", _good_with(17, "R: open : left : * : * 1e400"), "FormatError", 17,
     ["'left'", "'open'", "inf", "not a finite number"]),
    ("CR-only lines with a comment", ("# c\n" + GOOD_POMDP).replace("\n", "\r"), "FormatError", 1,
     ["missing discount:", "CR only"]),
    ("empty", "", "FormatError", 1, ["empty"]),
    ("probability off by 1e-3", _good_with(12, "0.85 0.151"), "FormatError", 11, ["O[0, 0, :]", "'listen'", "'left'"]),
    ("negative probability", _good_with(12, "0.85 -0.15"), "FormatError", 12, ["'-0.15'", "no sign"]),
    ("probability above 1", _good_with(12, "1.15 0.15"), "FormatError", 12, ["'1.15'", "[0, 1]"]),
    ("nan text", _good_with(12, "nan 0.15"), "FormatError", 12, ["'nan'"]),
    ("inf text", _good_with(18, "R: open : right : * : * inf"), "FormatError", 18, ["'inf'"]),
    ("action index out of range", _good_with(9, "T: 2"), "FormatError", 9, ["action index 2", "2 actions"]),
    ("observation index out of range", GOOD_POMDP + "O: listen : left : 2 0.5\n", "FormatError", 19,
     ["observation index 2"]),
    ("unknown name", _good_with(9, "T: close"), "FormatError", 9, ["'close'", "listen, open"]),
    ("too few numbers", _good_with(13, "0.15"), "FormatError", 11, ["expects 4 probabilities", "found 3"]),
    ("too many numbers", _good_with(13, "0.15 0.85 0.5"), "FormatError", 11, ["found 5", "lines 11-13"]),
    ("truncated entry", GOOD_POMDP + "R: listen : left :", "FormatError", 19, ["the end of the file"]),
    ("binary garbage", GOOD_POMDP[:40] + "\x00\x01\xff" + GOOD_POMDP[40:], "FormatError", 3, ["'\\x00'"]),
    ("keyword as a name", _good_with(3, "states: left uniform"), "FormatError", 3, ["'uniform'"]),
    ("count as a float", _good_with(3, "states: 2.0"), "FormatError", 3, ["'2.0'"]),
    ("huge count", _good_with(3, "states: 99999999999999999999"), "ResourceLimitExceeded", None,
     ["states: 99999999999999999999"]),
    ("row sum at the 1e-5 boundary, refused left to right", edge_row_file(EDGE_ROWS["refused"]), "FormatError", 7,
     ["T[0, 0, :]", "1.0000100000000003"]),
]

GOOD_AP = {
    "format": "apverify/model@1", "kind": "active-perception", "name": "ring3", "discount": 0.99,
    "initial_belief": [0.5, 0.25, 0.25], "states": ["c0", "c1", "c2"],
    "belief_reward": {"kind": "neg-entropy", "offset": 0.0},
    "transition": [[0.7, 0.15, 0.15], [0.15, 0.7, 0.15], [0.15, 0.15, 0.7]],
    "sensors": [{"name": f"cam{i}", "O": [[0.7, 0.3] if s == i else [0.0, 1.0] for s in range(3)]}
                for i in range(3)],
    "joint_observation": None, "budget": 1, "budget_mode": "at_most",
}

GOOD_FLAT = {
    "format": "apverify/model@1", "kind": "pomdp", "name": "tiny", "discount": 0.95,
    "initial_belief": [0.5, 0.5], "states": ["l", "r"], "belief_reward": None,
    "actions": ["listen", "open"], "observations": ["hl", "hr"],
    "T": [[[1, 0], [0, 1]], [[0.5, 0.5], [0.5, 0.5]]],
    "O": [[[0.85, 0.15], [0.15, 0.85]], [[0.5, 0.5], [0.5, 0.5]]],
    "R": [[-1, -100], [-1, 10]],
}


@dataclass
class Case:
    """A bad input (``source``, run through ``commands``) or one whole bad command line (``argv``)."""

    label: str
    source: str | None = None
    commands: tuple = ALL
    argv: list | None = field(default=None)

    def runs(self, out_dir: str) -> list[list[str]]:
        """The command lines of this case (a suite gets its own output directory)."""
        if self.argv is not None:
            return [list(self.argv)]
        lines = []
        for cmd in self.commands:
            if cmd == "info":
                lines.append(["info", self.source])
            elif cmd == "value":
                lines.append(["value", self.source, "--horizon", "2"])
            elif cmd == "check":
                lines.append(["check", "thm4-greedy-bound", self.source, "--horizon", "2"])
            elif cmd == "solve":
                lines.append(["solve", self.source, "--solver", "tree", "--horizon", "2"])
            elif cmd == "suite":
                lines.append(["suite", self.source, "--claims", "thm4-greedy-bound", "--horizon", "2",
                              "--workers", "1", "--no-plots", "--no-progress", "--out",
                              str(Path(out_dir) / "suite")])
        return lines


def _pomdp_mutants() -> dict[str, str]:
    g = GOOD_POMDP
    big = g.replace("states: left right", "states: 100000000")
    m = {
        "states 1e8": big,
        "actions 1e8": g.replace("actions: listen open", "actions: 100000000"),
        "observations 1e8": g.replace("observations: hear-left hear-right", "observations: 100000000"),
        "3000 cubed": "discount: 0.9\nvalues: reward\nstates: 3000\nactions: 3000\nobservations: 3000\n",
        "states 10^30": g.replace("states: left right", "states: 1000000000000000000000000000000"),
        "states 0": g.replace("states: left right", "states: 0"),
        "states -1": g.replace("states: left right", "states: -1"),
        "states 1e8 as float": g.replace("states: left right", "states: 1e8"),
        "states 2.5": g.replace("states: left right", "states: 2.5"),
        "discount 2": g.replace("discount: 0.95", "discount: 2"),
        "discount 0": g.replace("discount: 0.95", "discount: 0"),
        "discount nan": g.replace("discount: 0.95", "discount: nan"),
        "discount inf": g.replace("discount: 0.95", "discount: inf"),
        "discount 1/0": g.replace("discount: 0.95", "discount: 1/0"),
        "values maybe": g.replace("values: reward", "values: maybe"),
        "missing observations": g.replace("observations: hear-left hear-right\n", ""),
        "missing states": g.replace("states: left right\n", ""),
        "states twice": g.replace("actions:", "states: a b\nactions:"),
        "duplicate state name": g.replace("states: left right", "states: left left"),
        "row sums 1.5": g.replace("0.85 0.15\n0.15 0.85", "0.85 0.65\n0.15 0.85"),
        "negative probability": g.replace("0.85 0.15\n0.15 0.85", "1.15 -0.15\n0.15 0.85"),
        "nan probability": g.replace("0.85 0.15\n0.15 0.85", "nan nan\n0.15 0.85"),
        "inf probability": g.replace("0.85 0.15\n0.15 0.85", "inf 0\n0.15 0.85"),
        "probability 1e400": g.replace("0.85 0.15\n0.15 0.85", "1e400 0\n0.15 0.85"),
        "fraction 1/0": g.replace("0.85 0.15\n0.15 0.85", "1/0 0\n0.15 0.85"),
        "reward nan": g.replace("-100", "nan"),
        "reward inf": g.replace("-100", "inf"),
        "reward 1e309": g.replace("-100", "1e309"),
        "reward 1e308": g.replace("-100", "1e308").replace(" 10\n", " 1e308\n"),
        "reward -1e308": g.replace("-100", "-1e308"),
        "unknown action in T": g.replace("T: open\n", "T: close\n"),
        "action index 9": g.replace("T: open\n", "T: 9\n"),
        "state index 7": g.replace("R: open : left", "R: open : 7"),
        "T row too short": g.replace("T: listen\nidentity", "T: listen\n1 0\n0"),
        "extra number": g.replace("0.15 0.85\nO: open", "0.15 0.85 0.5\nO: open"),
        "unknown keyword": g + "Q: listen\n1 0\n",
        "start sums 1.1": g.replace("start: uniform", "start: 0.6 0.5"),
        "start nan": g.replace("start: uniform", "start: nan nan"),
        "start negative": g.replace("start: uniform", "start: 1.5 -0.5"),
        "start include unknown": g.replace("start: uniform", "start include: middle"),
        "start wrong length": g.replace("start: uniform", "start: 0.2 0.3 0.5"),
        "T missing rows": g.replace("T: open\nuniform\n", ""),
        "O missing rows": g.replace("O: open\nuniform\n", ""),
        "preamble after entries": g + "discount: 0.5\n",
        "empty file": "",
        "only comments": "# nothing here\n# at all\n",
        "binary garbage": "\x00\x01\x02\xff\xfe discount \x00",
        "colon soup": ":::: :: : :\n",
        "T colon missing": g.replace("T: listen\n", "T listen\n"),
        "O identity wrong size": g.replace("observations: hear-left hear-right", "observations: a b c")
                                 .replace("O: listen\n0.85 0.15\n0.15 0.85", "O: listen\nidentity"),
        "numbers as names": g.replace("states: left right", "states: 1 2 3"),
        "very long line": g.replace("0.85 0.15\n0.15 0.85", "0.85 " + "0.0 " * 50000 + "0.15\n0.15 0.85"),
        "truncated": g[: len(g) // 2],
        "R before preamble": "R: * : * : * : * 1\n" + g,
        "discount missing value": g.replace("discount: 0.95", "discount:"),
        "huge exponent discount": g.replace("discount: 0.95", "discount: 1e-400"),
        "unicode names": g.replace("states: left right", "states: l\u00e9ft r\u00efght")
                          .replace("R: open : left", "R: open : nowhere"),
        # issue 24: leaked warnings, misleading or slow refusals
        "R 1e400 times a zero probability": g.replace("R: listen : * : * : * -1", "R: listen : * : * : * 1e400"),
        "R -1e999 on one observation": g.replace("R: listen : * : * : * -1", "R: listen : left : left : hear-left -1e999"),
        "T row with a million extra numbers": g.replace("T: open\nuniform", "T: open\n0.5 0.5 " + "0.5 " * 1_000_000
                                                        + "\n0.5 0.5"),
        "O row with 5000 extra numbers": g.replace("0.85 0.15\n0.15 0.85", "0.85 0.15 " + "0 " * 5000 + "\n0.15 0.85"),
    }
    return m


def _json_mutants() -> dict[str, object]:
    ap, flat = GOOD_AP, GOOD_FLAT

    def with_(base, **kw):
        d = copy.deepcopy(base)
        for k, v in kw.items():
            if v is _DROP:
                d.pop(k, None)
            else:
                d[k] = v
        return d

    def sensor(**kw):
        d = copy.deepcopy(ap)
        d["sensors"][0].update(kw)
        return d

    deep = "[" * 100_000 + "]" * 100_000
    m: dict[str, object] = {
        "intial_belief": with_(ap, intial_belief=[1, 0, 0]),
        "budget_mod": with_(ap, budget_mod="exactly"),
        "unknown key foo": with_(ap, foo=1),
        "sensor key nmae": sensor(nmae="x"),
        "transition 1/0": with_(ap, transition=[["1/0", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]]),
        "discount 1/0": with_(ap, discount="1/0"),
        "discount 0": with_(ap, discount=0),
        "discount 1.5": with_(ap, discount=1.5),
        "discount string": with_(ap, discount="high"),
        "format missing": with_(ap, format=_DROP),
        "format other": with_(ap, format="apverify/model@9"),
        "kind other": with_(ap, kind="mdp"),
        "kind missing": with_(ap, kind=_DROP),
        "budget -1": with_(ap, budget=-1),
        "budget 1.5": with_(ap, budget=1.5),
        "budget 99": with_(ap, budget=99),
        "budget_mode sometimes": with_(ap, budget_mode="sometimes"),
        "transition not square": with_(ap, transition=[[1, 0], [0, 1], [0.5, 0.5]]),
        "transition row 1.2": with_(ap, transition=[[0.7, 0.35, 0.15], [0.15, 0.7, 0.15], [0.15, 0.15, 0.7]]),
        "transition negative": with_(ap, transition=[[1.2, -0.2, 0], [0.15, 0.7, 0.15], [0.15, 0.15, 0.7]]),
        "transition ragged": with_(ap, transition=[[1, 0, 0], [0, 1], [0, 0, 1]]),
        "transition empty": with_(ap, transition=[]),
        "transition scalar": with_(ap, transition=1),
        "transition 4d": with_(ap, transition=[[[[1]]]]),
        "sensor rows 2": sensor(O=[[1, 0], [0, 1]]),
        "sensor no readings": sensor(O=[[], [], []]),
        "sensors empty": with_(ap, sensors=[]),
        "sensors not a list": with_(ap, sensors={"O": 1}),
        "initial_belief short": with_(ap, initial_belief=[1, 0]),
        "initial_belief sum 2": with_(ap, initial_belief=[1, 1, 0]),
        "states wrong count": with_(ap, states=["a", "b"]),
        "states duplicate": with_(ap, states=["a", "a", "b"]),
        "belief_reward unknown kind": with_(ap, belief_reward={"kind": "happiness"}),
        "belief_reward no kind": with_(ap, belief_reward={"offset": 1}),
        "default_movement 5": with_(ap, default_movement=5),
        "movements without axis": with_(ap, movements=["stay", "go"]),
        "joint wrong shape": with_(ap, joint_observation=[[1]]),
        "name number": with_(ap, name=5),
        "flat T missing": with_(flat, T=_DROP),
        "flat O wrong shape": with_(flat, O=[[[1, 0]]]),
        "flat R wrong shape": with_(flat, R=[[1, 2, 3]]),
        "flat actions wrong count": with_(flat, actions=["a"]),
        # issue 24: accepted before although the schema promises to refuse, or code that ran
        "belief_reward unknown key scale": with_(ap, belief_reward={"kind": "expr", "expr": "sum(b*log(b))",
                                                                   "scale": 2}),
        "belief_reward offset string": with_(ap, belief_reward={"kind": "neg-entropy", "offset": "2"}),
        "belief_reward code": with_(ap, belief_reward={"kind": "expr", "n_states": 3,
                                                       "expr": "__import__('os').system('true')"}),
        "belief_reward dunder": with_(ap, belief_reward={"kind": "expr", "expr": "b1.__class__", "n_states": 3}),
        "belief_reward tower": with_(ap, belief_reward={"kind": "expr", "expr": "9**9**9**9*b1", "n_states": 3}),
        "belief_reward exp tower": with_(ap, belief_reward={"kind": "expr", "expr": "exp(exp(exp(99)))*b1"}),
        "belief_reward n_states 1e9": with_(ap, belief_reward={"kind": "expr", "expr": "max(b)",
                                                               "n_states": 10 ** 9}),
        "belief_reward index 1e8": with_(ap, belief_reward={"kind": "expr", "expr": "b100000000"}),
        "sensors on a pomdp": with_(flat, sensors=copy.deepcopy(ap["sensors"])),
        "T on an active-perception model": with_(ap, T=copy.deepcopy(flat["T"])),
        "transition 2x2 for 3 named states": with_(ap, transition=[[1, 0], [0, 1]]),
        "top level array": [1, 2, 3],
        "top level string": "apverify",
        "top level null": None,
    }
    texts = {
        "nested 100000 deep": deep,
        "nested 2000 deep in transition": json.dumps(ap).replace('"transition": [', '"transition": ' + "[" * 2000, 1)
        .replace("]], \"sensors\"", "]]" + "]" * 1999 + ", \"sensors\"", 1),
        "NaN in transition": json.dumps(ap).replace("0.7, 0.15, 0.15", "NaN, 0.15, 0.15", 1),
        "Infinity discount": json.dumps(ap).replace('"discount": 0.99', '"discount": Infinity'),
        "1e400 in sensors": json.dumps(ap).replace("0.7, 0.3", "1e400, 0.3", 1),
        "offset NaN": json.dumps(ap).replace('"offset": 0.0', '"offset": NaN'),
        "offset 1e308": json.dumps(ap).replace('"offset": 0.0', '"offset": 1e308'),
        "offset -Infinity": json.dumps(ap).replace('"offset": 0.0', '"offset": -Infinity'),
        "R 1e308": json.dumps(flat).replace("-100", "1e308"),
        "R NaN": json.dumps(flat).replace("-100", "NaN"),
        "invalid json": '{"format": "apverify/model@1", ',
        "empty json": "",
        "trailing garbage": json.dumps(ap) + " xyz",
        "not utf8": "\xff\xfe{\x00",
        "duplicate keys": json.dumps(ap)[:-1] + ', "budget": 2, "budget": "x"}',
        "duplicate discount, both valid": json.dumps(ap)[:-1] + ', "discount": 0.5}',
        "duplicate key in belief_reward": json.dumps(ap).replace('"kind": "neg-entropy"',
                                                                 '"kind": "neg-entropy", "kind": "expr"'),
        "latin-1 name": json.dumps(ap).replace('"ring3"', '"caf\udce9"'),   # byte 0xe9 (surrogateescape)
        "discount 5000 digits": json.dumps(ap).replace('"discount": 0.99', '"discount": ' + "9" * 5000),
        "discount fraction 5000 digits": json.dumps(ap).replace('"discount": 0.99', '"discount": "' + "9" * 5000 + '"'),
        "fraction of 1e20 in transition": json.dumps(ap).replace("0.7, 0.15, 0.15", '"100000000000000000000/1", 0, 0', 1),
    }
    m.update({k: ("text", v) for k, v in texts.items()})
    return m


_DROP = object()

SPECS = [
    "ring:cells=100000", "ring:cells=0", "ring:cells=-3", "ring:cells=5,cells=6", "ring:cels=5",
    "ring:k=9", "ring:cells=5,k=-1", "ring:p=2", "ring:p=nan", "ring:p=inf", "ring:stay=-0.1",
    "ring:discount=0", "ring:discount=nan", "ring:discount=2", "ring:offset=nan", "ring:offset=1e308",
    "ring:offset=inf", "ring:mode=sometimes", "ring:cells=abc", "ring:cells=5.5", "ring:cells",
    "ring:cells=5,,k=1", "ring:cells=1e9", "ring:cells=99999999999999999999", "ring:=5", "ring:p=",
    "ring:false_positive=1.5", "random:seed=-1", "random:states=0", "random:sensors=0",
    "random:readings=0", "random:concentration=0", "random:concentration=nan", "random:states=100000",
    "random:states=3,states=4", "random:seeds=1", "xor:states=0", "xor:noise=2", "xor:stay=nan",
    "parity:k=5", "parity:noise=-1", "parity:refresh=nan", "budget:cells=100000", "budget:uses=-1",
    "budget:cells=40,k=20", "robot:cells=1000", "robot:cells=5,k=99", "mall:cameras=0",
    "mall:rows=0", "mall:detect=nan", "important:important=99",
    "important:cells=5,important=0+0+x", "multi:people=50", "multi:people=0", "multi:people=-2",
    "multi:people=2,people=3", "rign:cells=5", "nosuch:x=1", "ring:cells=5:k=2", "ring:k=2;rm -rf",
]

#: Valid models whose work is too large: refused by the commands that do it (info describes them).
TOO_LARGE = [
    "ring:cells=20,k=10", "random:states=3,sensors=40,k=20", "random:states=10000,sensors=60,k=30",
    "ring:cells=30,k=15", "mall:cameras=60,k=30", "mall:cameras=200,k=100",
]


def build_corpus(root) -> list[Case]:
    """Write the files of the corpus under ``root``; return every case."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    cases: list[Case] = []
    for i, (label, text) in enumerate(_pomdp_mutants().items()):
        path = root / f"m{i:03d}.pomdp"
        path.write_bytes(text.encode("utf-8", errors="surrogateescape"))
        cases.append(Case(f"pomdp: {label}", str(path)))
    for i, (label, obj) in enumerate(_json_mutants().items()):
        path = root / f"j{i:03d}.json"
        if isinstance(obj, tuple) and obj and obj[0] == "text":
            path.write_bytes(obj[1].encode("utf-8", errors="surrogateescape"))
        else:
            path.write_text(json.dumps(obj))
        cases.append(Case(f"json: {label}", str(path)))
    for i, (label, text) in enumerate(_pomdpx_mutants().items()):
        path = root / f"x{i:03d}.pomdpx"
        path.write_bytes(text.encode("utf-8", errors="surrogateescape"))
        cases.append(Case(f"pomdpx: {label}", str(path)))
    cases += [Case(f"spec: {s}", s) for s in SPECS]
    cases += [Case(f"too large: {s}", s, WORK) for s in TOO_LARGE]
    (root / "a-directory.json").mkdir(exist_ok=True)
    cases += [Case("missing file", str(root / "nosuch.pomdp")), Case("missing json", str(root / "nosuch.json")),
              Case("directory", str(root / "a-directory.json")), Case("unknown suffix", str(_touch(root / "x.txt")))]
    out_file = _touch(root / "plain-file")
    good = "ring:cells=3,k=1"
    lines = {
        "value horizon -1": ["value", good, "--horizon", "-1"],
        "value horizon 100000": ["value", "ring:cells=5,k=2", "--horizon", "100000"],
        "value horizon 6 ring20": ["value", "ring:cells=20,k=10", "--horizon", "6"],
        "value horizon 30 ring5": ["value", "ring:cells=5,k=2", "--horizon", "30", "--max-nodes", "200000"],
        "value belief nan": ["value", good, "--horizon", "2", "--belief", "nan,0.5,0.5"],
        "value belief inf": ["value", good, "--horizon", "2", "--belief", "inf,0,0"],
        "value belief 1/0": ["value", good, "--horizon", "2", "--belief", "1/0,0,0"],
        "value belief count": ["value", good, "--horizon", "2", "--belief", "1,0"],
        "value belief negative": ["value", good, "--horizon", "2", "--belief", "2,-1,0"],
        "value belief words": ["value", good, "--horizon", "2", "--belief", "a,b,c"],
        "value multi 50": ["value", "multi:people=50", "--horizon", "2"],
        "check multi 50": ["check", "thm4-greedy-bound", "multi:people=50"],
        # the exhaustive tree's limit, refused before the work (-o method=auto runs it on the bounds)
        "check thm4 ring10 h6": ["check", "thm4-greedy-bound", "ring:cells=10,k=5", "--horizon", "6", "-o",
                                 "method=tree", "--max-nodes", "500000"],
        "check offset NaN": ["check", "thm6-nonnegative", good, "-o", "offset=NaN"],
        "check offset 1e308": ["check", "thm6-nonnegative", good, "-o", "offset=1e308"],
        "check offset Infinity": ["check", "thm6-nonnegative", good, "-o", "offset=Infinity"],
        "check unknown claim": ["check", "thm99", good],
        "check horizon 0": ["check", "thm4-greedy-bound", good, "--horizon", "0"],
        "check bad option": ["check", "thm4-greedy-bound", good, "-o", "noequals"],
        "solve beliefs 0": ["solve", good, "--solver", "pbvi", "--horizon", "2", "--beliefs", "0", "--tangents", "per-state:2"],
        "solve beliefs -5": ["solve", good, "--solver", "pbvi", "--horizon", "2", "--beliefs", "-5", "--tangents", "per-state:2"],
        "solve beliefs nofile": ["solve", good, "--solver", "pbvi", "--horizon", "2", "--beliefs", "nosuch.npy"],
        "solve unknown solver": ["solve", good, "--solver", "magic", "--horizon", "2"],
        "solve pbvi ring30": ["solve", "ring:cells=30,k=15", "--solver", "pbvi", "--beliefs", "100", "--horizon", "5",
                              "--tangents", "per-state:2"],
        "solve pbvi greedy ring30": ["solve", "ring:cells=30,k=15", "--solver", "pbvi", "--maximizer", "greedy",
                                     "--beliefs", "100", "--horizon", "5", "--tangents", "per-state:2"],
        "solve max-memory abc": ["solve", good, "--solver", "tree", "--horizon", "2", "--max-memory", "abc"],
        "solve max-memory tiny": ["solve", good, "--solver", "tree", "--horizon", "2", "--max-memory", "10"],
        "solve max-nodes 0": ["solve", good, "--solver", "tree", "--horizon", "2", "--max-nodes", "0"],
        "solve max-work nan": ["solve", good, "--solver", "tree", "--horizon", "2", "--max-work", "nan"],
        "qtable horizon 0": ["qtable", good, "--horizon", "0"],
        "qtable ring 30": ["qtable", "ring:cells=30,k=2", "--horizon", "1"],
        "simulate episodes 1e8": ["simulate", "ring:cells=5,k=1", "--policy", "coverage", "--episodes", "100000000"],
        "simulate episodes 0": ["simulate", good, "--policy", "coverage", "--episodes", "0"],
        "simulate steps -1": ["simulate", good, "--policy", "coverage", "--steps", "-1"],
        "simulate unknown policy": ["simulate", good, "--policy", "psychic"],
        "simulate solver option nan": ["simulate", good, "--policy", "pbvi", "--solver-option", "discount=nan"],
        "suite out /dev/null": ["suite", good, "--claims", "thm4-greedy-bound", "--out", "/dev/null", "--no-progress"],
        "suite out file": ["suite", good, "--claims", "thm4-greedy-bound", "--out", str(out_file), "--no-progress"],
        "suite workers 0": ["suite", good, "--workers", "0", "--out", str(root / "s0")],
        "suite horizon 0": ["suite", good, "--horizon", "0", "--out", str(root / "s1")],
        "suite unknown claim": ["suite", good, "--claims", "thm99", "--out", str(root / "s2"), "--no-progress"],
        "suite multi 50": ["suite", "multi:people=50", "--claims", "thm4-greedy-bound", "--out", str(root / "s3")],
        "experiment nosuch": ["experiment", "nosuch"],
        "experiment out /dev/null": ["experiment", "decomposed-vs-naive", "--quick", "--out", "/dev/null"],
        "experiment episodes 0": ["experiment", "decomposed-vs-naive", "--quick", "--param", "episodes=0",
                                  "--out", str(root / "e0")],
        "experiment unknown param": ["experiment", "decomposed-vs-naive", "--quick", "--param", "nosuch=1",
                                     "--out", str(root / "e1")],
        "experiment no name": ["experiment", "--out", str(root / "e2")],
        "convert out exists": ["convert", good, str(out_file)],
        "convert bad suffix": ["convert", good, str(root / "out.txt")],
        "reduce unknown target": ["reduce", good, "--to", "nowhere", str(root / "r.json")],
        "tangents states 1": ["tangents", "--states", "1"],
        "unknown command": ["frobnicate"],
        "no command": [],
        "horizon not int": ["value", good, "--horizon", "two"],
        # found by sweeping every subcommand (tests/apverify/test_cli_bad_options.py)
        "check seed -5": ["check", "thm4-greedy-bound", good, "--horizon", "1", "--seed", "-5"],
        "solve out a directory": ["solve", good, "--solver", "tree", "--horizon", "1", "--out", str(root)],
        "solve out under a file": ["solve", good, "--solver", "tree", "--horizon", "1", "--out", str(out_file / "x.json")],
        "check save-witness a directory": ["check", "thm4-greedy-bound", good, "--horizon", "1", "--save-witness",
                                           str(root)],
        "search budget nan": ["search", "thm4-greedy-bound", "--budget-seconds", "nan"],
        "suite claims empty": ["suite", good, "--claims", ",", "--out", str(root / "s4"), "--no-progress"],
        "tangents samples 0": ["tangents", "--states", "3", "--samples", "0"],
        "tangents depth -1": ["tangents", "--model", good, "--strategy", "reachable", "--depth", "-1"],
        "tangents rho 1/0": ["tangents", "--states", "3", "--rho", "1/0"],
        "tangents grid 1e8": ["tangents", "--states", "3", "--strategy", "grid", "--count", "100000000"],
        "tangents plot a directory": ["tangents", "--states", "2", "--plot", str(root)],
        "tangents no states": ["tangents"],
        "value tangents foo": ["value", good, "--horizon", "1", "--tangents", "foo"],
        # issue 24: expressions are data (apverify/expr.py), messages name the true cause, outputs first
        "tangents rho code": ["tangents", "--states", "2", "--rho=__import__('os').system('true')"],
        "tangents rho attribute": ["tangents", "--states", "2", "--rho=b1.__class__.__mro__"],
        "tangents rho subscript": ["tangents", "--states", "2", "--rho=b1.args[0]"],
        "tangents rho lambda": ["tangents", "--states", "2", "--rho=(lambda: b1)()"],
        "tangents rho unknown function": ["tangents", "--states", "2", "--rho=Symbol('x')"],
        "tangents rho keyword": ["tangents", "--states", "2", "--rho=exp(b1, evaluate=False)"],
        "tangents rho tower": ["tangents", "--states", "2", "--rho=9**9**9**9"],
        "tangents rho exponent": ["tangents", "--states", "2", "--rho=b1**(10**9)"],
        "tangents rho 4 KB": ["tangents", "--states", "2", "--rho=" + "b1*" * 1400 + "b2"],
        "tangents rho slow max": ["tangents", "--states", "3", "--rho=" + "+".join(
            f"Max(log(b1+{i}), log(b2+{i}), log(b3+{i}), log(b1*b2+{i}))" for i in range(100))],
        "value belief out of range": ["value", good, "--horizon", "2", "--belief", "1.5,-0.25,-0.25"],
        "value policy invalid json": ["value", good, "--horizon", "1", "--policy", str(_write(root / "p.json", '{"bad'))],
        "solve pbvi without tangents": ["solve", good, "--solver", "pbvi", "--horizon", "2"],
        "solve beliefs empty file": ["solve", good, "--solver", "pbvi", "--horizon", "1", "--tangents", "per-state:2",
                                     "--beliefs", str(_write(root / "empty-beliefs.txt", ""))],
        "solve out exists": ["solve", good, "--solver", "tree", "--horizon", "1", "--out", str(out_file)],
        "solve out /proc": ["solve", good, "--solver", "tree", "--horizon", "1", "--out", "/proc/x.json"],
        "search out a file": ["search", "thm4-greedy-bound", "--budget-seconds", "30", "--out", str(out_file)],
        "info 4 KB spec token": ["info", "ring:cells=" + "9" * 4000],
    }
    lines.update(_policy_and_limit_lines(root, good))
    cases += [Case(f"argv: {k}", argv=v) for k, v in lines.items()]
    return cases


#: A module of bad policies (named by file, ``FILE.py:attr``: the corpus runs from the repository).
BAD_POLICIES = """
import sys
def p99(b): return (99,)
def pnone(b): return None
def pfoo(b): return 'foo'
def pover(b): return (0, 1)
def punsorted(b): return (2, 0)
def phalf(b): return (0.5,)
def pbool(b): return (True,)
def pnested(b): return ((0,),)
def praise(b): raise RuntimeError('boom')
def pzero(b): return 1 / 0
def pexit(b): sys.exit(0)
def pexit3(b): sys.exit(3)
def pkw(*, belief): return (0,)
def p4(a, b, c, d): return (0,)
def pnoargs(): return (0,)
def plen(b): return [(0,)] * 2
policy = 42
text = 'a string'
class K: pass
"""

#: Alpha-vector files that are data, not policies of a 3-state model: (name, text).
BAD_ALPHA = {
    "wrong-width.json": {"vectors": [[1, 2]], "actions": [[0]]},
    "ragged.json": {"vectors": [[1, 2, 3], [1, 2]], "actions": [[0], [1]]},
    "action-7.json": {"vectors": [[1, 2, 3]], "actions": [[7]]},
    "action-x.json": {"vectors": [[1, 2, 3]], "actions": ["x"]},
    "action-dict.json": {"vectors": [[1, 2, 3]], "actions": [{"a": 1}]},
    "action-index.json": {"vectors": [[1, 2, 3]], "actions": [0]},
    "action-unsorted.json": {"vectors": [[1, 2, 3]], "actions": [[2, 0]]},
    "null-entry.json": {"vectors": [[1, None, 3]], "actions": [[0]]},
    "string-entry.json": {"vectors": [[1, "2", 3]], "actions": [[0]]},
    "horizon-list.json": {"vectors": [[1, 2, 3]], "actions": [[0]], "horizon": [1]},
    "horizon-negative.json": {"vectors": [[1, 2, 3]], "actions": [[0]], "horizon": -1},
    "no-vectors.json": {"vectors": [], "actions": []},
    "fewer-actions.json": {"vectors": [[1, 2, 3], [3, 2, 1]], "actions": [[0]]},
    "nan-entry.json": '{"format": "apverify/alpha@1", "vectors": [[1, NaN, 3]], "actions": [[0]]}',
    "infinity-entry.json": '{"format": "apverify/alpha@1", "vectors": [[1, Infinity, 3]], "actions": [[0]]}',
    "horizon-1e400.json": '{"format": "apverify/alpha@1", "vectors": [[1, 2, 3]], "actions": [[0]], "horizon": 1e400}',
    "action-minus-1.alpha": "-1\n1 2 3\n",
    "wrong-widths.alpha": "0\n1 2 3\n\n1\n1 2\n",
    "width-2.alpha": "0\n1 2\n",
    "odd-lines.alpha": "0\n1 2 3\n1\n",
    "nan.alpha": "0\nnan 2 3\n",
    "action-float.alpha": "0.5\n1 2 3\n",
}


def _policy_and_limit_lines(root: Path, good: str) -> dict:
    """issue 24, left: users' policies in ``value --policy`` and ``check -o policy=`` (one loader),
    limits enforced where the work happens, ``--tangents`` on state rewards."""
    mod = _write(root / "bad_policies.py", BAD_POLICIES)
    _write(root / "syntax_error_policy.py", "def f(:\n")
    _write(root / "raising_import_policy.py", "raise RuntimeError('module is broken')\n")
    _write(root / "exiting_import_policy.py", "import sys\nsys.exit(0)\n")
    out: dict = {}
    specs = {f"{name}": f"{mod}:{name}" for name in
             ("p99", "pnone", "pfoo", "pover", "punsorted", "phalf", "pbool", "pnested", "praise", "pzero",
              "pexit", "pexit3", "pkw", "p4", "pnoargs", "plen", "policy", "text", "K", "nothing")}
    specs.update({"os:getcwd": "os:getcwd", "os.path:join": "os.path:join", "no such module": "no_such_module_xyz:f",
                  "syntax error": f"{root / 'syntax_error_policy.py'}:f",
                  "raising import": f"{root / 'raising_import_policy.py'}:f",
                  "exiting import": f"{root / 'exiting_import_policy.py'}:f",
                  "missing .py file": f"{root / 'nosuch.py'}:f", "empty attr": f"{mod}:",
                  "missing alpha file": str(root / "nosuch.alpha")})
    for name, body in BAD_ALPHA.items():
        text = body if isinstance(body, str) else json.dumps(dict(format="apverify/alpha@1", **body))
        specs[f"alpha {name}"] = str(_write(root / name, text))
    for label, spec in specs.items():
        out[f"value policy {label}"] = ["value", good, "--horizon", "2", "--policy", spec]
        out[f"check policy {label}"] = ["check", "thm5-submodular", good, "--horizon", "2", "-o", f"policy={spec}"]
    out["value bounds policy (0.5,)"] = ["value", good, "--horizon", "2", "--solver", "bounds", "--budget-seconds", "5",
                                         "--policy", specs["phalf"]]
    out["check policy not a string"] = ["check", "thm5-submodular", good, "-o", "policy=42"]
    out["check policy on a check without policies"] = ["check", "thm1-rho-to-ir", good, "-o", f"policy={specs['p99']}"]
    # limits where the work happens: refused from the whole tree's estimate, or stopped at the limit
    long_tree = ["ring:cells=8,k=3", "--horizon", "4", "--max-nodes", "1000000000", "--max-work", "1e15"]
    out.update({
        "value ring8 h4 max-memory 200M": ["value", "ring:cells=8,k=3", "--horizon", "4", "--max-memory", "200M"],
        "value ring8 h6": ["value", "ring:cells=8,k=3", "--horizon", "6"],
        "solve ring8 h5": ["solve", "ring:cells=8,k=3", "--solver", "tree", "--horizon", "5"],
        "qtable ring8 h5": ["qtable", "ring:cells=8,k=3", "--horizon", "5"],
        "value readings 100000": ["value", "random:readings=100000", "--horizon", "2"],
        "check readings 100000": ["check", "thm4-greedy-bound", "random:readings=100000", "-o", "method=tree"],
        "value ring8 h4 max-seconds 1": ["value", *long_tree, "--max-seconds", "1"],
        "solve ring8 h4 max-seconds 1": ["solve", *long_tree, "--solver", "tree", "--max-seconds", "1"],
        "value pbvi max-seconds 1": ["value", "ring:cells=20,k=3", "--solver", "pbvi", "--tangents", "per-state:3",
                                     "--beliefs", "500", "--horizon", "40", "--max-seconds", "1"],
        "check tree max-seconds 1": ["check", "thm4-greedy-bound", "ring:cells=8,k=3", "--horizon", "4", "-o",
                                     "method=tree", "--max-nodes", "1000000000", "--max-work", "1e15",
                                     "--max-seconds", "1", "--quiet"],
        # (the memory stop at work is measured on the resident size a fresh process adds, so it is
        # tested in a subprocess, tests/apverify/test_limits_at_work.py, not in this long-lived worker)
        "suite max-seconds 1": ["suite", good, "ring:cells=6,k=3", "--horizon", "3", "--out", str(root / "s5"),
                                "--claims", "thm4-greedy-bound,thm5-submodular,lemma-monotone", "--workers", "1",
                                "--no-progress", "--no-plots", "--max-seconds", "1"],
        "search max-seconds 1": ["search", "lemma-monotone", "--budget-seconds", "60", "--max-seconds", "1",
                                 "--out", str(root / "search-out")],
        "value max-seconds 0": ["value", good, "--horizon", "1", "--max-seconds", "0"],
        "value max-seconds -1": ["value", good, "--horizon", "1", "--max-seconds", "-1"],
        "value max-seconds nan": ["value", good, "--horizon", "1", "--max-seconds", "nan"],
        "check max-seconds inf": ["check", "thm4-greedy-bound", good, "--max-seconds", "inf"],
        "suite max-seconds abc": ["suite", good, "--out", str(root / "s6"), "--max-seconds", "abc"],
    })
    # --tangents would add an entropy reward to a state-reward POMDP
    tiger = str(_write(root / "tiger-state-reward.pomdp", GOOD_POMDP))
    out.update({
        "solve pbvi tangents on state rewards": ["solve", tiger, "--solver", "pbvi", "--horizon", "3", "--tangents",
                                                 "per-state:3"],
        "value pbvi tangents on state rewards": ["value", tiger, "--solver", "pbvi", "--horizon", "3", "--tangents",
                                                 "per-state:3"],
        "value tree tangents on state rewards": ["value", tiger, "--horizon", "2", "--tangents", "per-state:2"],
        "value exact-vi tangents on state rewards": ["value", tiger, "--solver", "exact-vi", "--horizon", "2",
                                                     "--tangents", "per-state:2"],
        "value policy with tangents": ["value", good, "--horizon", "1", "--policy", specs["p99"], "--tangents",
                                       "per-state:2"],
    })
    return out


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _touch(path: Path) -> Path:
    path.write_text("x\n")
    return path
