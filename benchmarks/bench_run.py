"""Time `smartbeam run` (the default paper study) and README's Python example, by phase, with
the default BLAS setting and with OPENBLAS_NUM_THREADS=1 side by side.

Every run is a fresh subprocess under a timeout (reported as "did not finish"), so import
and start-up costs count as a user pays them: with the environment of a newcomer, who sets
no thread variables and does not disable Python's bytecode cache. Prints the median over
--repeat runs of the wall time and of each phase: for `smartbeam run` the study phases
from summary.json's timings_s (the mu phases run in worker processes while the simulations
run, so they overlap) and "outputs" = wall - study total (start-up, figures, report,
files); for README's example the steps of the example. Budgets (issue 12, 2 cores):
`smartbeam run` < 20 s (target 10 s), `--format json` < 8 s (target 3 s), README's example
up to h2syn < 1.5 s.

    python benchmarks/bench_run.py [--repeat 3] [--timeout 600]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
               "SMARTBEAM_BLAS_THREADS")
#: also unset in the runs: a newcomer does not set them, and with them every process (the
#: CLI's and the mu pool's forkserver) compiles the package's ~80 modules again at every
#: start (~0.3 s of CPU each) instead of loading the bytecode cached by the first run
BYTECODE_VARS = ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")

README = r"""
import json, time
t = {}
t0 = time.perf_counter()
import smartbeam as sb
model = sb.assemble(sb.paper_beam(n_elements=4))
P = sb.plant(model)
r = sb.h2syn(P)
print(r.norm)
t["to h2syn"] = time.perf_counter() - t0
t1 = time.perf_counter()
h = sb.hinfsyn(P, backoff=1.05)
n, w = sb.hinfnorm(h.closed_loop)
t["hinfsyn+hinfnorm"] = time.perf_counter() - t1
t1 = time.perf_counter()
up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3, stiffness=0.1))
m = sb.robstab(up, h.K)
t["robstab"] = time.perf_counter() - t1
print(json.dumps(t))
"""


def _env(one_thread: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS + BYTECODE_VARS}
    if one_thread:
        env["OPENBLAS_NUM_THREADS"] = "1"
    return env


def _cli_once(fmt: str, one_thread: bool, timeout: float):
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "out"
        # the CLI's entry point as a module call (works on older checkouts too)
        entry = "from smartbeam.cli import main; raise SystemExit(main())"
        cmd = [sys.executable, "-c", entry, "run", "-o", str(out), "--quiet"]
        fmt_args = [] if fmt == "default" else ["--format", fmt]
        t0 = time.perf_counter()
        try:
            p = subprocess.run(cmd + fmt_args, env=_env(one_thread), capture_output=True,
                               text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        wall = time.perf_counter() - t0
        if p.returncode not in (0, 1):
            sys.stderr.write(p.stderr[-2000:])
            return None
        t = json.loads((out / "summary.json").read_text())["timings_s"]
        return {"wall": wall, **t, "outputs": wall - t.get("total", 0.0)}


def _readme_once(one_thread: bool, timeout: float):
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-c", README], env=_env(one_thread),
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.stderr.write(p.stderr[-2000:])
        return None
    return {"wall": wall, **json.loads(p.stdout.strip().splitlines()[-1])}


def _medians(runs):
    ok = [r for r in runs if r]
    if not ok:
        return None
    return {k: statistics.median(r[k] for r in ok) for k in ok[0]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=600.0)
    a = ap.parse_args()
    configs = (("smartbeam run", lambda t: _cli_once("default", t, a.timeout), 20.0),
               ("smartbeam run --format json", lambda t: _cli_once("json", t, a.timeout), 8.0),
               ("README example", lambda t: _readme_once(t, a.timeout), None))
    print(f"median of {a.repeat} fresh processes; 'default' = no thread variables set, "
          "'1 thread' = OPENBLAS_NUM_THREADS=1; " + ", ".join(BYTECODE_VARS)
          + " unset (bytecode cached after the first run, as for a newcomer)")
    for label, run, budget in configs:
        # interleave the two settings so that machine load hits both alike
        runs = {False: [], True: []}
        for _ in range(a.repeat):
            for one in (False, True):
                runs[one].append(run(one))
        med = {one: _medians(r) for one, r in runs.items()}
        print(f"\n{label}" + (f" (budget {budget:g} s)" if budget else ""))
        print(f"  {'phase':22s} {'default':>10s} {'1 thread':>10s} {'ratio':>7s}")
        keys = next((list(m) for m in med.values() if m), [])
        for k in keys:
            d, o = (med[x].get(k) if med[x] else None for x in (False, True))
            ds = f"{d:10.2f}" if d is not None else f"{'dnf':>10s}"
            os_ = f"{o:10.2f}" if o is not None else f"{'dnf':>10s}"
            ratio = f"{d / o:7.2f}" if d and o else f"{'':>7s}"
            print(f"  {k:22s} {ds} {os_} {ratio}")


if __name__ == "__main__":
    main()
