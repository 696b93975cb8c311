"""The ``wamopt`` command line.

Errors in the user's input end the command with one clear line on stderr and exit status
2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from wamopt.errors import WamoptError

__all__ = ["main"]


def _cmd_demo(args: argparse.Namespace) -> int:
    from wamopt.demo import format_summary, run_demo

    summary = run_demo(args.out, n=args.n, plot=not args.no_plot)
    print(format_summary(summary))
    print(f"results written to {args.out}/")
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 10:
        raise argparse.ArgumentTypeError(f"expected an integer >= 10, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wamopt",
        description="Multiresolution Laplacian trajectory replanning for robot arms.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="deform a helix with LTE, ARAP and the multiresolution method (paper Fig. 5)"
    )
    demo.add_argument("--out", default="results/demo", help="output folder (default: %(default)s)")
    demo.add_argument("--n", type=_positive_int, default=500, help="samples (default: %(default)s)")
    demo.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except WamoptError as exc:
        print(f"wamopt: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
