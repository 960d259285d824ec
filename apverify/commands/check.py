"""``apverify check CLAIM MODEL``: run one claim check; exit 1 on a violation."""

from __future__ import annotations

import argparse
import json
import sys

from apverify.commands import add_json_flag, add_model_argument, check_finite_options, emit, load_cli_model
from apverify.errors import UsageError
from apverify.policy import with_user_policy
from apverify.registry import load_claim  # noqa: F401  (kept importable from here)

NAME = "check"
HELP = ("check one claim of the paper (or one diagnostic about it) on a model "
        "(exit 0 holds/vacuous/inconclusive, 1 violated)")


class _ListClaims(argparse.Action):
    """``--list``: print the registered claims with their titles and exit 0."""

    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        from apverify import registry
        from apverify.claims import source_of

        for cid in registry.available("check"):
            obj = registry.get("check", cid)
            title = getattr(obj, "title", "") or getattr(obj, "reference", "")
            sys.stdout.write(f"{cid:22s} {source_of(cid):10s} {title}\n")
        parser.exit(0)


class _ListOptions(argparse.Action):
    """``--options CLAIM``: print the options the check declares (name, range, meaning) and exit 0."""

    def __call__(self, parser, namespace, values, option_string=None):
        from apverify.cli import EXIT_USAGE

        try:
            claim = load_claim(values)
        except UsageError as exc:
            parser.exit(EXIT_USAGE, f"apverify: error: {exc}\n")
        for _, opt in sorted(type(claim).option_specs().items()):
            sys.stdout.write(opt.describe().rstrip() + "\n")
        parser.exit(0)


def configure(parser) -> None:
    parser.add_argument("--list", action=_ListClaims,
                        help="list the registered checks (id, source: paper or diagnostic, title) and exit")
    parser.add_argument("--options", action=_ListOptions, metavar="CLAIM", default=argparse.SUPPRESS,
                        help="list the -o options of CLAIM (name, range, meaning) and exit")
    parser.add_argument("claim", metavar="CLAIM", help="claim id, e.g. thm1-rho-to-ir (see --list)")
    add_model_argument(parser)
    parser.add_argument("--horizon", type=int, default=2, help="check t = 1..H (default 2)")
    from apverify.commands import seed as seed_type  # >= 0: numpy refuses negative seeds
    parser.add_argument("--seed", type=seed_type, default=0, help="seed for sampled beliefs and policies")
    parser.add_argument("--option", "-o", action="append", default=[], metavar="KEY=VALUE",
                        help="claim-specific option (repeatable); values are parsed as JSON when possible")
    parser.add_argument("--save-witness", metavar="FILE",
                        help="write the instance of a failed conclusion as an apverify/model@1 file")
    parser.add_argument("--budget-seconds", type=float, default=None, metavar="S",
                        help="time budget of a check decided on certified value bounds (-o method=bounds|auto; "
                             "default 120); the verdict rests on the intervals completed within it")
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    add_json_flag(parser)


def _accepts(fn, name: str) -> bool:
    import inspect

    return name in inspect.signature(fn).parameters


def parse_options(items: list[str]) -> dict:
    """``["tol=1e-9", "exact=true"]`` → ``{"tol": 1e-9, "exact": True}`` (:mod:`apverify.keyvalue`)."""
    from apverify.keyvalue import parse_assignments

    return parse_assignments(items, "--option")


def run(args) -> int:
    if args.horizon < 1:
        raise UsageError(f"--horizon: expected >= 1, found {args.horizon}")
    if args.save_witness:                  # before the check, not when a witness is found
        from pathlib import Path

        from apverify.commands import output_file
        from apverify.io import MODEL_SUFFIXES

        output_file(args.save_witness, "--save-witness")
        if Path(args.save_witness).suffix.lower() not in MODEL_SUFFIXES:
            raise UsageError(f"--save-witness {args.save_witness}: expected a .json, .pomdp or .pomdpx file name")
    claim = load_claim(args.claim)
    from apverify import resources

    options = check_finite_options(parse_options(args.option))
    # every -o key and value against the check's declared options, before any work (issue 26)
    type(claim).validate_options({k: v for k, v in options.items() if k != "policy"}, command_line=True)
    model = load_cli_model(args.model, enumerates=True)
    bounded = _accepts(claim.check, "method") and options.get("method", "auto") in ("bounds", "auto")
    if not bounded:                       # a bounded check sizes its own work (proofs_checks._bounded)
        resources.check_request(model, args.horizon)
    if _accepts(claim.check, "budget_seconds"):
        if args.budget_seconds is not None:
            if not args.budget_seconds > 0:
                raise UsageError(f"--budget-seconds: expected a number > 0, found {args.budget_seconds:g}")
            options.setdefault("budget_seconds", args.budget_seconds)
        left = resources.seconds_left()
        if left is not None and bounded:   # anytime: --max-seconds caps the bounds' budget (default 120 s)
            options["budget_seconds"] = max(min(options.get("budget_seconds") or 120.0, 0.9 * left), 1e-3)
        options.setdefault("quiet", bool(args.quiet or getattr(args, "json", False)))
    elif args.budget_seconds is not None:
        raise UsageError(f"--budget-seconds: {args.claim} has no bounds method (it decides on the exhaustive tree)")
    if "policy" in options:            # one loader for value and check (apverify.user_policy)
        from apverify.user_policy import load_user_policy

        if not isinstance(options["policy"], str):
            raise UsageError(f"-o policy: expected an alpha-vector file or 'module:attr', found "
                             f"{json.dumps(options['policy'])[:60]}")
        try:
            options = with_user_policy(options, claim.check, load=lambda spec: load_user_policy(spec, model, "-o policy"))
        except ValueError as exc:
            raise UsageError(f"{args.claim}: {exc}") from None
    try:
        result = claim.check(model, horizon=args.horizon, seed=args.seed, **options)
    except TypeError as exc:
        if "unexpected keyword" in str(exc):
            raise UsageError(f"{args.claim}: {exc}") from None
        raise
    if args.save_witness and result.conclusion is False:
        from apverify.io import save_model

        save_model(model, args.save_witness)
        result.witness = dict(result.witness or {}, model_file=args.save_witness,
                              replay=f"apverify check {args.claim} {args.save_witness} --horizon {args.horizon} --seed {args.seed}"
                              + "".join(f" -o {o}" for o in args.option))
        sys.stderr.write(f"witness model written to {args.save_witness}\n")
    emit(args, result.to_json(), result.summary())
    if (result.figures or {}).get("bounds", {}).get("interrupted"):
        sys.stderr.write("apverify: interrupted; the verdict above rests on the intervals completed before it\n")
        return 130
    return result.exit_code
