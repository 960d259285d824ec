"""A suite's processes end together, a dead worker costs one error record, one suite per directory.

Linux: worker processes are found through ``/proc`` (children of the suite's process).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from apverify.cli import EXIT_ERROR, EXIT_USAGE, main
from apverify.suite import LOCK_FILE, RESULTS_FILE, Task, read_results, run_suite
from tests.apverify import _suite_claims

ROOT = Path(__file__).resolve().parents[2]
_suite_claims.install_all()

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

SUITE = textwrap.dedent("""
    import sys
    sys.path.insert(0, {root!r})
    from tests.apverify import _suite_claims
    _suite_claims.install_all()
    from apverify.suite import Task, run_suite
    tasks = [Task("test-sleepy", f"ring:cells={{c}},k=1", 1, 0, {{"delay": {delay}}}) for c in range(1, {n} + 1)]
    run_suite(tasks, {out!r}, workers=2, progress=False)
""")


def _start_suite(out, n=8, delay=1.0):
    script = SUITE.format(root=str(ROOT), out=str(out), n=n, delay=delay)
    return subprocess.Popen([sys.executable, "-c", script], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _children(pid: int) -> list[int]:
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                kids.append(int(entry.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(predicate, timeout=60.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError("timed out")


@linux_only
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_no_worker_outlives_a_killed_suite(tmp_path, sig):
    proc = _start_suite(tmp_path, n=8, delay=3.0)
    try:
        workers = _wait_for(lambda: len(_children(proc.pid)) >= 2 and _children(proc.pid))
        os.kill(proc.pid, sig)          # the parent only, not its process group
        proc.wait(timeout=30)
        time.sleep(5)
        survivors = [w for w in workers if _alive(w)]
        assert not survivors, f"workers {survivors} outlived their suite (killed by {sig.name})"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_a_task_that_kills_its_worker_is_retried_once_then_recorded_as_an_error(tmp_path):
    tasks = [Task("test-sleepy", f"ring:cells={c},k=1", 1, 0, {"delay": 0.05}) for c in range(1, 6)]
    tasks.insert(2, Task("test-die", "ring:cells=3,k=1", 1))
    records = run_suite(tasks, tmp_path, workers=2, progress=False)
    by_claim = {}
    for r in records:
        by_claim.setdefault(r["task"]["claim"], []).append(r)
    assert len(records) == 6
    died = by_claim["test-die"]
    assert len(died) == 1 and died[0]["verdict"] == "error"
    assert died[0]["error"].startswith("WorkerDied") and died[0]["attempts"] == 2
    # the innocent tasks that shared the broken pool were rerun, not charged
    assert sorted(r["verdict"] for r in by_claim["test-sleepy"]) == ["holds"] * 3 + ["violated"] * 2
    keys = [json.loads(x)["task"]["key"] for x in (tmp_path / RESULTS_FILE).read_text().splitlines()]
    assert len(keys) == len(set(keys)) == 6


def test_the_suite_command_finishes_a_dead_worker_with_exit_3(tmp_path, capsys):
    code = main(["suite", "ring:cells=3,k=1", "ring:cells=5,k=1", "--claims", "test-die,test-sleepy",
                 "--workers", "2", "--out", str(tmp_path), "--no-plots", "--no-progress"])
    out = capsys.readouterr().out
    assert code == EXIT_ERROR == 3
    assert "error 2" in out
    verdicts = sorted(r["verdict"] for r in read_results(tmp_path))
    assert verdicts == ["error", "error", "holds", "holds"]


def test_a_second_suite_on_the_same_directory_is_refused(tmp_path, capsys):
    n = 8
    proc = _start_suite(tmp_path, n=n, delay=0.5)
    try:
        _wait_for(lambda: (tmp_path / LOCK_FILE).exists() and (tmp_path / LOCK_FILE).read_text().strip())
        code = main(["suite", "ring:cells=3,k=1", "--claims", "test-sleepy", "--workers", "1",
                     "--out", str(tmp_path), "--no-plots", "--no-progress"])
        err = capsys.readouterr().err
        assert code == EXIT_USAGE
        assert f"pid {proc.pid}" in err and len(err.strip().splitlines()) == 1
        assert proc.wait(timeout=120) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    keys = [json.loads(x)["task"]["key"] for x in (tmp_path / RESULTS_FILE).read_text().splitlines()]
    assert len(keys) == n and len(set(keys)) == n
    # the lock is released with its holder: the next suite runs (and finds everything done)
    assert len(run_suite([Task("test-sleepy", "ring:cells=1,k=1", 1, 0, {"delay": 0.5})], tmp_path,
                         workers=1, progress=False)) == n


@pytest.mark.parametrize("out", ["/dev/null", "FILE"])
def test_an_out_that_is_not_a_writable_directory_is_a_usage_error(tmp_path, capsys, out):
    if out == "FILE":
        out = tmp_path / "plain"
        out.write_text("x")
    code = main(["suite", "ring:cells=3,k=1", "--claims", "test-sleepy", "--out", str(out), "--no-progress"])
    assert code == EXIT_USAGE
    assert "not a directory" in capsys.readouterr().err
