"""``apverify convert IN OUT``: between ``.pomdp``, apverify JSON and generator specs."""

from __future__ import annotations

from pathlib import Path

from apverify.commands import add_json_flag, emit
from apverify.io import load_model, save_model

NAME = "convert"
HELP = "convert a model between formats, chosen by file extension (.pomdp, .json)"


def configure(parser) -> None:
    parser.add_argument("input", metavar="IN", help="model file or generator spec")
    parser.add_argument("output", metavar="OUT", help="output file (.pomdp or .json)")
    parser.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    add_json_flag(parser)


def run(args) -> int:
    from apverify.errors import UsageError

    out = Path(args.output)
    if out.exists() and not args.force:
        raise UsageError(f"{out} exists; pass --force to overwrite")
    model = load_model(args.input)
    save_model(model, out)
    emit(args, {"input": args.input, "output": str(out)}, f"wrote {out}")
    return 0
