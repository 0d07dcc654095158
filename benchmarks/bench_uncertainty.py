"""Physical uncertainty (issue #17): LFT construction and the robustness phase.

Run: python benchmarks/bench_uncertainty.py
Part 1: time to build the uncertain plant (re-assembly at three points per parameter, SVD of
each derivative) and the block sizes, for 4, 10 and 25 elements with five physical
parameters, against the paper's delta_M/delta_Lambda/delta_K plant; plus the largest
LFT-vs-re-assembly error at random deltas (relative, over a frequency grid).
Part 2: the robustness phase of the study (robstab + sample_robustness of the H-infinity
controller on the 4-element design model), physical parameters against the paper's
uncertainty. Medians over repeats; the machine's load shows in the absolute times.
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import numpy as np

import smartbeam as sb

FIVE = {"piezo.d31": 0.2, "material.youngs_modulus": 0.05, "beam.sensor_gain": 0.1,
        "material.density": 0.05, "beam.tip_mass": {"half_width": 0.005}}
PAPER = sb.ParametricUncertainty(mass=0.1, damping=0.3, stiffness=0.1)


def _median(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def _lft_error(up, rng, n=3):
    w = np.logspace(0, 4, 12)
    worst = 0.0
    for _ in range(n):
        d = {c: float(x) for c, x in zip(up.channels, rng.uniform(-1, 1, len(up.channels)),
                                          strict=True)}
        g1, g2 = sb.freqresp(up.rebuild(d), w), sb.freqresp(up.lft_at(d), w)
        worst = max(worst, float(np.abs(g1 - g2).max() / np.abs(g1).max()))
    return worst


def construction():
    print(f"{'elements':>8} {'coords':>6} {'physical (s)':>12} {'paper (s)':>10} "
          f"{'blocks (physical)':>26} {'n_delta':>8} {'LFT err':>9}")
    rng = np.random.default_rng(0)
    pu = sb.PhysicalUncertainty(FIVE)
    for n in (4, 10, 25):
        spec = dataclasses.replace(sb.paper_beam(n_elements=n), tip_mass=0.005)
        model = sb.assemble(spec)
        t_phys, up = _median(lambda m=model: sb.uncertain_plant(m, pu), 5)
        t_paper, _ = _median(lambda m=model: sb.uncertain_plant(m, PAPER), 5)
        sizes = "/".join(str(b.n) for b in up.blocks)
        print(f"{n:>8} {model.n_coords:>6} {t_phys:>12.3f} {t_paper:>10.3f} {sizes:>26} "
              f"{up.n_delta:>8} {_lft_error(up, rng):>9.1e}")
    print("blocks in the order", ", ".join(FIVE))


def robustness_phase():
    from smartbeam.io.study_config import study_from_dict
    from smartbeam.study.controllers import design_controllers
    from smartbeam.systems.plant import plant

    print(f"\n{'uncertainty':>12} {'blocks':>14} {'robstab (s)':>12} {'sampling (s)':>13} "
          f"{'margin':>20}")
    for name, table in (("paper", {}), ("physical", {"physical": FIVE})):
        study = study_from_dict({"beam": {"tip_mass": 0.005}, "uncertainty": table})
        model = sb.assemble(study.beam)
        w = study.weights
        kw = dict(voltage_weight=w.voltage_weight, sensor_noise=w.sensor_noise)
        P = plant(model, **kw)
        up = sb.uncertain_plant(model, study.uncertainty.for_plant(), **kw)
        K = design_controllers(study, P, up, {})["controllers"]["Hinf"][0]
        t_rs, m = _median(lambda up=up, K=K: sb.robstab(up, K), 1)
        n = study.analysis.samples
        t_s, _ = _median(lambda up=up, K=K, m=m, n=n: sb.sample_robustness(
            up, K, n=n, margin=m), 1)
        sizes = "/".join(str(b.n) for b in up.blocks)
        lo, hi = m.margin
        print(f"{name:>12} {sizes:>14} {t_rs:>12.2f} {t_s:>13.2f} "
              f"{f'[{lo:.4g}, {hi:.4g}]':>20}")


if __name__ == "__main__":
    construction()
    robustness_phase()
