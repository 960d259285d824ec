"""Shared machinery of the Section 7 experiments: the experiment type, sizes, seeds, JSON, plots.

An :class:`Experiment` is a name, the paper's claim, parameter sets for three sizes
(``tiny`` for tests, ``quick`` — under a minute on two loaded cores — and ``full``, the paper's
scale where it fits in a few minutes) and two functions:

* ``compute(params, seeds) -> Outcome`` does the work and returns deterministic ``results``
  (means with standard errors, values, counts), ``timings`` (wall-clock seconds: the only
  numbers that change between two runs with the same seed) and ``series`` (the data behind the
  figure);
* ``plot(outcome, fig)`` draws the figure on a :class:`matplotlib.figure.Figure` (rendered with
  the Agg canvas: no pyplot, no global backend switch, so it also works inside a notebook).

:meth:`Experiment.run` writes ``NAME.json`` (schema :data:`SCHEMA`) and ``NAME.png`` to the
output directory. Seeds: one master seed; every sub-run draws its own seed from it by name
(:func:`derive_seed`), and every seed used is recorded in the JSON.
"""

from __future__ import annotations

import json
import math
import platform
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from apverify.results import to_jsonable  # noqa: F401  (re-exported for the experiments)
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from apverify import __version__
from apverify.conventions import EXPERIMENT_SIZES, POSITIVE_COUNTS
from apverify.errors import UsageError
from apverify.formats import save_figure, write_file

__all__ = ["SCHEMA", "SIZES", "Experiment", "Outcome", "Seeds", "derive_seed", "mean_se", "paired",
           "cumulative_curve", "to_jsonable", "bar_panel", "curve_panel", "fmt_ms"]

SCHEMA = "apverify/experiment@1"
SIZES = EXPERIMENT_SIZES


def derive_seed(seed: int, *keys) -> int:
    """A seed for the sub-run named by ``keys``, drawn from the master ``seed``.

    ``numpy.random.SeedSequence(seed, spawn_key=crc32 of the keys)``: independent streams for
    different names, identical for the same (seed, name) on every machine.
    """
    key = tuple(zlib.crc32(str(k).encode()) for k in keys)
    return int(np.random.SeedSequence(int(seed), spawn_key=key).generate_state(1, np.uint32)[0])


class Seeds:
    """The master seed and a record of every seed derived from it (for the JSON)."""

    def __init__(self, seed: int):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise UsageError(f"--seed: expected an integer, found {seed!r}")
        self.master = int(seed)
        self.used: dict[str, int] = {}

    def __call__(self, *keys) -> int:
        name = "/".join(str(k) for k in keys)
        s = derive_seed(self.master, *keys)
        self.used[name] = s
        return s


@dataclass
class Outcome:
    """What ``compute`` returns: deterministic ``results``, wall ``timings``, figure ``series``."""

    results: dict
    timings: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def mean_se(x) -> dict:
    """Mean and standard error (std with ddof 1 over √n) of per-episode values."""
    x = np.asarray(x, dtype=float).reshape(-1)
    n = x.size
    std = float(x.std(ddof=1)) if n > 1 else 0.0
    return {"mean": float(x.mean()) if n else float("nan"), "stderr": std / math.sqrt(n) if n else float("nan"),
            "std": std, "n": int(n)}


def paired(x, y) -> dict:
    """mean ± stderr of x − y per episode (common random numbers make the pairing meaningful)."""
    return mean_se(np.asarray(x, float) - np.asarray(y, float))


def cumulative_curve(per_step) -> dict:
    """Mean and stderr over episodes of the running sum of a per-step array (E, steps[, P])."""
    a = np.asarray(per_step, dtype=float)
    a = a.reshape(a.shape[0], a.shape[1], -1).sum(axis=2)
    c = np.cumsum(a, axis=1)
    n = c.shape[0]
    se = c.std(axis=0, ddof=1) / math.sqrt(n) if n > 1 else np.zeros(c.shape[1])
    return {"mean": c.mean(axis=0).tolist(), "stderr": se.tolist()}


def _check_type(name: str, key: str, default, value):
    """``value`` for a parameter whose default is ``default``: same JSON type (an int for a float)."""
    kind = type(default)
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        value = float(value) if ok else value
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind)
    if not ok:
        raise UsageError(f"{name}: parameter {key} expects a {kind.__name__} like {json.dumps(default)}, "
                         f"found {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise UsageError(f"{name}: parameter {key} must be finite, found {value!r}")
    if key in POSITIVE_COUNTS and value < 1:
        raise UsageError(f"{name}: parameter {key} must be >= 1, found {value!r}")
    return value



@dataclass
class Experiment:
    """One experiment of the paper's Section 7.

    Parameters
    ----------
    name : str
        The ``apverify experiment NAME``.
    title : str
        One line.
    paper : str
        The paper's claim, in its words where possible, and the figure it comes from.
    sizes : dict
        ``{"tiny": {...}, "quick": {...}, "full": {...}}``: keyword parameters of ``compute``.
        ``full`` lists every key; the smaller sizes override some of them.
    compute : callable
        ``compute(params, seeds, log=None) -> Outcome``; ``seeds`` is a :class:`Seeds` (call it with a
        name to get that sub-run's seed), ``log`` an optional progress callback.
    plot : callable
        ``plot(outcome, params, fig)``; draws on the Figure.
    headline : callable
        ``headline(results, timings=None) -> list[str]``: the numbers a reader wants first.
    figsize : tuple
    """

    name: str
    title: str
    paper: str
    sizes: dict
    compute: Callable
    plot: Callable
    headline: Callable
    figsize: tuple = (10.0, 4.0)

    def params(self, size: str = "quick", overrides: dict | None = None) -> dict:
        """The parameters of ``size`` with ``overrides`` applied (unknown keys are a UsageError)."""
        if size not in SIZES:
            raise UsageError(f"--size: expected one of {', '.join(SIZES)}, found {size!r}")
        p = dict(self.sizes["full"])
        p.update(self.sizes.get(size, {}) if size != "full" else {})
        for key, value in (overrides or {}).items():
            key = key.replace("-", "_")
            if key not in p:
                raise UsageError(f"{self.name}: unknown parameter {key!r}; known: {', '.join(sorted(p))}")
            p[key] = _check_type(self.name, key, p[key], value)
        return p

    def run(self, out=None, *, size: str = "quick", seed: int = 0, overrides: dict | None = None,
            log: Callable[[str], None] | None = None) -> dict:
        """Compute, write ``NAME.json`` and ``NAME.png`` into ``out`` (when given), return the record.

        The record has the keys ``format``, ``experiment``, ``title``, ``paper``, ``size``,
        ``seed``, ``seeds`` (every derived seed by name), ``params``, ``results``, ``timings``
        (seconds; ``total_s`` included), ``series``, ``notes``, ``environment`` and, with ``out``,
        ``files``.
        """
        params = self.params(size, overrides)
        seeds = Seeds(seed)
        if log:
            log(f"experiment {self.name} ({size}, seed {seed}) ...")
        t0 = time.perf_counter()
        outcome = self.compute(params, seeds, log=log)
        total = time.perf_counter() - t0
        record = {
            "format": SCHEMA, "experiment": self.name, "title": self.title, "paper": self.paper,
            "size": size if not overrides else f"{size}+overrides", "seed": seeds.master,
            "seeds": dict(seeds.used), "params": params, "results": outcome.results,
            "timings": {**outcome.timings, "total_s": total}, "series": outcome.series,
            "notes": list(outcome.notes),
            "environment": {"apverify": __version__, "python": platform.python_version(),
                            "numpy": np.__version__, "machine": platform.machine()},
        }
        record = to_jsonable(record)
        fig = self.figure(outcome, params)
        if out is not None:
            out = Path(out)
            out.mkdir(parents=True, exist_ok=True)
            png, js = out / f"{self.name}.png", out / f"{self.name}.json"
            save_figure(fig, png, "--out", dpi=110)      # atomic: a full disk leaves no truncated file
            record["files"] = {"png": str(png), "json": str(js)}
            write_file(js, json.dumps(record, indent=1) + "\n", "--out")
        return record

    def figure(self, outcome: Outcome, params: dict) -> Figure:
        """The experiment's figure as an Agg-backed Figure."""
        fig = Figure(figsize=self.figsize, layout="constrained")
        FigureCanvasAgg(fig)
        self.plot(outcome, params, fig)
        return fig


# --------------------------------------------------------------------------- plots

def bar_panel(ax, groups, series: dict, *, ylabel: str, title: str = "", xlabel: str = "",
              log: bool = False) -> None:
    """Grouped bars with stderr whiskers: ``series = {label: [{"mean", "stderr"} per group]}``."""
    groups = [str(g) for g in groups]
    n = max(len(series), 1)
    width = 0.8 / n
    x = np.arange(len(groups))
    for i, (label, vals) in enumerate(series.items()):
        means = [v["mean"] if isinstance(v, dict) else v for v in vals]
        errs = [v.get("stderr", 0.0) if isinstance(v, dict) else 0.0 for v in vals]
        ax.bar(x + (i - (n - 1) / 2) * width, means, width, yerr=errs if any(errs) else None, capsize=3,
               label=label)
    ax.set_xticks(x, groups)
    ax.set_ylabel(ylabel)
    if xlabel:
        ax.set_xlabel(xlabel)
    if title:
        ax.set_title(title, fontsize=10)
    if log:
        ax.set_yscale("log")
    ax.legend(fontsize=8)


def curve_panel(ax, curves: dict, *, ylabel: str, xlabel: str = "time step", title: str = "",
                styles: dict | None = None) -> None:
    """Mean curves with ±stderr bands: ``curves = {label: {"mean": [...], "stderr": [...]}}``.

    ``styles`` maps a label to matplotlib keyword arguments (e.g. a dashed line for a curve that
    lies on top of another).
    """
    for label, c in curves.items():
        m, s = np.asarray(c["mean"]), np.asarray(c["stderr"])
        t = np.arange(1, m.size + 1)
        (line,) = ax.plot(t, m, label=label, **(styles or {}).get(label, {}))
        ax.fill_between(t, m - s, m + s, color=line.get_color(), alpha=0.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)


def fmt_ms(d: dict, digits: int = 2) -> str:
    """``"12.34 ± 0.56"`` from a mean/stderr dict."""
    return f"{d['mean']:.{digits}f} ± {d['stderr']:.{digits}f}"

