"""``apverify experiment NAME --out DIR``: reproduce one experiment of the paper's Section 7.

The experiments are found through the registry group ``apverify.experiments`` (the
distribution's live in ``proofs_checks.experiments``; a user's package can add its own). An
experiment object has ``name``, ``title``, ``paper`` (the claim), ``sizes`` and
``run(out, size=, seed=, overrides=, log=) -> record``, and ``headline(results, timings)``.

Each run writes ``DIR/NAME.png`` (the figure), ``DIR/report.html`` (every experiment of DIR, figures
inline) and ``DIR/NAME.json`` (schema
``apverify/experiment@1``: the seed and every derived seed, the parameters, the results —
means with standard errors — and the timings). ``--quick`` is a size that runs in under a
minute; the default is the full size. ``apverify experiment --list`` (or ``apverify experiment
list``) lists the experiments; ``apverify experiment all --quick --out DIR`` runs every one.
"""

from __future__ import annotations

import json
from pathlib import Path

from apverify import registry
from apverify.commands import add_json_flag, check_finite_options, emit, output_directory, progress
from apverify.conventions import EXPERIMENT_SIZES, POSITIVE_COUNTS
from apverify.keyvalue import parse_assignments
from apverify.errors import UsageError

NAME = "experiment"
HELP = "reproduce an experiment of the paper's Section 7: figure (PNG) and numbers (JSON)"

SIZES = EXPERIMENT_SIZES       # (apverify.conventions; kept under this name for the command's users)


def configure(parser) -> None:
    parser.add_argument("name", nargs="?", metavar="NAME",
                        help="an experiment (see --list), 'list', or 'all'")
    parser.add_argument("--list", action="store_true", help="list the experiments and exit")
    parser.add_argument("--quick", action="store_true", help="the quick size (under a minute)")
    parser.add_argument("--size", choices=SIZES, default=None,
                        help="tiny (tests), quick (= --quick) or full (default)")
    from apverify.commands import seed as seed_type  # >= 0: numpy refuses negative seeds
    parser.add_argument("--seed", type=seed_type, default=0, help="master seed (default 0)")
    parser.add_argument("--out", metavar="DIR", help="output directory for NAME.png and NAME.json")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                        help="override a parameter of the size (repeatable; JSON values, e.g. episodes=20 "
                             "or grid=[[5,2]])")
    add_json_flag(parser)


def _overrides(items) -> dict:
    return check_finite_options(parse_assignments(items, "--param", positive=POSITIVE_COUNTS), "--param")


def _write_html(out) -> None:
    """``DIR/report.html``: every experiment record of ``DIR`` (this run's and earlier ones), with its
    headline and figure inline (:func:`apverify.report_html.experiment_html`), written atomically."""
    from apverify.formats import write_file
    from apverify.report_html import experiment_html

    entries = []
    for path in sorted(Path(out).glob("*.json")):
        try:
            rec = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if not isinstance(rec, dict) or not str(rec.get("format", "")).startswith("apverify/experiment@"):
            continue
        try:
            exp = registry.get("experiment", rec["experiment"])
            headline = list(exp.headline(rec["results"], rec["timings"]))
        except Exception:  # noqa: BLE001 - an experiment no longer installed still gets its section
            headline = []
        png = Path(out) / Path((rec.get("files") or {}).get("png", "")).name
        entries.append({"record": rec, "headline": headline, "png": png.read_bytes() if png.is_file() else None})
    write_file(Path(out) / "report.html", experiment_html(entries), "--out")


def _list(args) -> int:
    names = registry.available("experiment")
    rows = []
    for n in names:
        e = registry.get("experiment", n)
        rows.append({"name": n, "title": getattr(e, "title", ""), "paper": getattr(e, "paper", "")})
    width = max((len(n) for n in names), default=0)
    text = "\n".join(f"{r['name']:<{width}}  {r['title']}" for r in rows) or "no experiments installed"
    emit(args, {"experiments": rows}, text)
    return 0


def _size(args) -> str:
    if args.quick and args.size not in (None, "quick"):
        raise UsageError(f"--quick and --size {args.size} contradict each other")
    return "quick" if args.quick else (args.size or "full")


def run(args) -> int:
    if args.list or args.name == "list":
        return _list(args)
    if not args.name:
        raise UsageError("experiment: give an experiment NAME (see 'apverify experiment --list')")
    if args.name != "all" and args.name not in registry.available("experiment"):
        registry.get("experiment", args.name)   # an unknown name is the first thing to report
    if not args.out:
        raise UsageError("--out DIR is required (the figure and the JSON are written there)")
    output_directory(args.out)
    size = _size(args)
    overrides = _overrides(args.param)
    names = registry.available("experiment") if args.name == "all" else [args.name]
    experiments = [(n, registry.get("experiment", n)) for n in names]   # unknown names fail first
    records = []
    for n, exp in experiments:
        rec = exp.run(args.out, size=size, seed=args.seed, overrides=overrides or None, log=progress)
        progress(f"{n}: {rec['timings']['total_s']:.1f} s -> {rec['files']['png']}, {rec['files']['json']}")
        records.append(rec)
    _write_html(args.out)
    if args.json:
        emit(args, records[0] if len(records) == 1 else {"experiments": records}, "")
        return 0
    lines = []
    for (n, exp), rec in zip(experiments, records):
        lines.append(f"{n} ({rec['size']}, seed {rec['seed']}, {rec['timings']['total_s']:.1f} s)")
        lines += [f"  {line}" for line in exp.headline(rec["results"], rec["timings"])]
        lines.append(f"  files: {rec['files']['png']}, {rec['files']['json']}")
    lines.append(f"report: {Path(args.out) / 'report.html'}")
    emit(args, {}, "\n".join(lines))
    return 0
