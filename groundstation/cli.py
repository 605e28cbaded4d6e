"""``groundstation`` command line: one sub-command per module in :mod:`groundstation.commands`.

Each command module exposes ``register(subparsers)`` which adds its parser and sets
``func(args) -> int``. Errors of the project's hierarchy become one clear line and
exit status 2; nothing else is caught, so a bug still shows its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import warnings
from collections.abc import Sequence

from groundstation import VERSION
from groundstation.errors import GroundStationError

COMMANDS = ("plan", "detect", "sim", "serve", "demo", "replay")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="groundstation",
        description="Ground station for oil-spill response with a UAV and an ASV.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("--version", action="version", version=f"groundstation {VERSION}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"groundstation.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"groundstation.commands.{name}":
                continue
            raise
        module.register(sub)
    return parser


def _warning_line(message: warnings.WarningMessage | Warning | str, category: type[Warning], *_: object, **__: object) -> None:
    print(f"warning: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    warnings.showwarning = _warning_line  # type: ignore[assignment]
    try:
        return int(args.func(args) or 0)
    except GroundStationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
