"""The ``pdr`` command line: a thin layer over the library.

Each subcommand lives in ``pdr/commands/<name>.py`` and exposes ``HELP``
(one line), ``add_arguments(parser)`` and ``run(args) -> int``; those modules
import the heavy stages inside ``run`` so that ``pdr --help`` stays fast.

Exit codes: 0 ok, 2 bad input or usage (one line on stderr naming the file and
what is wrong), 1 internal error (one line; ``PDR_DEBUG=1`` shows the traceback).
A command over many recordings (``evaluate``, ``profile``) does every one it can,
then lists the others (``error: FILE: reason``, one line each) and exits 2 (1 when
one of them was an internal error). Warnings (a reader's repairs, a compass ignored,
a refused calibration) are ``warning: FILE: ...`` lines on stderr. No command writes
over one of its inputs (``pdr.commands._common.check_outputs``).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys
import traceback
from collections.abc import Sequence

from pdr import notices
from pdr.errors import PdrInputError
from pdr.safe_text import printable

__all__ = ["main", "COMMANDS"]

#: Subcommands in the order ``pdr --help`` lists them.
COMMANDS: tuple[str, ...] = (
    "demo",
    "track",
    "info",
    "map",
    "calibrate",
    "profile",
    "evaluate",
    "study",
    "simulate",
    "stream",
    "replay",
    "serve",
)


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so main() owns the exit code."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    pass


def _available() -> list[str]:
    return [c for c in COMMANDS if importlib.util.find_spec(f"pdr.commands.{c}") is not None]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every installed subcommand."""
    from pdr import __version__

    parser = _Parser(prog="pdr", description="Smartphone pedestrian dead reckoning indoors.")
    parser.add_argument("--version", action="version", version=f"pdr {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in _available():
        mod = importlib.import_module(f"pdr.commands.{name}")
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(run_command=mod.run)
    return parser


#: said on a terminal as the heading step compiles (a cold cache: the first run after an install)
COMPILE_NOTICE = "pdr: compiling the heading step (15-30 s, the first run after an install); later runs load it from the cache"


def _say_compiling() -> None:
    """:data:`COMPILE_NOTICE` on stderr when it is a terminal (the wait explained; nothing in a pipe or a log)."""
    try:
        if sys.stderr is not None and sys.stderr.isatty():
            print(COMPILE_NOTICE, file=sys.stderr, flush=True)
    except (OSError, ValueError):  # a closed or detached stderr: nothing to tell
        pass


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 2 bad input, 1 internal error)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as e:  # --help / --version
            return int(e.code or 0)
        args._argv = argv  # the exact command, for reports that quote it (pdr study)
        if _say_compiling not in notices.first_compile:
            notices.first_compile.append(_say_compiling)
        if getattr(args, "run_command", None) is None:
            parser.print_help()
            print("error: pdr: expected a COMMAND (see the list above), found none", file=sys.stderr)
            return 2
        return int(args.run_command(args) or 0)
    except _UsageError as e:
        print(f"error: {printable(e)}", file=sys.stderr)
        return 2
    except PdrInputError as e:
        print(f"error: {printable(e)}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except OSError as e:  # missing file, a folder for a file, no permission, disk full...
        where = e.filename or "output"
        print(f"error: {printable(where)}: {printable(e.strerror or e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except Exception as e:  # noqa: BLE001 - the one place that turns bugs into exit 1
        if os.environ.get("PDR_DEBUG"):
            traceback.print_exc()
        print(f"internal error: {type(e).__name__}: {printable(e)} (set PDR_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1
