"""``apverify convert IN OUT``: between ``.pomdp``, apverify JSON and generator specs."""

from __future__ import annotations

from apverify.commands import add_json_flag, add_output_argument, emit, output_path
from apverify.io import load_model, save_model

NAME = "convert"
HELP = "convert a model between formats, chosen by file extension (.pomdp, .json)"


def configure(parser) -> None:
    parser.add_argument("input", metavar="IN", help="model file or generator spec")
    add_output_argument(parser)
    add_json_flag(parser)


def run(args) -> int:
    out = output_path(args)
    model = load_model(args.input)
    save_model(model, out)
    emit(args, {"input": args.input, "output": str(out)}, f"wrote {out}")
    return 0
