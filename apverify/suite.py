"""Suites: many claim checks over many instances, in parallel, resumable.

A suite is a list of :class:`Task` (claim id, model spec or file, horizon, seed, options). Each
record names the check's ``source`` (``paper`` or ``diagnostic``, :data:`apverify.claims.SOURCES`), and
the report counts the two apart (:mod:`apverify.report`). Each
finished task is appended to ``DIR/results.jsonl`` as one line (written, flushed and fsync'ed
before the next), so an interrupted suite — SIGINT or SIGKILL — loses at most the tasks that
were running. :func:`run_suite` reads the file first, skips every task whose key is already
there, ignores a torn last line, and never writes a key twice: a restarted suite finishes with
every result exactly once.

Tasks run on local processes (:class:`concurrent.futures.ProcessPoolExecutor`) by default, in
the calling process with ``workers=1``, or on a ``dask.distributed`` cluster when a scheduler
address is given (``pip install 'apverify[dask]'``).

Processes end together. A local worker dies with the suite, whatever ends the suite (SIGKILL
included): on Linux the worker asks the kernel for SIGKILL when its parent dies
(``prctl(PR_SET_PDEATHSIG)``), and on every platform a watchdog thread in the worker exits it
once its parent is gone (:data:`WATCHDOG_SECONDS`). A worker that dies while running a task (a
segfault, the OOM killer, a kill) breaks the pool: the tasks that were running are retried once
in a fresh pool, and a task whose worker dies again is recorded as an ``error`` result
(``"error": "WorkerDied: ..."``) — the suite finishes cleanly. One suite at a time writes a
directory: :func:`run_suite` holds an advisory lock (``fcntl.flock``) on ``DIR/.lock``, which
holds its pid, and a second suite on the same directory is refused (:class:`SuiteLocked`, a
UsageError: exit 2) instead of running every task again and writing every key twice.

BLAS threads. numpy's BLAS (OpenBLAS, MKL) and OpenMP start a thread pool per process, as wide
as the machine; with one worker per core those pools oversubscribe the cores (on two cores, two
workers run four BLAS threads). Local workers therefore run with ``blas_threads=1`` thread each
by default: when a worker starts it sets the variables :data:`BLAS_THREAD_VARIABLES` (for the
libraries and processes it starts later) and resizes the pools already loaded — a forked worker
inherits the parent's numpy — with ``threadpoolctl``. Overrides: a variable already set in the
environment (``OPENBLAS_NUM_THREADS=2 apverify suite ...``) is left as it is, and its library's
pool too; ``blas_threads=n`` gives each worker n threads; ``blas_threads=None`` changes nothing.
``workers=1`` runs in this process with its own pool. dask workers are started by their cluster,
not here: ``distributed``'s nanny already sets these variables to 1 by default (configuration
``distributed.nanny.pre-spawn-environ``).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable

from apverify.errors import UsageError
from apverify import resources
from apverify.errors import ResourceLimitExceeded, TimeLimitExceeded
from apverify.resources import BLAS_THREAD_VARIABLES  # re-exported

__all__ = ["Task", "default_tasks", "run_task", "run_suite", "read_results", "RESULTS_FILE",
           "DEFAULT_MODELS", "BLAS_THREAD_VARIABLES", "SuiteLocked", "LOCK_FILE", "WATCHDOG_SECONDS",
           "MAX_ATTEMPTS"]

RESULTS_FILE = "results.jsonl"
LOCK_FILE = ".lock"
#: How often a worker's watchdog checks that its parent is alive (seconds).
WATCHDOG_SECONDS = 0.5
#: Attempts of a task whose worker process dies (the first and one retry).
MAX_ATTEMPTS = 2

#: The variables that size the thread pools of OpenBLAS, OpenMP and MKL (module docstring).

#: The built-in instances of the default suite (small enough for exact checks).
DEFAULT_MODELS = ("ring:cells=3,k=1", "ring:cells=4,k=2", "ring:cells=5,k=2",
                  "ring:cells=4,k=2,false_positive=0.1", "random:states=3,sensors=3,k=2,seed=1",
                  "xor:states=2,k=2", "parity:k=1",
                  # static worlds (T = I), where Theorem 5's z^{t:k} ⊥ given s^k holds exactly: witnesses
                  "ring:cells=4,k=1,p=0.9,stay=1.0", "ring:cells=2,k=2,stay=1.0,mode=exactly")

#: Extra variants of a claim run by default: Theorem 1 needs a PWLC ρ, so besides the entropy
#: model itself (vacuous) it is also checked with a tangent set in place of −H.
DEFAULT_VARIANTS = {"thm1-rho-to-ir": [{"tangents": "per-state:2"}]}


@dataclass(frozen=True)
class Task:
    """One check: ``claim`` on ``model`` at horizons 1..``horizon``."""

    claim: str
    model: str
    horizon: int = 2
    seed: int = 0
    options: dict = field(default_factory=dict, hash=False, compare=False)

    @property
    def key(self) -> str:
        """Stable identity of the task (claim, model, horizon, seed, options)."""
        blob = json.dumps([self.claim, self.model, self.horizon, self.seed,
                           sorted(self.options.items())], sort_keys=True, default=str)
        return hashlib.sha1(blob.encode()).hexdigest()[:16]

    def to_json(self) -> dict:
        return dict(asdict(self), key=self.key)


def default_tasks(models: Iterable[str] | None = None, claims: Iterable[str] | None = None,
                  horizon: int = 3, seed: int = 0) -> list[Task]:
    """Every registered claim (or ``claims``) on every model (or :data:`DEFAULT_MODELS`).

    A claim listed in :data:`DEFAULT_VARIANTS` also runs once per extra option set.
    """
    from apverify import registry

    claim_ids = list(claims) if claims else registry.available("check")
    for c in claim_ids:
        registry.get("check", c)  # unknown ids fail before anything runs
    models = list(models) if models else list(DEFAULT_MODELS)
    return [Task(c, m, horizon, seed, opts) for m in models for c in claim_ids
            for opts in [{}] + DEFAULT_VARIANTS.get(c, [])]


def run_task(task: Task) -> dict:
    """Run one task; an exception becomes a record with ``verdict: "error"`` and the traceback."""
    from apverify.registry import load_claim
    from apverify.io import load_model

    from apverify.claims import limit_result, source_of

    start = time.perf_counter()
    record = {"task": task.to_json(), "source": source_of(task.claim)}
    try:
        claim = load_claim(task.claim)
        model = load_model(task.model)
        try:
            result = claim.check(model, horizon=task.horizon, seed=task.seed, **task.options)
        except ResourceLimitExceeded as exc:   # --max-memory/--max-nodes/--max-work met by this task: too large
            result = limit_result(claim, model, exc, horizon=task.horizon, seed=task.seed)
        record["result"] = result.to_json()
        record["verdict"] = result.verdict
        record["source"] = result.source
    except TimeLimitExceeded:
        raise                     # --max-seconds: the suite stops (run_suite), the task is not an error
    except Exception as exc:  # noqa: BLE001 - a suite reports failures, it does not stop
        record["verdict"] = "error"
        record["error"] = f"{type(exc).__name__}: {exc}"
        record["traceback"] = traceback.format_exc(limit=8)
    record["seconds"] = round(time.perf_counter() - start, 4)
    return record


def read_results(out_dir) -> list[dict]:
    """The records of ``DIR/results.jsonl``; a torn last line (a killed write) is dropped."""
    path = Path(out_dir) / RESULTS_FILE
    if not path.exists():
        return []
    records, seen = [], set()
    with path.open() as fh:
        for line in fh:
            if not line.endswith("\n"):
                break  # torn write of a killed run
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            key = rec.get("task", {}).get("key")
            if key in seen:
                continue
            seen.add(key)
            records.append(rec)
    return records


class SuiteLocked(UsageError):
    """Another suite holds the lock of the output directory (reported as exit 2)."""


class _Lock:
    """An advisory lock (``fcntl.flock``) on ``DIR/.lock`` naming the holder's pid; released
    when the process ends, however it ends."""

    def __init__(self, out: Path):
        self.path = out / LOCK_FILE
        self.fh = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:   # not POSIX: no lock
            return self
        fh = open(self.path, "a+")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            fh.close()
            raise SuiteLocked(f"{self.path.parent}: another suite (pid {holder}) is writing this directory; "
                              "wait for it or choose another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        self.fh = fh
        return self

    def __exit__(self, *exc):
        if self.fh is not None:
            self.fh.seek(0)
            self.fh.truncate()
            self.fh.close()   # closing releases the flock
            self.fh = None


class _Writer:
    """Appends records durably; truncates a torn tail left by a killed run first; never writes
    a key twice."""

    def __init__(self, path: Path, done: set | None = None):
        self.path = path
        if path.exists():
            data = path.read_bytes()
            if data and not data.endswith(b"\n"):
                with path.open("r+b") as fh:
                    fh.truncate(data.rfind(b"\n") + 1)
        self.fh = path.open("a")
        self.keys = set(done or ())

    def write(self, record: dict) -> None:
        key = record.get("task", {}).get("key")
        if key in self.keys:
            return
        self.keys.add(key)
        try:
            self._append(json.dumps(record) + "\n")
        except OSError as exc:          # write(2)'s error names no file: name the journal
            if exc.filename is not None:
                raise
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from exc

    def _append(self, line: str) -> None:
        self.fh.write(line)
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, file=sys.stderr, disable=not enabled,
                desc="apverify suite", unit="check")


def run_suite(tasks: list[Task], out_dir, *, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True, blas_threads: int | None = 1) -> list[dict]:
    """Run ``tasks`` not yet in ``out_dir/results.jsonl``; return all records (old and new).

    Parameters
    ----------
    tasks : list of Task
    out_dir : path
        Created if missing. Holds ``results.jsonl``.
    workers : int, optional
        Local processes (default: ``os.cpu_count()``); 1 runs in this process.
    scheduler : str, optional
        Address of a ``dask.distributed`` scheduler; overrides ``workers``.
    progress : bool
        A progress bar on stderr.
    blas_threads : int or None
        BLAS/OpenMP threads of each local worker process (default 1, so that ``workers`` processes
        use ``workers`` cores); a variable of :data:`BLAS_THREAD_VARIABLES` already set in the
        environment wins. ``None``: no limit (module docstring).
    """
    if blas_threads is not None and (isinstance(blas_threads, bool) or not isinstance(blas_threads, int)
                                     or blas_threads < 1):
        raise ValueError(f"blas_threads: expected an integer >= 1 or None, found {blas_threads!r}")
    from apverify.io import writable_directory

    out = writable_directory(out_dir)
    with _Lock(out):
        done = {r["task"]["key"] for r in read_results(out)}
        unique = {t.key: t for t in tasks}
        todo = [t for k, t in unique.items() if k not in done]
        writer = _Writer(out / RESULTS_FILE, done)
        bar = _progress(len(unique), len(unique) - len(todo), progress)
        try:
            if scheduler:
                _run_dask(todo, scheduler, writer, bar)
            elif (workers or os.cpu_count() or 1) <= 1 or len(todo) <= 1:
                for t in todo:
                    writer.write(run_task(t))
                    bar.update(1)
            else:
                _run_local(todo, workers or os.cpu_count() or 1, writer, bar, blas_threads)
        except TimeLimitExceeded as exc:   # --max-seconds: say what is kept and how to go on
            n = len({r["task"]["key"] for r in read_results(out)} & set(unique))
            where = str(exc).split("; completed:")[0].split("; nothing completed")[0]
            raise TimeLimitExceeded(f"{where}; completed: {n} of {len(unique)} "
                                    f"results, kept in {out / RESULTS_FILE} (run the same command again to "
                                    "resume)", seconds=exc.seconds, completed=f"{n} of {len(unique)} results") from None
        finally:
            bar.close()
            writer.close()
        return read_results(out)


def _limit_threads(n: int, env: dict) -> None:
    """Worker initializer: the variables ``env`` set, and the BLAS (OpenMP) pools already loaded
    resized to ``n`` threads — unless the user set that library's variable."""
    os.environ.update(env)
    from threadpoolctl import threadpool_limits

    limits = {}
    if "OPENBLAS_NUM_THREADS" in env and "MKL_NUM_THREADS" in env:
        limits["blas"] = n
    if "OMP_NUM_THREADS" in env:
        limits["openmp"] = n
    if limits:
        threadpool_limits(limits=limits)   # holds for the process: the returned object is not exited


def _die_with_parent(parent: int) -> None:
    """Worker side: end this process when ``parent`` ends (module docstring)."""
    import signal
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):   # no prctl: the watchdog below still works
            pass
    if os.getppid() != parent:   # the parent died before the request took effect
        os._exit(1)

    def watch():
        while True:
            time.sleep(WATCHDOG_SECONDS)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="apverify-parent-watchdog", daemon=True).start()


def _worker_init(parent: int, blas_threads, env) -> None:
    _die_with_parent(parent)
    if blas_threads is not None:
        _limit_threads(blas_threads, env)


def _worker_start(blas_threads) -> dict:
    """The pool's keyword arguments for ``blas_threads`` (module docstring) and the parent watch."""
    env = {} if blas_threads is None else {v: str(blas_threads) for v in BLAS_THREAD_VARIABLES
                                           if v not in os.environ}
    return {"initializer": _worker_init, "initargs": (os.getpid(), blas_threads, env)}


def _died_record(task: Task, attempts: int, detail: str) -> dict:
    from apverify.claims import source_of

    return {"task": task.to_json(), "source": source_of(task.claim), "verdict": "error", "seconds": 0.0,
            "attempts": attempts,
            "error": f"WorkerDied: the worker process running this task died {attempts} times ({detail})"}


def _run_local(todo, workers, writer, bar, blas_threads=1) -> None:
    from concurrent.futures.process import BrokenProcessPool

    pending = list(todo)
    while pending:
        running = {}
        broken = None
        pool = ProcessPoolExecutor(max_workers=workers, **_worker_start(blas_threads))
        try:
            while pending or running:
                while pending and len(running) < 2 * workers:
                    t = pending.pop(0)
                    try:
                        running[pool.submit(run_task, t)] = t
                    except BrokenProcessPool as exc:
                        pending.insert(0, t)
                        broken = exc
                        break
                if broken is not None or not running:
                    break
                left = resources.seconds_left()
                finished, _ = wait(running, return_when=FIRST_COMPLETED, timeout=left)
                if not finished and left is not None:      # --max-seconds passed while tasks ran
                    _stop_workers(pool, running)
                    resources.poll("the suite's running checks")
                for fut in finished:
                    t = running.pop(fut)
                    try:
                        rec = fut.result()
                    except TimeLimitExceeded:          # the worker's check reached --max-seconds
                        _stop_workers(pool, running)
                        raise
                    except BrokenProcessPool as exc:   # a worker died: retry what was running
                        broken = exc
                        running[fut] = t
                        continue
                    writer.write(rec)
                    bar.update(1)
                if broken is not None:
                    break
        except KeyboardInterrupt:
            for fut in running:
                fut.cancel()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        if broken is None:
            pool.shutdown(wait=True)
            continue
        pool.shutdown(wait=False, cancel_futures=True)
        detail = str(broken) or type(broken).__name__
        for fut, t in running.items():
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                writer.write(fut.result())
            else:   # retried alone, so that only the task that kills its worker is charged
                rec = _run_alone(t, blas_threads)
                writer.write(_died_record(t, MAX_ATTEMPTS, detail) if rec is None else rec)
            bar.update(1)


def _stop_workers(pool, running) -> None:
    """End a pool at once: its queued tasks cancelled, its running workers terminated (their
    results are lost; the journal keeps every finished one)."""
    for fut in running:
        fut.cancel()
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        try:
            p.terminate()
        except Exception:  # noqa: BLE001 - already gone
            pass


def _run_alone(task: Task, blas_threads) -> dict | None:
    """``task`` in a fresh one-worker pool; None when that worker dies too."""
    from concurrent.futures.process import BrokenProcessPool

    with ProcessPoolExecutor(max_workers=1, **_worker_start(blas_threads)) as pool:
        try:
            return pool.submit(run_task, task).result()
        except BrokenProcessPool:
            return None


def _run_dask(todo, address, writer, bar) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        from apverify.errors import UsageError
        raise UsageError("--scheduler needs dask.distributed: pip install 'apverify[dask]'") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:   # no scheduler there: bad input, not a bug
        from apverify.errors import UsageError
        raise UsageError(f"--scheduler {address}: cannot connect ({exc})") from None
    with client:
        futures = client.map(run_task, todo, pure=False)
        for fut in as_completed(futures):
            writer.write(fut.result())
            bar.update(1)
