"""The `dcw` command line: discovers the subcommands in `dem_cases.commands` and maps errors to exit codes.

Exit codes: 0 success; 2 bad input (any project ``*InputError``, a missing file, malformed TOML);
1 a failed run (any project ``*RunError``). A user's mistake prints one line ``error: ...`` on
stderr, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import warnings

from coarse.errors import CoarseInputError, CoarseRunError
from continuum.errors import ContinuumInputError, ContinuumRunError
from dem_cases import commands
from dem_cases.errors import DemInputError, DemRunError
from reports.errors import ReportInputError, ReportRunError

EXIT_OK = 0
EXIT_FAILED_RUN = 1
EXIT_BAD_INPUT = 2

INPUT_ERRORS = (DemInputError, CoarseInputError, ContinuumInputError, ReportInputError,
                FileNotFoundError, IsADirectoryError, PermissionError, NotADirectoryError)
RUN_ERRORS = (DemRunError, CoarseRunError, ContinuumRunError, ReportRunError)


def _command_modules():
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        if not info.name.startswith("_"):
            yield importlib.import_module(f"{commands.__name__}.{info.name}")


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error on one line with exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="dcw",
        description="Discrete-to-continuum granular-flow workbench: LIGGGHTS DEM against the "
                    "continuum models of Blackmore, Samulyak & Rosato (1999). SI units throughout.",
        epilog="Exit codes: 0 ok, 1 a run failed, 2 bad input.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _command_modules():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None:
        text = f"{exc.strerror or type(exc).__name__}: {exc.filename}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        with warnings.catch_warnings():
            # Overflow/invalid-value warnings of numpy on extreme input would spill lines before the
            # one-line answer; the numbers they concern are checked (finite, in range) where it matters.
            warnings.simplefilter("ignore", RuntimeWarning)
            return int(args._run(args) or 0)
    except INPUT_ERRORS as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RUN_ERRORS as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        if getattr(exc, "exit_immediately", False):  # a library left in a state that crashes its finalisers
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(EXIT_FAILED_RUN)
        return EXIT_FAILED_RUN
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
