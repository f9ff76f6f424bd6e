"""The ``kneeopt`` command line: parses, calls, reports. No science here.

Each capability registers its sub-commands from a module in
:mod:`kneeopt.commands`; every :class:`~kneeopt.errors.KneeoptError` becomes one
line on stderr and exit status 1.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from typing import Protocol, TextIO

from .errors import KneeoptError

#: modules in ``kneeopt.commands`` that define ``register(subparsers)``
COMMAND_MODULES = ["sweep", "measure", "show", "solve", "zoo", "osim", "markers", "mirror"]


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


class ShowWarning(Protocol):
    """The signature of ``warnings.showwarning``."""

    def __call__(self, message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: TextIO | None = None, line: str | None = None) -> None: ...


def _warning_printer(command: str) -> ShowWarning:
    """``warnings.showwarning`` that prints kneeopt's own warnings as one line each, each once."""
    seen: set[str] = set()
    default = warnings.showwarning

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int, file: TextIO | None = None,
             line: str | None = None) -> None:
        if not category.__module__.startswith("kneeopt"):
            default(message, category, filename, lineno, file, line)
            return
        text = f"kneeopt {command}: warning: {message}"
        if text not in seen:
            seen.add(text)
            print(text, file=sys.stderr)

    return show


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _warning_printer(args.command)
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    try:
        return int(args.func(args) or 0)
    except KneeoptError as exc:
        _close_progress_bars()
        message = " ".join(str(exc).split())  # one line, whatever a library put in the message
        print(f"kneeopt {args.command}: error: {message}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        _close_progress_bars()
        print(f"kneeopt {args.command}: interrupted", file=sys.stderr)
        return 130


def _close_progress_bars() -> None:
    """End any progress bar still drawn (on stderr) so that the error line starts a line of its own."""
    tqdm = sys.modules.get("tqdm")
    if tqdm is None:
        return
    for bar in list(getattr(tqdm.tqdm, "_instances", ())):
        bar.close()
    sys.stderr.flush()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
