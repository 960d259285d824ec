"""``apverify value`` imports what its own command line needs (issue 27: its start-up is most of a
small solve's whole process): the parser of that one command, not every command's dependencies."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

PEER = Path(__file__).resolve().parents[1] / "data" / "peer-models"
#: Packages the value path of exact VI (and of the tree) has no use for.
HEAVY = ("sympy", "proofs_checks", "highspy", "matplotlib", "networkx", "jsonschema", "scipy", "numpy.ma",
         "apverify.tangents", "apverify.suite", "solvers.exact_lp")


def _loaded_after(argv) -> tuple[int, list[str]]:
    code = ("import json, sys\nfrom apverify.cli import main\nrc = main(sys.argv[1:])\n"
            f"heavy = {HEAVY!r}\n"
            "sys.stderr.write(json.dumps(sorted(m for m in sys.modules if m in heavy or m.startswith(tuple(h + '.' for h in heavy)))) + '\\n')\n"
            "sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True)
    return r.returncode, json.loads(r.stderr.strip().splitlines()[-1])


def test_value_with_exact_vi_imports_none_of_the_heavy_packages():
    for name, h in (("tiger.95.POMDP", 6), ("4x3.95.POMDP", 3)):      # two states (closed forms), and LPs
        rc, loaded = _loaded_after(["value", str(PEER / name), "--horizon", str(h), "--solver", "exact-vi"])
        assert rc == 0
        assert loaded == [], f"{name}: {loaded}"


def test_negative_control_the_probe_sees_an_import():
    """The same probe on a command that needs a heavy package reports it (so an empty list above is
    not the probe failing to look)."""
    rc, loaded = _loaded_after(["check", "--list"])
    assert rc == 0
    assert any(m.startswith("proofs_checks") for m in loaded)


def test_one_command_parser_and_the_full_one_agree_on_usage_errors():
    """``apverify valu`` (no such command) still lists every command; ``value --help`` is value's."""
    bad = subprocess.run([sys.executable, "-m", "apverify", "valu", "x"], capture_output=True, text=True)
    assert bad.returncode == 2
    for cmd in ("check", "solve", "suite", "tangents", "value"):
        assert f"'{cmd}'" in bad.stderr
    ok = subprocess.run([sys.executable, "-m", "apverify", "value", "--help"], capture_output=True, text=True)
    assert ok.returncode == 0 and "--horizon" in ok.stdout and "--epsilon" in ok.stdout
    out = subprocess.run([sys.executable, "-m", "apverify", "value", str(PEER / "tiger.95.POMDP"), "--horizon", "3",
                          "--solver", "exact-vi", "--json"], capture_output=True, text=True)
    assert out.returncode == 0 and json.loads(out.stdout)["horizon"] == 3
