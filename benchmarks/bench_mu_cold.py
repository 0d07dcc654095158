"""Benchmark: one-off (cold-start) mussv against slycot's AB13MD on a fixed corpus.

Issue 14, item 3. The corpus: the paper's robust-performance matrices (4 and 10 elements,
28 x 28 and 76 x 76: three real repeated blocks and a 4 x 4 full block; H2 controller,
Eq. 3.26) at three frequencies, and random complex Gaussian matrices with random mixed
structures (real repeated, real scalars, complex scalars, full blocks) of sizes 8, 16, 32 and
60 (seed 14, three each). Each matrix is solved cold (no warm start) by ``sb.mussv(M, blocks,
lower=False)`` (the upper bound, what AB13MD computes) and by AB13MD with the repeated blocks
split into independent scalars (AB13MD has no repeated blocks; its bound is therefore for a
larger uncertainty set, and ours must not exceed it). AB13MD runs in a subprocess under a
timeout per matrix. Prints one row per matrix: size, structure, our time and bound,
AB13MD's, and the ratios; then medians per group. The column "both" is the default call
``sb.mussv(M, blocks)`` (lower bound with its perturbation too, what a user gets), which
AB13MD does not compute.

    python benchmarks/bench_mu_cold.py [--timeout 60] [--repeat 1]

``--timeout`` bounds each AB13MD call (its own process).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import time

import numpy as np

import smartbeam as sb
from bench_mu import rp_system
from smartbeam.systems.blocks import ComplexFull, ComplexRepeated, RealRepeated, as_structure
from smartbeam.systems.freqresp import freqresp


def paper_cases():
    out = []
    for n_el in (4, 10):
        up, sysw, blocks = rp_system(n_el)
        G = freqresp(sysw, [20.0, 130.0, 982.0])
        out += [(f"paper {n_el} el, {w:g} rad/s", G[:, :, k], blocks)
                for k, w in enumerate((20.0, 130.0, 982.0))]
    return out


def _random_structure(rng, n: int):
    blocks, left = [], n
    while left > 0:
        kind = rng.choice(["rr", "r1", "c1", "f"])
        k = int(min(left, rng.integers(1, max(2, n // 4) + 1)))
        if kind == "rr":
            blocks.append(RealRepeated(k))
        elif kind == "r1":
            blocks.append(RealRepeated(1))
        elif kind == "c1":
            blocks.append(ComplexRepeated(1))
        else:
            blocks.append(ComplexFull(k, k))
        left = n - sum(b.shape[0] for b in blocks)
    return blocks


def random_cases(seed: int = 14):
    rng = np.random.default_rng(seed)
    out = []
    for n in (8, 16, 32, 60):
        for i in range(3):
            blocks = _random_structure(rng, n)
            M = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
            out.append((f"random {n}x{n} #{i}", M, blocks))
    return out


def _ab13md_split(blocks):
    """AB13MD's nblock/itype: repeated blocks split into scalars (1 real, 2 complex)."""
    nb, it = [], []
    for b in as_structure(blocks).blocks:
        if isinstance(b, RealRepeated):
            nb += [1] * b.n
            it += [1] * b.n
        elif isinstance(b, ComplexRepeated):
            nb += [1] * b.n
            it += [2] * b.n
        else:
            nb.append(b.rows)
            it.append(2)
    return np.array(nb), np.array(it)


def _worker(M, nb, it, q):
    from slycot import ab13md
    t = time.perf_counter()
    mu = ab13md(np.asarray(M, complex), nb, it)[0]
    q.put((time.perf_counter() - t, float(mu)))


def run_ab13md(M, blocks, timeout):
    """(time, mu) of AB13MD in its own process, or None after ``timeout`` s."""
    q = mp.Queue()
    p = mp.Process(target=_worker, args=(M, *_ab13md_split(blocks), q))
    p.start()
    try:
        return q.get(timeout=timeout)
    except Exception:  # noqa: BLE001 (queue.Empty: did not finish)
        return None
    finally:
        if p.is_alive():
            p.terminate()
        p.join()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    cases = paper_cases() + random_cases()
    print("| matrix | size | blocks | ours (s) | ours upper | ab13md (s) | ab13md | speed-up "
          "| ours / ab13md | both (s) [lower, upper] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    groups: dict = {}
    for name, M, blocks in cases:
        peer = run_ab13md(M, blocks, a.timeout)
        ts = []
        for _ in range(a.repeat):
            t = time.perf_counter()
            b = sb.mussv(M, blocks, lower=False)
            ts.append(time.perf_counter() - t)
        t = statistics.median(ts)
        tb = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            bb = sb.mussv(M, blocks)
            tb.append(time.perf_counter() - t0)
        both = f"{statistics.median(tb):.3f} [{bb.lower:.6g}, {bb.upper:.6g}]"
        nb = len(as_structure(blocks).blocks)
        if peer is None:
            print(f"| {name} | {M.shape[0]} | {nb} | {t:.3f} | {b.upper:.6g} | did not finish "
                  f"| – | – | – | {both} |")
            continue
        ta, mu = peer
        print(f"| {name} | {M.shape[0]} | {nb} | {t:.3f} | {b.upper:.6g} | {ta:.3f} | "
              f"{mu:.6g} | {ta / t:.1f}× | {b.upper / mu:.5f} | {both} |")
        groups.setdefault(name.split(",")[0].split(" #")[0], []).append((ta / t, b.upper / mu))
    print("\n| group | median speed-up | max ours / ab13md |\n|---|---|---|")
    for g, v in groups.items():
        print(f"| {g} | {statistics.median(x for x, _ in v):.1f}× | {max(y for _, y in v):.5f} |")


if __name__ == "__main__":
    main()
