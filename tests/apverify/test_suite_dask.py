"""The dask path of a suite (``suite --scheduler``) on a real ``dask.distributed.LocalCluster``."""

from __future__ import annotations

import json

import pytest

from apverify.suite import RESULTS_FILE, default_tasks, run_suite

distributed = pytest.importorskip("dask.distributed")

#: Fields of a record that measure time, not the check.
TIMING = ("seconds", "time_s", "timings")


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in TIMING and not k.startswith("time_")}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _lines(out):
    recs = [json.loads(x) for x in (out / RESULTS_FILE).read_text().splitlines()]
    return sorted((_strip(r) for r in recs), key=lambda r: r["task"]["key"])


@pytest.mark.slow
def test_a_suite_on_a_local_cluster_writes_what_a_local_run_writes(tmp_path):
    tasks = default_tasks(["ring:cells=3,k=1", "parity:k=1", "xor:states=2,k=2"],
                          ["thm4-greedy-bound", "thm5-submodular", "lemma-monotone"], horizon=2)
    local = run_suite(tasks, tmp_path / "local", workers=1, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = run_suite(tasks, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    assert len(local) == len(remote) == len(tasks)
    assert len({r["verdict"] for r in local}) >= 2   # not a comparison of identical records
    assert _lines(tmp_path / "dask") == _lines(tmp_path / "local")
