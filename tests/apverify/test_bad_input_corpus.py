"""Bad inputs end with exit 2 and one line, never a traceback, a hang or a memory blow-up.

The corpus (:mod:`tests.apverify._bad_inputs`: ``.pomdp`` and JSON files, generator specs and
whole command lines) runs in two subprocesses under a 4 GB address-space limit
(``RLIMIT_AS``), each calling :func:`apverify.cli.main` in-process for its half of the runs, with
a 60 s alarm per run and ``tracemalloc`` measuring each run's peak allocation (numpy's arrays
included). The slowest refusal and the largest allocation are printed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from apverify import resources
from apverify.cli import main
from apverify.errors import INPUT_ERRORS, ResourceLimitExceeded
from apverify.formats.cassandra import FormatWarning, parse_pomdp
from tests.apverify._bad_inputs import EDGE_ROWS, READER_CASES, build_corpus, edge_row_file

ROOT = Path(__file__).resolve().parents[2]
AS_LIMIT = 4 << 30
REFUSALS = INPUT_ERRORS + (ResourceLimitExceeded,)
LIMITS = resources.Limits(max_memory=64 << 20, max_nodes=100_000)

WORKER = textwrap.dedent("""
    import contextlib, io, json, resource, signal, sys, time, tracemalloc
    resource.setrlimit(resource.RLIMIT_AS, ({limit}, {limit}))
    sys.path.insert(0, {root!r})
    from apverify.cli import main
    import apverify.commands, apverify.suite, solvers.tree, proofs_checks.thm4_greedy_bound  # imports out of the timings

    class Alarm(BaseException):
        pass

    def alarm(*_):
        raise Alarm()

    signal.signal(signal.SIGALRM, alarm)
    tracemalloc.start()
    for line in sys.stdin:
        argv = json.loads(line)
        out, err = io.StringIO(), io.StringIO()
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        t0 = time.perf_counter()
        signal.alarm(60)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main(argv)
        except Alarm:
            code = "timeout"
        except BaseException as exc:
            code = "raised " + type(exc).__name__
        signal.alarm(0)
        seconds = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] - base
        print(json.dumps({{"argv": argv, "code": code, "stderr": err.getvalue(), "seconds": seconds,
                          "peak": peak}}), flush=True)
""")


def _run_half(runs, limit):
    script = WORKER.format(root=str(ROOT), limit=limit)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    return proc, "".join(json.dumps(r) + "\n" for r in runs)


def run_corpus(tmp_path, limit=AS_LIMIT):
    cases = build_corpus(tmp_path / "inputs")
    runs = []
    for i, case in enumerate(cases):
        for argv in case.runs(str(tmp_path / f"out{i}")):
            runs.append((case.label, argv))
    halves = [runs[0::2], runs[1::2]]
    procs = [_run_half([a for _, a in h], limit) for h in halves]
    outs = [p.communicate(stdin, timeout=1800) for p, stdin in procs]
    results = []
    for (p, _), (stdout, stderr), half in zip(procs, outs, halves):
        assert p.returncode == 0, stderr[-3000:]
        recs = [json.loads(x) for x in stdout.splitlines()]
        assert len(recs) == len(half), stderr[-3000:]
        results += [dict(r, label=label) for (label, _), r in zip(half, recs)]
    return cases, results


def refused_cleanly(r) -> bool:
    """Exit 2; stderr's last line is the one error line; nothing else but progress lines
    (``solving ...``) — no traceback, no warning."""
    lines = r["stderr"].strip().splitlines()
    errors = [x for x in lines if x.startswith("apverify: error: ")]
    noise = [x for x in lines[:-1] if "Error" in x or "Warning" in x or "Traceback" in x]
    return r["code"] == 2 and len(errors) == 1 and lines[-1] == errors[0] and not noise


@pytest.mark.slow
def test_every_bad_input_is_refused_with_exit_2_and_one_line(tmp_path):
    cases, results = run_corpus(tmp_path)
    assert len(cases) >= 439   # 312 before issue 24's policies and limits (tests/apverify/_bad_inputs.py)
    bad = []
    for r in results:
        if not refused_cleanly(r):
            bad.append(f"{r['label']}: {r['argv']} -> {r['code']}: {r['stderr'][-400:]!r}")
    slowest = max(results, key=lambda r: r["seconds"])
    largest = max(results, key=lambda r: r["peak"])
    print(f"\ncorpus: {len(cases)} inputs, {len(results)} runs, "
          f"{sum(r['code'] == 2 for r in results)} clean exits 2; slowest {slowest['seconds']:.2f} s "
          f"({slowest['label']}: {' '.join(slowest['argv'])}); largest allocation "
          f"{largest['peak'] / 2**20:.1f} MiB ({largest['label']}: {' '.join(largest['argv'])})")
    assert not bad, "\n".join(bad)


# -- the reader's refusals, each with its error class, line and tokens (fast, in process) -----------

@pytest.mark.parametrize("label, text, error, line, tokens", READER_CASES, ids=[c[0] for c in READER_CASES])
def test_the_reader_refuses_with_its_error_class_naming_the_line_and_token(label, text, error, line, tokens):
    """Each case is refused by pomdp-solve's parser too, or by a choice documented in
    :mod:`apverify.formats.cassandra` (``benchmarks/reader_differential.py`` runs them through both)."""
    with resources.using(LIMITS), pytest.raises(REFUSALS) as info:
        parse_pomdp(text, source="case.pomdp")
    exc = info.value
    assert type(exc).__name__ == error
    if error == "FormatError":
        assert exc.line == line, str(exc)
        assert str(exc).startswith("case.pomdp:" + (f"{line}: " if line else " "))
    for token in tokens:
        assert token in str(exc), f"{token!r} not named in: {exc}"


def test_every_reader_case_is_refused_by_the_cli_in_one_line_naming_the_file(tmp_path, capsys):
    for i, (label, text, error, line, _) in enumerate(READER_CASES):
        path = tmp_path / f"c{i}.pomdp"
        path.write_bytes(text.encode("utf-8"))
        assert main(["value", str(path), "--horizon", "1", "--max-memory", "256M"]) == 2, label
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"apverify: error: {path}" + (f":{line}:" if line else "")), \
            (label, err)


def test_the_boundary_row_accepted_left_to_right_is_read():
    """Negative control of the refused boundary row (READER_CASES): its mirror sums, left to right as
    pomdp-solve's checkProbs does, to exactly 1.00001 and is read; numpy's pairwise sum is above it."""
    row = EDGE_ROWS["accepted"]
    total = 0.0
    for p in row:
        total += p
    assert total <= 1 + 1e-5 < float(np.sum(row))
    with pytest.warns(FormatWarning):
        m = parse_pomdp(edge_row_file(row))
    assert list(m.T[0, 0]) == row
