"""The ``kneeopt`` command line: parses, calls, reports. No science here.

Each capability registers its sub-commands from a module in
:mod:`kneeopt.commands`; every :class:`~kneeopt.errors.KneeoptError` becomes one
line on stderr and exit status 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .errors import KneeoptError

#: modules in ``kneeopt.commands`` that define ``register(subparsers)``
COMMAND_MODULES = ["sweep", "measure", "show", "solve"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="kneeopt",
        description="Closed-loop kinematic models of the human knee: motion, fits, measurement, views.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"kneeopt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"kneeopt.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KneeoptError as exc:
        message = " ".join(str(exc).split())  # one line, whatever a library put in the message
        print(f"kneeopt {args.command}: error: {message}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"kneeopt {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
