"""Limits enforced where the work happens (issue 24): ``--max-seconds`` polled by the engines
(:func:`apverify.resources.poll`) with a SIGALRM backstop, ``--max-memory`` polled on the
resident size, the whole tree's estimate refused before any level is built, and a search whose
budget is real. Every stop is exit 2 with one line saying where it stopped and what it completed.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from apverify import resources
from apverify.cli import main
from apverify.errors import ResourceLimitExceeded, TimeLimitExceeded

ROOT = Path(__file__).resolve().parents[2]
#: a tree that runs for minutes (ring (8, 3) at horizon 4: about 2.5e8 nodes, 300 s); with the
#: node and work limits raised it is stopped by the clock or the memory limit alone
LONG_TREE = ["ring:cells=8,k=3", "--horizon", "4", "--max-nodes", "1000000000", "--max-work", "1e15"]


def _one_error(capsys) -> str:
    """The one error line (progress lines such as ``solving ...`` may precede it); no traceback."""
    err = capsys.readouterr().err.strip().splitlines()
    errors = [x for x in err if x.startswith("apverify: error: ")]
    assert len(errors) == 1 and err[-1] == errors[0], err
    assert not any("Traceback" in x or "Error" in x.split("apverify: error: ")[0] for x in err), err
    return errors[0]


# -- the deadline ---------------------------------------------------------------------------------

def test_poll_raises_only_once_the_deadline_has_passed():
    with resources.time_limit(0.2):
        resources.poll("a loop")                        # before: nothing
        time.sleep(0.25)
        with pytest.raises(TimeLimitExceeded, match=r"--max-seconds 0.2: stopped after 0.2\d s in a loop; "
                                                    r"completed: 3 steps"):
            resources.poll("a loop", "3 steps")
    resources.poll("outside")                           # negative control: no deadline in force


def test_the_earlier_deadline_wins_when_nested():
    with resources.time_limit(10):
        with resources.time_limit(0.05, "--budget-seconds") as inner:
            assert inner.deadline_flag == "--budget-seconds"
            time.sleep(0.08)
            with pytest.raises(TimeLimitExceeded) as info:
                resources.poll()
            assert info.value.flag == "--budget-seconds"
        with resources.time_limit(60, "--budget-seconds") as later:   # later than the outer one: kept outer
            assert later.deadline_flag == "--max-seconds" and later.max_seconds == 10


@pytest.mark.parametrize("bad", ["0", "-1", "nan", "inf"])
def test_max_seconds_must_be_a_positive_finite_number(bad, capsys):
    assert main(["value", "ring:cells=3,k=1", "--horizon", "1", "--max-seconds", bad]) == 2
    assert "--max-seconds" in _one_error(capsys)


@pytest.mark.parametrize("command", [
    ["value", *LONG_TREE],
    ["solve", *LONG_TREE, "--solver", "tree"],
    ["qtable", "ring:cells=6,k=3", "--horizon", "4", "--max-nodes", "1000000000", "--max-work", "1e15"],
    ["value", "ring:cells=20,k=3", "--solver", "pbvi", "--tangents", "per-state:3", "--beliefs", "500",
     "--horizon", "40"],
    ["check", "thm4-greedy-bound", "ring:cells=8,k=3", "--horizon", "4", "-o", "method=tree", "--max-nodes",
     "1000000000", "--max-work", "1e15", "--quiet"],
], ids=["value-tree", "solve-tree", "qtable", "value-pbvi", "check-tree"])
def test_max_seconds_stops_the_work_with_exit_2_and_what_was_completed(command, capsys):
    t0 = time.perf_counter()
    code = main([*command, "--max-seconds", "2"])
    took = time.perf_counter() - t0
    line = _one_error(capsys)
    assert code == 2, line
    assert "--max-seconds 2: stopped after" in line and "completed" in line, line
    # the limit, the backstop's grace, the estimates made before the work (numpy calls that no
    # signal interrupts), on shared cores
    assert took < 2 + resources_grace() + 10, took


def resources_grace() -> float:
    from apverify.cli import WALL_CLOCK_GRACE

    return max(WALL_CLOCK_GRACE, 0.2)


def test_the_same_commands_finish_within_a_generous_limit(capsys):
    """Negative control: a deadline that is not reached changes nothing (the value is the same)."""
    assert main(["value", "ring:cells=4,k=2", "--horizon", "3"]) == 0
    plain = capsys.readouterr().out
    assert main(["value", "ring:cells=4,k=2", "--horizon", "3", "--max-seconds", "600"]) == 0
    assert capsys.readouterr().out == plain


def test_a_policy_that_never_returns_is_stopped_by_the_backstop(tmp_path, monkeypatch, capsys):
    """Code between two polls (here a user's policy that sleeps) is stopped by SIGALRM shortly
    after the deadline, with the same one-line error; the policy is not blamed for it."""
    (tmp_path / "sleepy_policy.py").write_text("import time\ndef p(b):\n    time.sleep(60)\n    return (0,)\n")
    monkeypatch.chdir(tmp_path)
    sys.modules.pop("sleepy_policy", None)
    t0 = time.perf_counter()
    assert main(["value", "ring:cells=3,k=1", "--horizon", "2", "--policy", "sleepy_policy:p",
                 "--max-seconds", "1"]) == 2
    assert time.perf_counter() - t0 < 5
    line = _one_error(capsys)
    assert "--max-seconds 1: stopped after" in line and "raised" not in line, line


def test_the_backstop_keeps_an_alarm_the_caller_set(capsys):
    import signal

    fired = []
    old = signal.signal(signal.SIGALRM, lambda *_: fired.append(1))
    try:
        signal.setitimer(signal.ITIMER_REAL, 30)
        assert main(["value", "ring:cells=3,k=1", "--horizon", "1", "--max-seconds", "5"]) == 0
        left, _ = signal.getitimer(signal.ITIMER_REAL)
        assert 20 < left <= 30          # restored, less the time the command took
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    capsys.readouterr()


def test_a_suite_stopped_by_the_clock_keeps_its_results_and_says_how_to_resume(tmp_path, capsys):
    out = tmp_path / "s"
    # the claims named: other tests register claims that kill their process (tests/apverify/_suite_claims.py)
    argv = ["suite", "ring:cells=3,k=1", "ring:cells=6,k=3", "--horizon", "3", "--out", str(out), "--workers", "1",
            "--claims", "thm4-greedy-bound,thm5-submodular,lemma-monotone,thm6-nonnegative", "--no-progress",
            "--no-plots"]
    assert main([*argv, "--max-seconds", "2"]) == 2
    line = _one_error(capsys)
    assert "stopped after" in line and "results, kept in" in line and "run the same command again" in line, line
    kept = len((out / "results.jsonl").read_text().splitlines())
    assert f"completed: {kept} of" in line
    assert main(argv) in (0, 1)                  # resumed without a limit: finishes
    capsys.readouterr()
    assert len((out / "results.jsonl").read_text().splitlines()) > kept


# -- memory, and the whole tree's estimate --------------------------------------------------------

def _run(argv, timeout=120):
    """``apverify ARGV`` in a subprocess: (exit code, stderr, seconds, peak RSS in bytes)."""
    # VmHWM, not ru_maxrss: the latter survives exec and would report pytest's own peak
    code = ("import re, sys, time; from apverify.cli import main; t = time.perf_counter(); "
            f"c = main({argv!r}); "
            "hwm = int(re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()).group(1)) * 1024; "
            "sys.stderr.write('\\nSTATS %f %d\\n' % (time.perf_counter() - t, hwm)); sys.exit(c)")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                       env={"OPENBLAS_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"})
    *err, stats = p.stderr.strip().splitlines()
    _, seconds, rss = stats.split()
    return p.returncode, [e for e in err if e], float(seconds), int(rss)


#: the interpreter with numpy, scipy and sympy imported, which no limit charges
INTERPRETER = 150 << 20


@pytest.mark.parametrize("argv, words", [
    (["value", "ring:cells=8,k=3", "--horizon", "4", "--max-memory", "200M"], ["(estimate)", "--max-memory 200 MiB"]),
    (["value", "ring:cells=8,k=3", "--horizon", "6"], ["(estimate)", "horizon 6"]),
    (["value", "random:readings=100000", "--horizon", "2"], ["(estimate)", "--max-nodes"]),
    (["check", "thm4-greedy-bound", "random:readings=100000", "-o", "method=tree"], ["(estimate)"]),
    (["solve", "ring:cells=8,k=3", "--solver", "tree", "--horizon", "5"], ["(estimate)"]),
], ids=["max-memory-200M", "horizon-6", "readings-100000", "check-readings-100000", "solve-horizon-5"])
def test_a_tree_known_to_be_too_large_is_refused_before_any_level(argv, words):
    code, err, seconds, rss = _run(argv)
    assert code == 2 and len(err) == 1 and err[0].startswith("apverify: error: "), err
    for w in words:
        assert w in err[0], err[0]
    assert "out of memory" not in err[0]
    assert seconds < 5 and rss < INTERPRETER + (200 << 20), (seconds, rss)


def test_the_engine_stops_at_max_memory_while_it_runs():
    """Past the estimate (the node and work limits raised, the estimate under the limit): the
    resident size is polled and the tree is stopped near the limit, not at 2.6 GB."""
    code, err, seconds, rss = _run(["value", "ring:cells=6,k=3", "--horizon", "4", "--max-memory", "60M",
                                    "--max-nodes", "1000000000"])
    assert code == 2 and len(err) == 1, err
    assert "--max-memory 60 MiB: stopped in the belief tree" in err[0] or "(estimate)" in err[0], err[0]
    assert rss < INTERPRETER + (200 << 20), rss


def test_tree_estimate_counts_a_huge_reading_table_without_building_it():
    from apverify.io import load_model

    m = load_model("random:readings=100000")
    t0 = time.perf_counter()
    est = resources.tree_estimate(m, 2)
    assert time.perf_counter() - t0 < 5
    assert est["nodes"] > 1e10                    # 300,001 first-level beliefs × 300,000 children


# -- search's budget ------------------------------------------------------------------------------

def test_search_budget_is_real(capsys):
    """``search --budget-seconds 3`` ran 42 s: each check now runs under its family's deadline and
    hypothesis is stopped there (2 s of imports and the final save on top)."""
    t0 = time.perf_counter()
    code = main(["search", "lemma-monotone", "--budget-seconds", "3", "--json"])
    took = time.perf_counter() - t0
    assert code in (0, 1)
    data = json.loads(capsys.readouterr().out)
    assert data.get("examples_tried", 1) >= 1
    assert took < 3 + 6, took


def test_search_obeys_the_command_s_max_seconds(capsys):
    t0 = time.perf_counter()
    assert main(["search", "lemma-monotone", "--budget-seconds", "60", "--max-seconds", "2"]) == 2
    assert time.perf_counter() - t0 < 2 + 5
    assert "--max-seconds 2: stopped after" in _one_error(capsys)


# -- thm5's pair dependence at 3000 readings ------------------------------------------------------

def test_the_blocked_pair_dependence_finds_what_the_loop_finds():
    from apverify.independence import _pair_dependence_blocks

    rng = np.random.default_rng(3)
    S = 4
    T = rng.dirichlet(np.ones(S), size=S)
    Oa, Ob = rng.dirichlet(np.ones(70), size=S), rng.dirichlet(np.ones(90), size=S)
    b = rng.dirichlet(np.ones(S))
    for ja, jb, m in [(1, 2, 2), (1, 1, 2), (1, 2, 3)]:
        loop = _loop_pair(b, T, Oa, ja, Ob, jb, m)
        assert loop[1] is not None
        blocks = _pair_dependence_blocks(b, T, Oa, ja, Ob, jb, m)
        assert blocks[1][:3] == loop[1][:3]
        np.testing.assert_allclose(blocks[0], loop[0], rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(blocks[1][3:], loop[1][3:], rtol=1e-12)


def _loop_pair(b, T, Oa, ja, Ob, jb, m):
    from apverify import independence

    keep = independence.PAIR_LOOP_MAX
    independence.PAIR_LOOP_MAX = 10**9            # force the one-by-one loop
    try:
        return independence.pair_dependence(b, T, Oa, ja, Ob, jb, m, False)
    finally:
        independence.PAIR_LOOP_MAX = keep


def test_thm5_on_one_sensor_with_3000_readings_decides_its_hypothesis_in_seconds():
    from apverify.independence import decide_multistep_ci
    from apverify.io import load_model

    m = load_model("random:sensors=1,readings=3000,k=1")
    t0 = time.perf_counter()
    hyp = decide_multistep_ci(m, np.array([m.initial_belief]), 2)
    assert time.perf_counter() - t0 < 60
    assert hyp.status in ("holds", "fails", "undecided")


def test_a_suite_task_that_meets_a_resource_limit_is_inconclusive_not_an_internal_error(tmp_path):
    # the tasks meet --max-memory (the memory poll while the tree is built): each is reported as too
    # large and the suite exits 0; before, each was an "error" record and the suite exited 3 (a crash)
    out = subprocess.run([sys.executable, "-m", "apverify", "suite", "--claims", "thm4-greedy-bound", "--horizon", "4",
                          "--workers", "1", "--no-plots", "--no-progress", "--out", str(tmp_path / "s"),
                          "--max-memory", "5M"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    recs = [json.loads(line) for line in (tmp_path / "s" / "results.jsonl").read_text().splitlines()]
    assert recs and not any(r["verdict"] == "error" for r in recs)
    limited = [r for r in recs if "--max-memory" in r["result"]["reason"]]
    # the memory is polled, so a task small enough to end between two polls may finish: most do not
    assert len(limited) >= 3 and all(r["verdict"] == "inconclusive" for r in limited)
    # negative control: with room to work the same suite decides its checks
    ok = subprocess.run([sys.executable, "-m", "apverify", "suite", "--claims", "thm4-greedy-bound", "--horizon", "2",
                         "--workers", "1", "--no-plots", "--no-progress", "--out", str(tmp_path / "t")],
                        capture_output=True, text=True, cwd=ROOT, timeout=300)
    recs = [json.loads(line) for line in (tmp_path / "t" / "results.jsonl").read_text().splitlines()]
    assert ok.returncode in (0, 1) and not any(r["verdict"] in ("inconclusive", "error") and
                                               "--max-memory" in str(r.get("result", {}).get("reason", ""))
                                               for r in recs)


MATRIX_COMMANDS = {
    "value": ["value", "ring:cells=6,k=2", "--horizon", "4"],
    "solve": ["solve", "ring:cells=6,k=2", "--solver", "tree", "--horizon", "4"],
    "qtable": ["qtable", "ring:cells=6,k=2", "--horizon", "4"],
    "check": ["check", "thm4-greedy-bound", "ring:cells=6,k=2", "--horizon", "4", "-o", "method=tree"],
}
MATRIX_LIMITS = {"--max-memory": "5M", "--max-nodes": "1000", "--max-work": "1e5", "--max-seconds": "0.3"}


@pytest.mark.parametrize("limit", sorted(MATRIX_LIMITS))
@pytest.mark.parametrize("command", sorted(MATRIX_COMMANDS))
def test_every_limit_is_enforced_on_every_command_in_one_line(command, limit):
    """The must-show matrix of issue 24: each command × each limit exits 2 with one error line (the
    last) naming the limit, and the child's own peak RSS stays within the limit plus the interpreter
    (memory). The suite's limits are in the two suite tests above."""
    # VmHWM, the peak RSS of this process's own memory map (ru_maxrss would carry the parent's peak
    # across fork and exec on Linux)
    wrapper = ("import sys\nfrom apverify.cli import main\ntry:\n    rc = main(sys.argv[1:])\n"
               "except SystemExit as e:\n    rc = e.code\n"
               "hwm = [l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM:')]\n"
               "sys.stderr.write('MAXRSS_KB %s\\n' % (hwm[0] if hwm else -1))\nsys.exit(rc)")
    argv = MATRIX_COMMANDS[command] + [limit, MATRIX_LIMITS[limit]]
    out = subprocess.run([sys.executable, "-c", wrapper, *argv], capture_output=True, text=True, cwd=ROOT, timeout=120)
    lines = [ln for ln in out.stderr.strip().splitlines() if not ln.startswith("MAXRSS_KB ")]
    assert out.returncode == 2, (argv, out.stderr)
    errors = [ln for ln in lines if ln.startswith("apverify: error")]   # solve also prints what it starts
    assert errors == lines[-1:] and limit in errors[0] and "Traceback" not in out.stderr, (argv, out.stderr)
    if limit == "--max-memory":
        rss_mb = int(out.stderr.strip().splitlines()[-1].split()[1]) / 1024
        assert rss_mb < 5 + 200, rss_mb   # the interpreter with numpy, scipy and sympy loaded, plus the limit
        assert rss_mb > 10                # it was measured (a negative number: no /proc here)
