"""The ``smartbeam`` command line.

Errors in the user's input (bad files, bad values, bad options) print one line on stderr,
``smartbeam: error: <what is wrong>``, and exit with code 2; no traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

from ._cli_common import Parser, run
from ._pool import start_pool_server
from ._version import __version__
from .errors import ConfigError
from .sweep.cli import add_sweep_parser

# The commands import the numerical modules when they run (not here), so that `smartbeam run`
# can start the mu phase's process server first: its import of numpy, scipy and the analysis
# modules then overlaps this process's own (smartbeam._pool).

__all__ = ["main"]


def _load_spec(path, elements=None, theory=None):
    from .beam.paper import paper_beam
    from .io.study_config import load_study

    if path is None:
        spec = paper_beam()
    else:
        spec = load_study(path).beam  # a beam file is a study file without study tables
    changes = {}
    if elements is not None:
        changes["n_elements"] = elements
    if theory is not None:
        changes["theory"] = theory
    return dataclasses.replace(spec, **changes) if changes else spec


def _cmd_modes(args) -> int:
    if args.count < 1:
        raise ConfigError("--count", args.count, "must be >= 1")
    from .beam.assembly import assemble

    spec = _load_spec(args.config, args.elements, args.theory)
    model = assemble(spec)
    f = model.natural_frequencies(args.count)
    if args.count > f.size:
        sys.stderr.write(f"smartbeam: warning: the model has {f.size} modes ({model.n_dof} "
                         f"free DOFs); showing all of them, not {args.count}\n")
    src = args.config or "the paper's beam (Table 1)"
    print(f"# natural frequencies of {src}: {spec.theory}, {spec.boundary}, "
          f"{model.n_nodes - 1} elements, {model.n_dof} free DOFs")
    print(f"{'mode':>4}  {'f (Hz)':>14}  {'omega (rad/s)':>14}")
    for i, fi in enumerate(f, 1):
        print(f"{i:>4}  {fi:14.6f}  {2 * 3.141592653589793 * fi:14.6f}")
    return 0


def _cmd_config(args) -> int:
    if not args.example:
        raise ConfigError("config", "", "use `smartbeam config --example` to print the "
                          "paper's configuration")
    from .io.study_config import example_study_toml

    sys.stdout.write(example_study_toml())
    return 0


class _Progress:
    """tqdm bar on stderr over the study's phases and the output files (None with --quiet)."""

    def __init__(self, quiet: bool):
        self.bar = None
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=100, file=sys.stderr, leave=False, unit="%",
                            bar_format="{desc:<28} {percentage:3.0f}%|{bar:30}| {elapsed}")

    def study(self, phase: str, fraction: float):
        self._set(f"study: {phase}", 80 * fraction)

    def outputs(self, phase: str, fraction: float):
        self._set(f"writing {phase}", 80 + 20 * fraction)

    def _set(self, desc, value):
        if self.bar is not None:
            self.bar.set_description_str(desc, refresh=False)
            self.bar.n = max(self.bar.n, min(100.0, value))
            self.bar.refresh()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _cmd_run(args) -> int:
    start_pool_server()
    from ._outdir import atomic_outdir, check_outdir
    from .report.write import parse_formats, write_outputs
    from .study.error_texts import error_texts
    from .study.run import run_study
    from .study.spec import paper_study

    try:
        formats = parse_formats(args.format)
    except ConfigError as e:                       # the library names the parameter
        raise ConfigError("--format", e.value, e.reason) from None
    if args.outdir is not None:
        check_outdir(args.outdir, args.force)          # fail before the work, not after
    if args.study is None:
        study = paper_study()
    else:                      # pydantic, only to validate a study file
        from .io.study_config import load_study

        study = load_study(args.study)
    bar = _Progress(args.quiet)
    try:
        with atomic_outdir(args.outdir, force=args.force) as out:
            result = run_study(study, progress=bar.study)
            written = write_outputs(result, out.tmp, formats, progress=bar.outputs)
    finally:
        bar.close()
    if not args.quiet:
        names = sorted({p.relative_to(out.tmp).parts[0] for p in written["files"]})
        sys.stderr.write(f"smartbeam: wrote {out.path}{os.sep} ({', '.join(names)})\n")
    for key, msg in error_texts(result.errors).items():
        sys.stderr.write(f"smartbeam: error: {key} failed: {msg}\n")
    failed = [c for c in result.claims if not c.holds]
    if failed and not args.quiet:
        where = (" (see report.html)" if "html" in formats else
                 " (see summary.json's claims)" if "json" in formats else "")
        sys.stderr.write(f"smartbeam: {len(failed)} of {len(result.claims)} claims of the paper "
                         f"do not hold in this run{where}\n")
    print(out.path)
    return 1 if result.errors else 0


def _parser() -> argparse.ArgumentParser:
    p = Parser(prog="smartbeam", description="Robust vibration control of smart beams.")
    p.add_argument("--version", action="version", version=f"smartbeam {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=Parser)
    m = sub.add_parser("modes", help="table of natural frequencies (Hz)")
    m.add_argument("config", nargs="?", help="beam TOML file (default: the paper's beam)")
    m.add_argument("--elements", type=int, help="number of elements (overrides the file)")
    m.add_argument("--theory", choices=["euler-bernoulli", "timoshenko"])
    m.add_argument("--count", type=int, default=8, help="number of modes (default 8)")
    m.set_defaults(func=_cmd_modes)
    c = sub.add_parser("config", help="print configuration")
    c.add_argument("--example", action="store_true", help="print the paper's study configuration")
    c.set_defaults(func=_cmd_config)
    r = sub.add_parser("run", help="the paper's whole study (or STUDY.toml's): report, figures, "
                       "summary.json, results.mat")
    r.add_argument("study", nargs="?", help="study TOML file (default: the paper's study; "
                   "`smartbeam config --example` prints it)")
    r.add_argument("-o", "--outdir", help="output folder (default: a new "
                   "smartbeam-run-<timestamp> folder here); written atomically")
    r.add_argument("--format", default="html,mat,json",
                   help="comma-separated outputs among html, mat, json, nc (default "
                   "html,mat,json)")
    r.add_argument("--force", action="store_true", help="replace an existing OUTDIR")
    r.add_argument("--quiet", action="store_true", help="no progress bar or messages")
    r.set_defaults(func=_cmd_run)
    add_sweep_parser(sub)
    return p



def main(argv=None) -> int:
    """Entry point of the ``smartbeam`` command."""
    return run(_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
