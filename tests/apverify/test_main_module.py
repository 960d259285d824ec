"""``python -m apverify`` is the ``apverify`` command (same exit codes, same output)."""

from __future__ import annotations

import subprocess
import sys

from apverify import __version__


def test_python_m_apverify_runs_the_command():
    r = subprocess.run([sys.executable, "-m", "apverify", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == f"apverify {__version__}"
    bad = subprocess.run([sys.executable, "-m", "apverify", "solve", "no-such-model", "--horizon", "1"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.startswith("apverify: error:")
