"""The `dcw` command line: discovers the subcommands in `dem_cases.commands` and maps errors to exit codes.

Exit codes: 0 success; 2 bad input (any project ``*InputError``, a missing file, malformed TOML);
1 a failed run (any project ``*RunError``); 128 + the signal's number when interrupted (130 Ctrl-C,
143 SIGTERM, 129 SIGHUP). A user's mistake prints one line ``error: ...`` on stderr, never a
traceback.

SIGTERM and SIGHUP are handled as Ctrl-C (SIGINT) is: they raise :class:`dem_cases.errors.Terminated`,
a ``KeyboardInterrupt``, so a run records itself failed (``status.json``, ``FAILED``), removes its
temporaries and stops its LIGGGHTS, whichever of the three stopped it.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import logging
import os
import pkgutil
import signal
import sys
import warnings
from importlib.metadata import PackageNotFoundError, version

from coarse.errors import CoarseInputError, CoarseRunError
from continuum.errors import ContinuumInputError, ContinuumRunError
from dem_cases import commands
from dem_cases.errors import DemInputError, DemRunError, Terminated
from reports.errors import ReportInputError, ReportRunError

EXIT_OK = 0
EXIT_FAILED_RUN = 1
EXIT_BAD_INPUT = 2

INPUT_ERRORS = (DemInputError, CoarseInputError, ContinuumInputError, ReportInputError,
                FileNotFoundError, IsADirectoryError, PermissionError, NotADirectoryError)
RUN_ERRORS = (DemRunError, CoarseRunError, ContinuumRunError, ReportRunError)


def _command_names() -> list[str]:
    """Subcommand names: the modules of `dem_cases.commands` (each module's NAME is its file name)."""
    return sorted(i.name for i in pkgutil.iter_modules(commands.__path__) if not i.name.startswith("_"))


def _command_modules(names: list[str] | None = None):
    # Start-up time: a command module imports what it needs (numpy, numba, h5py, scipy: ~2 s for all
    # seven), so `dcw cg ...` imports the cg module only; the listing (`dcw --help`, an unknown command)
    # imports them all.
    for name in (_command_names() if names is None else names):
        yield importlib.import_module(f"{commands.__name__}.{name}")


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error on one line with exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {message}\n")


def _version() -> str:
    try:
        return f"dcw {version('dcw')}"
    except PackageNotFoundError:  # running from a source tree that was not installed
        return "dcw (not installed)"


def build_parser(names: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or of the subcommands ``names`` only (the others are not imported)."""
    parser = _Parser(
        prog="dcw",
        description="Discrete-to-continuum granular-flow workbench: LIGGGHTS DEM against the "
                    "continuum models of Blackmore, Samulyak & Rosato (1999). SI units throughout.",
        epilog="Exit codes: 0 ok, 1 a run failed, 2 bad input.",
    )
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _command_modules(names):
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None:
        text = f"{exc.strerror or type(exc).__name__}: {_short(os.fsdecode(exc.filename))}"
        if exc.errno == errno.ENAMETOOLONG:
            longest = max(len(os.fsencode(part)) for part in os.fsdecode(exc.filename).split(os.sep))
            text += (f" (a name of {longest} bytes in it; this file system allows {_name_max()}); choose a "
                     f"shorter name")
    else:
        text = str(exc) or type(exc).__name__
    # a value echoed back may be 100 000 characters long: each word is cut to its ends
    return " ".join(_short(word) for word in text.split())


def _short(name: str, keep: int = 60) -> str:
    """``name`` cut to its first and last characters when long (a 5000-character path is no message)."""
    return name if len(name) <= 2 * keep else f"{name[:keep]}...{name[-keep:]}"


def _name_max() -> int:
    try:
        return os.pathconf(".", "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _compile_notice():
    """On a terminal, say so when the coarse-graining loops are being compiled (numba, the first run
    after an install or a code change: tens of seconds; later runs load them from numba's cache).
    Only on a terminal: piped or redirected stderr keeps its one line per error."""
    if not sys.stderr.isatty():
        return
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("dcw: %(message)s"))
    log = logging.getLogger("coarse.compile")
    log.addHandler(handler)
    log.setLevel(logging.INFO)


#: Signals handled as Ctrl-C (SIGINT, which Python turns into KeyboardInterrupt itself).
TERMINATING = (signal.SIGTERM, signal.SIGHUP)


def _raise_terminated(signum, frame):
    raise Terminated(signum)


@contextlib.contextmanager
def _terminating_as_interrupts():
    """While the block runs, SIGTERM and SIGHUP raise :class:`Terminated`; a signal that was ignored
    when the command started (``nohup``) stays ignored, and the handlers before are restored after."""
    previous = {}
    for sig in TERMINATING:
        if signal.getsignal(sig) == signal.SIG_DFL:
            previous[sig] = signal.signal(sig, _raise_terminated)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--version"]:
        names = []
    else:
        names = argv[:1] if argv and argv[0] in _command_names() else None
    parser = build_parser(names)
    args = parser.parse_args(argv)
    _compile_notice()
    if not getattr(args, "_run", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        with warnings.catch_warnings(), _terminating_as_interrupts():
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
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
        print("error: interrupted" + (f" by {signal.Signals(signum).name}" if signum != signal.SIGINT else ""),
              file=sys.stderr)
        return 128 + signum
    except BrokenPipeError:  # the reader of stdout has gone (`dcw kernel paper | head -3`): end quietly
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except OSError as exc:  # what the file system refused and no check foresaw: said in one line
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT if exc.errno == errno.ENAMETOOLONG else EXIT_FAILED_RUN


#: A broken pipe ends the command as SIGPIPE ends other Unix tools (128 + 13), without a traceback.
EXIT_BROKEN_PIPE = 141


def _quiet_stdout():
    """Point stdout at /dev/null: the interpreter's final flush of the closed pipe would fail again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
