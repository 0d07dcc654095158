"""What every ``smartbeam`` command line shares: the one-line-error parser and the runner.

:mod:`smartbeam.cli` (the ``smartbeam`` command) and :mod:`smartbeam.sweep.cli` (``python -m
smartbeam.sweep.cli``) both build their parser from :class:`Parser` and run it with
:func:`run`, so errors read the same and exit with the same codes.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings

from .errors import ConfigError, SmartBeamError

__all__ = ["Parser", "run"]


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message):  # one line, exit 2
        sys.stderr.write(f"smartbeam: error: {message} (see `{self.prog} --help`)\n")
        raise SystemExit(2)


def run(parser: argparse.ArgumentParser, argv=None) -> int:
    """Parse ``argv`` and run the chosen subcommand (``args.func``); the exit code.

    0/the command's code on success, 2 for a :class:`~smartbeam.ConfigError` (one line, no
    traceback), 1 for another :class:`~smartbeam.SmartBeamError`, 130 when interrupted; no
    subcommand prints the help and returns 2.
    """
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    warnings.simplefilter("default")
    warnings.showwarning = _one_line_warning
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        sys.stderr.write(f"smartbeam: error: {e}\n")
        return 2
    except SmartBeamError as e:
        sys.stderr.write(f"smartbeam: error: {type(e).__name__}: {e}\n")
        return 1
    except KeyboardInterrupt:
        # the command has cleaned up (no partial output); an interrupt that lands during the
        # interpreter's shutdown (worker pools joining) must not turn exit code 130 into a
        # death by SIGINT: from here on, Ctrl-C exits at once with 130
        signal.signal(signal.SIGINT, _exit_interrupted)
        sys.stderr.write("smartbeam: interrupted\n")
        return 130


def _exit_interrupted(signum, frame):
    sys.stderr.flush()
    os._exit(130)


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    sys.stderr.write(f"smartbeam: warning: {message}\n")
