"""Suites: parallel runs, JSONL results, resume after SIGINT/SIGKILL, reports."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jsonschema
import pytest

from apverify.report import report_schema, write_report
from apverify.suite import RESULTS_FILE, Task, read_results, run_suite

from tests.apverify import _suite_claims

_suite_claims.install()
ROOT = Path(__file__).resolve().parents[2]


def tasks(n, delay=0.0):
    return [Task("test-sleepy", f"ring:cells={c},k=1", 1, 0, {"delay": delay}) for c in range(1, n + 1)]


def test_suite_runs_in_parallel_and_writes_each_result_once(tmp_path):
    recs = run_suite(tasks(6), tmp_path, workers=2, progress=False)
    assert len(recs) == 6 and len({r["task"]["key"] for r in recs}) == 6
    verdicts = {r["task"]["model"]: r["verdict"] for r in recs}
    assert verdicts["ring:cells=3,k=1"] == "holds" and verdicts["ring:cells=4,k=1"] == "violated"
    again = run_suite(tasks(6), tmp_path, workers=2, progress=False)  # nothing to redo
    assert len((tmp_path / RESULTS_FILE).read_text().splitlines()) == 6 and len(again) == 6


def test_errors_are_recorded_not_raised(tmp_path):
    recs = run_suite([Task("test-sleepy", "ring:cells=0", 1)], tmp_path, workers=1, progress=False)
    assert recs[0]["verdict"] == "error" and "cells" in recs[0]["error"]


def test_torn_last_line_is_dropped_and_repaired(tmp_path):
    run_suite(tasks(2), tmp_path, workers=1, progress=False)
    with (tmp_path / RESULTS_FILE).open("a") as fh:
        fh.write('{"task": {"key": "torn"')  # a write cut by SIGKILL
    assert len(read_results(tmp_path)) == 2
    run_suite(tasks(3), tmp_path, workers=1, progress=False)
    lines = (tmp_path / RESULTS_FILE).read_text().splitlines()
    assert len(lines) == 3 and all(json.loads(x) for x in lines)


SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {root!r})
    from tests.apverify import _suite_claims
    _suite_claims.install()
    from apverify.suite import Task, run_suite
    tasks = [Task("test-sleepy", f"ring:cells={{c}},k=1", 1, 0, {{"delay": 0.4}}) for c in range(1, 13)]
    run_suite(tasks, {out!r}, workers=2, progress=False)
""")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_killed_suite_resumes_with_every_result_exactly_once(tmp_path, sig):
    script = SCRIPT.format(root=str(ROOT), out=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    path = tmp_path / RESULTS_FILE
    deadline = time.time() + 60
    while time.time() < deadline and (not path.exists() or len(path.read_text().splitlines()) < 3):
        time.sleep(0.05)
    os.killpg(proc.pid, sig)
    proc.wait(timeout=30)
    partial = read_results(tmp_path)
    assert 3 <= len(partial) < 12, "the kill must land halfway"
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    keys = [r["task"]["key"] for r in lines]
    assert len(keys) == 12 and len(set(keys)) == 12
    assert {r["task"]["model"] for r in lines} == {f"ring:cells={c},k=1" for c in range(1, 13)}


def test_report_is_schema_valid_with_markdown_and_plots(tmp_path):
    recs = run_suite(tasks(4), tmp_path, workers=1, progress=False)
    report = write_report(recs, tmp_path)
    jsonschema.validate(json.loads((tmp_path / "report.json").read_text()), report_schema())
    assert report["summary"]["by_verdict"] == {"holds": 2, "violated": 2}
    md = (tmp_path / "report.md").read_text()
    assert "## Violations" in md and "test-sleepy" in md
    assert (tmp_path / "ratio_by_t.png").stat().st_size > 1000


def test_suite_command_exit_codes(tmp_path, capsys):
    from apverify.cli import main
    code = main(["suite", "ring:cells=3", "--claims", "test-sleepy", "--workers", "1",
                 "--out", str(tmp_path / "a"), "--no-progress", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["summary"]["by_verdict"] == {"holds": 1}
    code = main(["suite", "ring:cells=4", "--claims", "test-sleepy", "--workers", "1",
                 "--out", str(tmp_path / "b"), "--no-progress"])
    assert code == 1
    assert main(["suite", "--claims", "no-such-claim", "--out", str(tmp_path / "c")]) == 2
