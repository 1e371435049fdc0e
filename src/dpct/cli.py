"""The ``dpct`` command line (DESIGN §6)."""

from __future__ import annotations

import argparse
import sys
import traceback

from dpct import __version__
from dpct.errors import DpctError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dpct",
        description="Plan how a robot arm catches and tracks a part on a conveyor belt.",
    )
    parser.add_argument("--version", action="version", version=f"dpct {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return its exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return args.run(args)
    except DpctError as e:
        if args.debug:
            traceback.print_exc()
        print(f"dpct: error: {e}", file=sys.stderr)
        return e.exit_code
    except Exception as e:  # a bug: say so plainly
        if args.debug:
            traceback.print_exc()
        print(
            f"dpct: error: internal error: {type(e).__name__}: {e} (a bug; rerun with --debug "
            "and report it)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
