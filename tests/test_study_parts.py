"""Pieces of the study: weights, the DVF baseline, sensitivity curves."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import smartbeam as sb
from smartbeam.study.controllers import closed_loop_outcome, dvf_controller
from smartbeam.study.frequency import performance_weight, sensitivity_curves
from smartbeam.study.spec import Weights, paper_study


def _mag(tf, w):
    return abs(complex(tf(1j * w)))


def test_paper_weight_has_the_values_the_errata_derive():
    # errata: |w_p(0)| = 1000, a notch of 0.029 at sqrt(10), |w_p(j10)| = 0.13, -> 1
    study = paper_study(weights=Weights(performance="paper"))
    wp = performance_weight(study, sb.assemble(study.beam))
    assert_allclose(_mag(wp, 0.0), 1000.0, rtol=1e-9)
    assert_allclose(_mag(wp, np.sqrt(10)), 2 * np.sqrt(10) / abs(-9.99 + 70j * np.sqrt(10)),
                    rtol=1e-9)
    assert abs(_mag(wp, np.sqrt(10)) - 0.029) < 5e-4
    assert abs(_mag(wp, 10.0) - 0.13) < 5e-3
    assert abs(_mag(wp, 1e7) - 1.0) < 1e-5


def test_default_weight_peaks_at_the_first_mode_and_is_below_one_far_from_it():
    study = paper_study()
    model = sb.assemble(study.beam)
    wp = performance_weight(study, model)
    w1 = 2 * np.pi * model.natural_frequencies(1)[0]
    assert_allclose(_mag(wp, w1), study.weights.performance_gain, rtol=1e-12)
    assert _mag(wp, 0.1) < 0.1 and _mag(wp, 100 * w1) < 0.1


@pytest.mark.parametrize("gain", [1.0, 50.0, 1e4])
def test_direct_velocity_feedback_is_stable_and_adds_damping(gain):
    model = sb.assemble(sb.paper_beam(n_elements=6))
    P = sb.plant(model)
    o = closed_loop_outcome("DVF", dvf_controller(gain, P.nu), P)
    assert o.stable
    open_zeta = closed_loop_outcome("none", None, P).modes[0][1]
    assert o.modes[0][1] > open_zeta


def test_sensitivity_and_complementary_sensitivity_add_to_identity():
    study = paper_study()
    model = sb.assemble(study.beam)
    P = sb.plant(model)
    K = dvf_controller(50.0, P.nu)
    c = sensitivity_curves(P, K, performance_weight(study, model), study)
    # DVF on a collocated rate sensor is passive: sigma_max(S) <= 1 at every frequency
    assert np.all(c.S_max <= 1 + 1e-9)
    # S + T = I: sigma_max(T) <= 1 + sigma_max(S)
    assert np.all(c.T_max <= 1 + c.S_max + 1e-9)


def test_sensitivity_is_the_pointwise_inverse_and_finite_on_an_undamped_plant():
    """S from the closed loop equals (I - G(jw) K(jw))^-1 computed pointwise (H-infinity
    controller, with feedthrough), and stays finite on an undamped plant, whose G is
    infinite at the grid points placed on its modes (it used to stop the study)."""
    from dataclasses import replace

    from smartbeam.study.frequency import study_omega

    study = paper_study()
    model = sb.assemble(study.beam)
    P = sb.plant(model)
    K = sb.hinfsyn(P, backoff=1.05).K
    c = sensitivity_curves(P, K, performance_weight(study, model), study)
    w = study_omega(study, model)
    G = sb.freqresp(P.sys[P.nz:, P.nw:], w)
    Kf = sb.freqresp(K, w)
    S = np.linalg.inv(np.eye(P.ny)[None] - np.einsum("ijw,jkw->wik", G, Kf))
    np.testing.assert_allclose(c.S_max, np.linalg.svd(S, compute_uv=False)[:, 0],
                               rtol=1e-8)
    undamped = replace(study.beam, damping=replace(study.beam.damping, ratios=(0.0, 0.0)))
    m0 = sb.assemble(undamped)
    P0 = sb.plant(m0)
    c0 = sensitivity_curves(P0, dvf_controller(20.0, P0.nu),
                            performance_weight(study, m0), study)
    assert np.all(np.isfinite(c0.S_max)) and np.all(c0.S_max <= 1 + 1e-9)   # passive DVF


def test_assumptions_are_generated_from_the_study():
    from dataclasses import replace

    from smartbeam.study.spec import DVFDesign, HinfDesign, LoadCase, Uncertainty

    s = paper_study()
    base = s.assumptions()
    assert any("u = 20 y" in a for a in base) and any("1e-5 m/V" in a for a in base)
    s5 = replace(s, dvf=DVFDesign(gain=5))
    text = " ".join(s5.assumptions())
    assert "u = 5 y" in text and "u = 20 y" not in text
    sv = replace(s, weights=replace(s.weights, voltage_weight=2e-6, sensor_noise=0.5))
    text = " ".join(sv.assumptions())
    assert "2e-6 m/V" in text and "1e-5 m/V" not in text and "0.5 V per patch" in text
    assert "500 V costs as much as 1 mm" in text
    su = replace(s, uncertainty=Uncertainty(mass=0.05, damping=0.2, stiffness=0.15))
    assert "+-5 % mass, +-20 % damping, +-15 % stiffness" in " ".join(su.assumptions())
    sh = replace(s, hinf=HinfDesign(backoff=1.2, setup="robust"))
    hinf = [a for a in sh.assumptions() if a.startswith("H-infinity")]
    assert len(hinf) == 1 and "1.2 times" in hinf[0] and "hinf.setup = 'robust'" in hinf[0]
    assert "H2 plant's channels" not in hinf[0]
    sl = replace(s, loads=(LoadCase("kick", "impulse", (("force", 3.0), ("duration", 2e-3))),))
    loads = [a for a in sl.assumptions() if a.startswith("Kick")]
    assert loads == ["Kick (impulse): 3 N at the free end for 2 ms (pulse length not in the "
                     "paper)."]
    assert not any(a.startswith(("Impulse", "Sinusoid", "White noise")) for a in sl.assumptions())


def test_assumptions_constant_is_the_paper_studys():
    from smartbeam.study.spec import ASSUMPTIONS

    assert ASSUMPTIONS == paper_study().assumptions()
    assert len(ASSUMPTIONS) == 17   # 16 + the Ks design


def test_library_errors_name_parameters_and_no_file_outside_the_project():
    from pathlib import Path

    from smartbeam.errors import ConfigError
    from smartbeam.report.write import parse_formats
    from smartbeam.sweep.run import run_sweep

    with pytest.raises(ConfigError) as e:
        run_sweep({"sweep": {"axes": {"uncertainty.stiffness": [0.1]}}}, None, workers=-1,
                  point_function=lambda s: {}, progress=False)
    assert e.value.field == "workers"
    with pytest.raises(ConfigError) as e:
        parse_formats("pdf")
    assert e.value.field == "formats"
    root = Path(__file__).resolve().parents[1]
    files = [*(root / "src").rglob("*.py"), *(root / "docs").glob("*.md"), root / "README.md"]
    assert [str(p) for p in files if "DESIGN.md" in p.read_text()] == []
    assert [str(p) for p in (root / "src").rglob("*.py")
            if 'ConfigError("--' in p.read_text() and p.name != "cli.py"] == []
