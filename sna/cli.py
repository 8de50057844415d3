"""The command line: ``sna run | validate | schema | aircraft | plot | inspect | campaign``.

Thin shell: parses arguments, calls the library, maps errors to exit codes
(0 done, 1 internal error, 2 bad input) and one-line messages (``--debug`` for tracebacks).
"""

from __future__ import annotations

import argparse
import logging
import sys

from sna import __version__
from sna.errors import InputError

__all__ = ["main"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sna", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"sna {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.handler(args) or EXIT_OK)
    except InputError as error:
        if args.debug:
            raise
        print(f"sna: error: {error}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        return 130
    except Exception as error:  # an internal error: one line unless --debug
        if args.debug:
            raise
        print(f"sna: internal error: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_INTERNAL
