"""``smartbeam sweep SWEEP.toml [-o OUT] [--scheduler ADDRESS | --workers N] [--restart]``.

:func:`add_sweep_parser` adds the subcommand to the ``smartbeam`` parser; ``python -m
smartbeam.sweep.cli sweep ...`` runs it on its own. Exit codes: 0 every point recorded (some
may have failed: see ``status`` in the results), 1 points missing (lost or timed out; re-run to
resume), 2 bad input, 130 interrupted (re-run to resume).
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from .._cli_common import Parser, run
from ..errors import ConfigError

__all__ = ["add_sweep_parser", "main"]


def default_output(sweep_file) -> Path:
    """``<file stem>-results`` in the current directory."""
    return Path(f"{Path(sweep_file).stem}-results")


@contextlib.contextmanager
def _connect(address: str):
    from dask.distributed import Client

    try:
        client = Client(address, timeout=15)
    except (OSError, TimeoutError) as e:
        raise ConfigError("--scheduler", address, f"cannot connect ({type(e).__name__}: {e}); "
                          "is `dask scheduler` running there?") from None
    try:
        yield client
    finally:
        client.close()


def _check_output(out: Path) -> None:
    """The sweep's folder (new, or an earlier run's to resume) can be created and written."""
    from ..io.atomic import check_parent

    if out.exists() and not out.is_dir():
        raise ConfigError("-o", str(out), "exists and is not a folder")
    check_parent(out)
    try:
        out.mkdir(exist_ok=True)
    except OSError as e:
        raise ConfigError("-o", str(out), f"cannot create it: {e.strerror or e}") from None


def _cmd_sweep(args) -> int:
    if args.scheduler is not None and "://" not in args.scheduler:
        raise ConfigError("--scheduler", args.scheduler, "must be a scheduler address such "
                          "as tcp://HOST:8786")
    if args.workers is not None and args.workers < 0:
        raise ConfigError("--workers", args.workers, "must be an integer >= 0 (0: serial)")
    # here, not at the top: `smartbeam --help` (and `smartbeam run`'s start) stays light
    from .run import run_sweep
    from .spec import load_sweep

    spec = load_sweep(args.sweep)
    out = Path(args.output) if args.output else default_output(args.sweep)
    _check_output(out)
    where = (f"scheduler {args.scheduler}" if args.scheduler else "this process"
             if args.workers == 0 else f"a local cluster of {args.workers or 'all'} workers")
    if not args.quiet:
        sys.stderr.write(f"smartbeam sweep: {spec.n_points} points of {args.sweep} on {where} "
                         f"-> {out}/\n")
    with _connect(args.scheduler) if args.scheduler else contextlib.nullcontext() as client:
        try:
            ds = run_sweep(spec, client, out=out, workers=args.workers, restart=args.restart,
                           retry_failed=args.retry_failed, progress=not args.quiet)
        except KeyboardInterrupt:
            sys.stderr.write(f"smartbeam sweep: interrupted; {out}/ keeps the finished points, "
                             "re-run the same command to resume\n")
            raise
    a = ds.attrs
    print(f"{a['n_points']} points: {a['n_ok']} ok, {a['n_failed']} failed, "
          f"{a['n_missing']} missing -> {out / 'results.nc'}, {out / 'results.csv'}")
    return 0 if a["n_missing"] == 0 else 1


def add_sweep_parser(subparsers):
    """Add ``sweep`` to the ``smartbeam`` subcommands (``subparsers`` of argparse)."""
    s = subparsers.add_parser(
        "sweep", help="run many studies (a sweep file) on Dask, resumable",
        description="Run every point of a sweep file (a study file plus a [sweep] table) on "
                    "a local Dask cluster or on a running Dask scheduler. Finished points are "
                    "kept in OUT; re-running the same command resumes.")
    s.add_argument("sweep", metavar="SWEEP.toml", help="sweep file")
    s.add_argument("-o", "--output", metavar="OUT",
                   help="output directory (default: <SWEEP stem>-results)")
    where = s.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="address of a running Dask scheduler (`dask scheduler`)")
    where.add_argument("--workers", type=int, metavar="N",
                       help="size of the local cluster (default: one per core; 0: run the "
                            "points one after the other in this process)")
    s.add_argument("--restart", action="store_true",
                   help="discard the results in OUT (also needed when the sweep file changed)")
    s.add_argument("--retry-failed", action="store_true",
                   help="run the points recorded as failed again")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_sweep)
    return s


def main(argv=None) -> int:
    """``python -m smartbeam.sweep.cli sweep ...`` (same behaviour as ``smartbeam sweep``)."""
    parser = Parser(prog="smartbeam", description="Robust vibration control of smart beams.")
    add_sweep_parser(parser.add_subparsers(dest="command", parser_class=Parser))
    return run(parser, argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
