"""A check that is registered but fails to import is loud (never filed as a diagnostic)."""

from importlib.metadata import EntryPoint

import pytest

from apverify import registry
from apverify.claims import source_of


@pytest.fixture
def broken_check(tmp_path, monkeypatch):
    (tmp_path / "apverify_broken_check_mod.py").write_text("import numpy\nraise ImportError('no module named thing_the_check_needs')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    real = registry._entry_points

    def eps(kind):
        out = dict(real(kind))
        if kind == "check":
            out["broken-check"] = EntryPoint(name="broken-check", value="apverify_broken_check_mod:Check",
                                             group=registry.GROUPS["check"])
        return out
    monkeypatch.setattr(registry, "_entry_points", eps)
    return "broken-check"


def test_broken_check_import_is_loud(broken_check):
    with pytest.raises(ImportError, match="check 'broken-check' is registered but fails to load.*thing_the_check_needs"):
        source_of(broken_check)


def test_unregistered_and_loading_checks_unchanged(broken_check):
    assert source_of("no-such-check-id") == "diagnostic"          # an old report's id: not a paper claim
    assert source_of("thm1-rho-to-ir") == "paper"                  # a check that loads: its own source
