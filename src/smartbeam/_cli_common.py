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
import threading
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
    traceback), 1 for another :class:`~smartbeam.SmartBeamError`, 130 when interrupted
    (Ctrl-C), 143 when terminated (SIGTERM: the same clean-up as Ctrl-C, so that no worker
    process outlives the command and no partial output folder is left); no subcommand
    prints the usage on stderr and returns 2.
    """
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_usage(sys.stderr)
        sys.stderr.write(f"smartbeam: error: a command is required (see `{parser.prog} "
                         "--help`)\n")
        return 2
    warnings.simplefilter("default")
    warnings.showwarning = _one_line_warning
    previous, interrupted = _on_sigterm(_raise_terminated), False
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        sys.stderr.write(f"smartbeam: error: {e}\n")
        return 2
    except SmartBeamError as e:
        sys.stderr.write(f"smartbeam: error: {type(e).__name__}: {e}\n")
        return 1
    except KeyboardInterrupt as e:
        # the command has cleaned up (no partial output); an interrupt that lands during the
        # interpreter's shutdown (worker pools joining) must not turn the exit code into a
        # death by the signal: from here on, Ctrl-C or SIGTERM exits at once with the code
        code, interrupted = (143 if isinstance(e, Terminated) else 130), True
        signal.signal(signal.SIGINT, _exit_now(code))
        _on_sigterm(_exit_now(code))
        sys.stderr.write("smartbeam: terminated\n" if code == 143 else "smartbeam: interrupted\n")
        return code
    finally:
        if previous is not None and not interrupted:
            _on_sigterm(previous)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread as Ctrl-C would be (the same clean-up)."""


def _raise_terminated(signum, frame):
    raise Terminated()


def _on_sigterm(handler):
    """Install a SIGTERM handler (main thread only: elsewhere Python refuses); the previous
    one, or None when not installed."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGTERM, handler)


def _exit_now(code: int):
    """A signal handler that exits at once with ``code`` (during the shutdown)."""
    def handler(signum, frame):
        sys.stderr.flush()
        os._exit(code)
    return handler


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    sys.stderr.write(f"smartbeam: warning: {message}\n")
