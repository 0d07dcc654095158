"""Physical parameters as real parameters of the LFT (issue #17).

The references are independent of the LFT: re-assembly of the FE model from a changed spec
(``dataclasses.replace`` + ``sb.assemble``), numpy ranks of matrices built from those
assemblies, and a 1-D root search of closed-loop eigenvalues on re-assembled models.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import smartbeam as sb
from smartbeam.beam.damping import rayleigh_fit
from smartbeam.beam.paths import spec_value
from smartbeam.errors import AssumptionError, ConfigError
from smartbeam.systems.lft import lft_arrays

W = [3.0, 20.0, 130.0, 400.0, 2.0e3, 1.0e4]
ALL = {"material.youngs_modulus": 0.05, "material.density": 0.05,
       "piezo.youngs_modulus": 0.1, "piezo.density": 0.1, "piezo.d31": 0.15,
       "patches[1].d31": 0.2, "beam.sensor_gain": 0.1,
       "beam.tip_mass": {"half_width": 0.01}}


def _spec(**kw):
    return dataclasses.replace(sb.paper_beam(), tip_mass=0.01, **kw)


def _rel(P1, P2):
    g1, g2 = sb.freqresp(P1, W), sb.freqresp(P2, W)
    return float(np.abs(g1 - g2).max() / np.abs(g1).max())


def _lag_dvf(k, a=300.0, n=4):
    """k a^2 / (s + a)^2 on each collocated pair (positive feedback): finite gain margin."""
    I, Z = np.eye(n), np.zeros((n, n))
    A = np.block([[-a * I, I], [Z, -a * I]])
    return A, np.vstack([Z, a * I]), np.hstack([k * a * I, Z]), Z


def _independent(spec, path, value, measurement="voltage"):
    """The model assembled from ``spec`` with ``path`` set, by hand (no library resolver)."""
    table, attr = path.split(".")
    if table == "beam":
        s = dataclasses.replace(spec, **{attr: value})
    elif table.startswith("patches"):
        i = int(table[8:-1])
        patches = list(spec.patches)
        patches[i] = dataclasses.replace(patches[i], **{attr: value})
        s = dataclasses.replace(spec, patches=tuple(patches))
    else:
        s = dataclasses.replace(spec, **{table: dataclasses.replace(getattr(spec, table),
                                                                   **{attr: value})})
    return sb.assemble(s)


@pytest.mark.parametrize("reduced", [None, 5])
@pytest.mark.parametrize("path", list(ALL))
def test_lft_equals_reassembly_each_parameter(path, reduced):
    model = sb.assemble(_spec())
    model = model if reduced is None else model.reduced(reduced)
    up = sb.uncertain_plant(model, sb.PhysicalUncertainty({path: ALL[path]}))
    rng = np.random.default_rng(abs(hash(path)) % 2**32)
    for d in rng.uniform(-1, 1, 2):
        assert _rel(up.rebuild({path: float(d)}), up.lft_at({path: float(d)})) <= 1e-10


def _random_delta(up, rng) -> dict:
    """Uniform values in the box for every channel of ``up``."""
    return {c: float(x) for c, x in zip(up.channels, rng.uniform(-1, 1, len(up.channels)),
                                        strict=True)}


def test_lft_equals_reassembly_all_together_and_independent_assembly():
    spec = _spec()
    model = sb.assemble(spec)
    up = sb.uncertain_plant(model, sb.PhysicalUncertainty(ALL))
    rng = np.random.default_rng(7)
    for _ in range(3):
        d = _random_delta(up, rng)
        assert _rel(up.rebuild(d), up.lft_at(d)) <= 1e-10
    # at() against an assembly done by hand: Rayleigh damping at the nominal coefficients
    path, value = "material.density", spec.material.density * 1.04
    hand = _independent(spec, path, value)
    M0, K0 = model.M, model.K
    a, b = np.linalg.lstsq(np.column_stack([M0.ravel(), K0.ravel()]), model.D.ravel(),
                           rcond=None)[0]
    hand = dataclasses.replace(hand, D=a * hand.M + b * hand.K, _eig_cache={})
    assert _rel(sb.plant(hand), up.at({path: value})) <= 1e-10


def test_modal_damping_keeps_nominal_matrix_and_other_measurements():
    model = sb.assemble(_spec(damping=sb.ModalDamping((0.02,))))
    for meas in ("voltage", "charge", "displacement"):
        pu = {"material.youngs_modulus": 0.05, "patches[0].d31": 0.2}
        up = sb.uncertain_plant(model, sb.PhysicalUncertainty(pu), measurement=meas)
        d = {"material.youngs_modulus": 0.7, "patches[0].d31": -0.4}
        assert _rel(up.rebuild(d), up.lft_at(d)) <= 1e-10
        assert np.array_equal(up.nominal.model.D, model.D)
    up = sb.uncertain_plant(model, sb.PhysicalUncertainty({"patches[0].d31": 0.2}),
                            measurement="displacement")
    assert [b.n for b in up.blocks] == [1]       # actuator column only: no charge sensor


def _numpy_rank(spec, path, p, measurement="voltage"):
    """Rank of the derivative of (M, D, K, B_a, C_y) from two hand assemblies."""
    v0 = float(spec_value(spec, path))
    h = p * abs(v0) if not isinstance(p, dict) else p["half_width"]
    m0 = _independent(spec, path, v0 - h)
    m1 = _independent(spec, path, v0 + h)
    a, b = rayleigh_fit(spec.damping, sb.assemble(spec).M,
                                        sb.assemble(spec).K)
    n, npz = m0.n_coords, m0.n_patches
    g = (m1.spec.sensor_gain * m1.sensor_charge_matrix
         - m0.spec.sensor_gain * m0.sensor_charge_matrix)
    dM, dK = m1.M - m0.M, m1.K - m0.K
    J = np.block([[dM, a * dM + b * dK, dK, m1.actuator_matrix - m0.actuator_matrix],
                  [np.zeros((npz, n)), g, np.zeros((npz, n)), np.zeros((npz, npz))]])
    return np.linalg.matrix_rank(J, tol=1e-9 * np.abs(J).max())


def test_block_sizes_equal_derivative_ranks():
    spec = _spec()
    model = sb.assemble(spec)
    up = sb.uncertain_plant(model, sb.PhysicalUncertainty(ALL))
    sizes = dict(zip(up.channels, [b.n for b in up.blocks], strict=True))
    assert sizes["patches[1].d31"] == 2            # its actuator column and sensor row
    assert sizes["piezo.d31"] == 6                 # the other three patches, both sides
    assert sizes["beam.sensor_gain"] == 4 and sizes["beam.tip_mass"] == 1
    for path in ALL:
        one = sb.uncertain_plant(model, sb.PhysicalUncertainty({path: ALL[path]}))
        expect = _numpy_rank(spec, path, ALL[path])
        if path == "piezo.d31":
            expect = 8                             # alone it reaches all four patches
        assert one.blocks[0].n == expect == one.ranks[path], path


def test_sensor_gain_margin_matches_root_search():
    model = sb.assemble(sb.paper_beam()).reduced(4)
    up = sb.uncertain_plant(model, sb.PhysicalUncertainty({"beam.sensor_gain": 0.9}))
    K = _lag_dvf(30.0)

    def maxre(d):
        T = lft_arrays(up.rebuild({"beam.sensor_gain": d}), K)
        return np.linalg.eigvals(T.A).real.max()

    assert maxre(0.0) < 0 < maxre(1.0)
    assert maxre(-1.0) < 0       # a smaller gain never destabilizes in the range
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if maxre(mid) < 0 else (lo, mid)
    m = sb.robstab(up, K)
    assert m.margin[0] == pytest.approx(lo, rel=1e-2)
    assert m.margin[1] == pytest.approx(lo, rel=1e-2)
    g0 = model.spec.sensor_gain
    assert m.destabilizing["beam.sensor_gain"] == pytest.approx(g0 * (1 + 0.9 * lo), rel=1e-2)
    assert m.destabilizing_percent["beam.sensor_gain"] == pytest.approx(90 * lo, rel=1e-2)
    assert m.physical is True and m.verification["verified"] is True
    assert m.units == {"beam.sensor_gain": "V/A"}
    assert "beam.sensor_gain = " in repr(m)


def test_sampling_finds_nothing_inside_the_certified_margin():
    model = sb.assemble(dataclasses.replace(sb.paper_beam(), tip_mass=0.005)).reduced(4)
    pu = sb.PhysicalUncertainty({"material.youngs_modulus": 0.05, "piezo.d31": 0.2,
                                 "beam.sensor_gain": 0.1,
                                 "beam.tip_mass": {"half_width": 0.005}})
    up = sb.uncertain_plant(model, pu)
    K = _lag_dvf(25.0)
    m = sb.robstab(up, K)
    assert 0 < m.margin[0] <= m.margin[1] < 1 and m.verification["verified"]
    assert set(m.destabilizing) == set(pu.paths) and m.physical
    s = sb.sample_robustness(up, K, n=120, margin=m, box=m.margin[0])
    assert s.deltas.shape == (120, 4) and s.margin_violations == 0 and s.n_unstable == 0
    # just outside the margin along the destabilizing direction, the rebuilt loop is unstable
    d = {k: 1.02 * v for k, v in m.destabilizing_delta.items()}
    T = lft_arrays(up.rebuild(d), K)
    assert np.linalg.eigvals(T.A).real.max() > 0
    with pytest.raises(ConfigError, match="beam.tip_mass"):
        sb.sample_robustness(up, K, n=40, box=1.5)     # negative tip masses


def test_robust_performance_and_mu_response_take_it():
    model = sb.assemble(sb.paper_beam()).reduced(3)
    up = sb.uncertain_plant(model, sb.PhysicalUncertainty({"piezo.d31": 0.2}))
    K = 0.05 * np.eye(4)
    rp = sb.robust_performance(up, K, 0.5, omega=np.logspace(0, 3, 30))
    assert rp.peak_upper >= rp.peak_lower > 0
    T = sb.lft(up, K)
    nd = up.n_delta
    r = sb.mu_response((T.A, T.B[:, :nd], T.C[:nd], T.D[:nd, :nd]), up.blocks,
                       omega=[20.0, 130.0])
    assert r.upper.shape == (2,)


def test_combined_only_when_asked_and_exact():
    model = sb.assemble(_spec()).reduced(5)
    phys = sb.PhysicalUncertainty({"piezo.d31": 0.2, "material.density": 0.05})
    par = sb.ParametricUncertainty(stiffness=0.1, damping=0.2)
    with pytest.raises(ConfigError, match="combine=True"):
        sb.uncertain_plant(model, (phys, par))
    up = sb.uncertain_plant(model, (phys, par), combine=True)
    assert up.channels == ("piezo.d31", "material.density", "damping", "stiffness")
    d = {"piezo.d31": 0.3, "material.density": -0.8, "damping": 0.5, "stiffness": -0.6}
    assert _rel(up.rebuild(d), up.lft_at(d)) <= 1e-10
    # the keyword forms of the paper's plant are unchanged
    upp = sb.uncertain_plant(model, par)
    assert _rel(upp.at(0.0, 0.5, -0.6), upp.lft_at(delta_damping=0.5, delta_stiffness=-0.6)) \
        <= 1e-10


def test_non_affine_parameter_refused():
    spec = dataclasses.replace(sb.paper_beam(), theory="timoshenko")
    with pytest.raises(AssumptionError, match="material.youngs_modulus"):
        sb.uncertain_plant(sb.assemble(spec),
                           sb.PhysicalUncertainty({"material.youngs_modulus": 0.1}))
    # densities stay affine for Timoshenko
    up = sb.uncertain_plant(sb.assemble(spec), sb.PhysicalUncertainty({"piezo.density": 0.1}))
    assert _rel(up.rebuild({"piezo.density": 0.6}), up.lft_at({"piezo.density": 0.6})) <= 1e-10


@pytest.mark.parametrize("ranges, field, text", [
    ({"material.youngs": 0.1}, "material.youngs", "not an uncertain physical parameter"),
    ({"piezo.d31": 0.0}, "piezo.d31", "empty"),
    ({"piezo.d31": {"half_width": 0}}, "piezo.d31", "empty"),
])
def test_bad_ranges(ranges, field, text):
    with pytest.raises(ConfigError, match=text) as e:
        sb.PhysicalUncertainty(ranges)
    assert e.value.field == field


@pytest.mark.parametrize("reduced", [None, 6])
def test_thickness_cubic_lft_is_exact(reduced):
    """patches[i].thickness enters EI cubically: a Horner LFT of one repeated block."""
    model = sb.assemble(_spec())
    model = model if reduced is None else model.reduced(reduced)
    one = sb.uncertain_plant(model, sb.PhysicalUncertainty({"patches[2].thickness": 0.2}))
    assert one.curvature["patches[2].thickness"] <= 1e-12       # cubic fit residual
    for d in (-1.0, -0.37, 0.81):
        assert _rel(one.rebuild({"patches[2].thickness": d}),
                    one.lft_at({"patches[2].thickness": d})) <= 1e-10
    ranges = {k: v for k, v in ALL.items() if k not in ("piezo.youngs_modulus",
                                                        "piezo.density")}
    ranges.update({"patches[1].thickness": 0.1, "patches[3].thickness": 0.2})
    up = sb.uncertain_plant(model, sb.PhysicalUncertainty(ranges))
    rng = np.random.default_rng(3)
    for _ in range(2):
        d = _random_delta(up, rng)
        assert _rel(up.rebuild(d), up.lft_at(d)) <= 1e-10


def test_thickness_refusals():
    with pytest.raises(ConfigError, match="cross terms") as e:
        sb.uncertain_plant(sb.assemble(_spec()), sb.PhysicalUncertainty(
            {"patches[0].thickness": 0.1, "piezo.youngs_modulus": 0.1}))
    assert e.value.field == "patches[0].thickness"
    with pytest.raises(AssumptionError, match="patches\\[0\\].thickness"):
        sb.uncertain_plant(sb.assemble(dataclasses.replace(_spec(), theory="timoshenko")),
                           sb.PhysicalUncertainty({"patches[0].thickness": 0.1}))
    with pytest.raises(ConfigError, match="patches\\[0\\].thickness"):
        sb.PhysicalUncertainty({"patches[0].thickness": 1.0}).resolve(_spec())   # h_p = 0


@pytest.mark.parametrize("ranges, field, value", [
    ({"material.density": 1.2}, "material.density", -0.2 * 2712.6),
    ({"beam.sensor_gain": 1.0}, "beam.sensor_gain", 0.0),
    ({"piezo.d31": 1.5}, "piezo.d31", 0.5 * 2.1e-10),
    ({"beam.tip_mass": {"half_width": 0.02}}, "beam.tip_mass", -0.01),
    ({"patches[9].d31": 0.1}, "patches[9].d31", None),
])
def test_non_physical_ranges_name_path_and_value(ranges, field, value):
    with pytest.raises(ConfigError) as e:
        sb.uncertain_plant(sb.assemble(_spec()), sb.PhysicalUncertainty(ranges))
    assert e.value.field == field
    if value is not None:
        assert e.value.value == pytest.approx(value, rel=1e-9, abs=1e-15)


def test_sensor_gain_needs_a_voltage_measurement():
    with pytest.raises(ConfigError, match="does not enter the plant"):
        sb.uncertain_plant(sb.assemble(_spec()),
                           sb.PhysicalUncertainty({"beam.sensor_gain": 0.1}),
                           measurement="charge")


def test_rayleigh_direct_coefficients():
    spec = sb.paper_beam()
    model = sb.assemble(spec)
    a, b = rayleigh_fit(spec.damping, model.M, model.K)
    direct = sb.assemble(dataclasses.replace(spec, damping=sb.RayleighDamping(alpha=a, beta=b)))
    assert np.allclose(direct.D, model.D, rtol=1e-12, atol=0)
    with pytest.raises(ConfigError, match="damping.beta"):
        sb.RayleighDamping(alpha=0.1)


def test_five_parameter_margin_is_polished_to_its_certified_bracket():
    """docs/uncertainty.md's five-parameter study, H2 loop: the D-G bound is tight there
    (margin [2.74745, 2.74748]), but golden-search points on a flat top of the diagonal
    bound tied with the runner-up, the polish resumed converged diagonal solves that were
    asked for no progress until its counts ran out, and the certified margin read 1.165."""
    model = sb.assemble(sb.paper_beam(tip_mass=0.005))
    K = sb.h2syn(sb.plant(model)).K
    pu = sb.PhysicalUncertainty({"piezo.d31": 0.2, "material.youngs_modulus": 0.05,
                                 "beam.sensor_gain": 0.1, "material.density": 0.05,
                                 "beam.tip_mass": {"half_width": 0.005}})
    m = sb.robstab(sb.uncertain_plant(model, pu), K)
    lo, hi = m.margin
    assert lo >= hi * (1 - 1e-3), m.margin       # the sweep's rtol: converged
