"""The study's Ks controller (paper Section 3.5) and the best possible performance levels."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import smartbeam as sb
from smartbeam.errors import ConfigError
from smartbeam.io.study_config import example_study_toml, study_from_dict
from smartbeam.study.controllers import design_controllers, sensor_plant
from smartbeam.study.frequency import performance_weight
from smartbeam.study.limits import performance_limits
from smartbeam.study.run import _nominal_verdict
from smartbeam.study.spec import KsDesign, paper_study


@pytest.fixture(scope="module")
def setup():
    study = paper_study()
    model = sb.assemble(study.beam)
    w = study.weights
    P = sb.plant(model, voltage_weight=w.voltage_weight, sensor_noise=w.sensor_noise)
    weight = performance_weight(study, model)
    errors: dict = {}
    d = design_controllers(study, P, None, errors, weight)
    return study, model, P, weight, d, errors


def test_ks_loop_recomputed_independently_equals_achieved(setup):
    study, _, P, weight, d, errors = setup
    assert not errors
    r = d["ks"]
    K = ct.ss(*[np.asarray(x) for x in (r.K.A, r.K.B, r.K.C, r.K.D)])
    G = ct.ss(*sensor_plant(P))
    # u = K (y + d) in positive feedback: S = (I - G K)^-1 from d to y + d; K S from d to u
    n = G.noutputs
    eye = ct.ss(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((n, 0)), np.eye(n))
    S = ct.feedback(eye, G * K, sign=+1)
    KS = K * S
    wp = ct.tf2ss(weight)
    Wp = ct.append(*([wp] * n))
    top, bot = ct.ss(Wp * S), ct.ss(KS) * (1.0 / study.ks.effort)
    A = np.block([[top.A, np.zeros((top.nstates, bot.nstates))],
                  [np.zeros((bot.nstates, top.nstates)), bot.A]])
    B = np.vstack([top.B, bot.B])
    C = np.block([[top.C, np.zeros((top.noutputs, bot.nstates))],
                  [np.zeros((bot.noutputs, top.nstates)), bot.C]])
    D = np.vstack([top.D, bot.D])
    assert np.max(np.linalg.eigvals(A).real) < 0          # stable (non-minimal) loop
    norm, _ = sb.hinfnorm((A, B, C, D))
    assert norm == pytest.approx(r.achieved, rel=1e-6)
    assert r.achieved <= r.gamma * (1 + r.rtol)
    assert r.gamma == pytest.approx(study.ks.backoff * r.gamma_opt, rel=1e-9)


def test_best_possible_brackets_and_the_paper_weight_proof(setup):
    study, model, P, _, d, _ = setup
    lim = performance_limits(study, P, model)
    paper, vib = lim["paper"], lim["vibration"]
    # Eq. 3.26: S(0) = I with the rate sensor, |w_p(0)| = 1000 (analytic, independent of K)
    assert paper.analytic == pytest.approx(1000.0, rel=1e-9)
    assert paper.lower == pytest.approx(1000.0, rel=1e-3)
    assert paper.lower <= paper.achieved
    # the study's Ks reaches (backed off) no better than the optimal design
    assert vib.lower <= vib.achieved <= d["ks"].achieved * (1 + 1e-9)
    assert vib.analytic < 1e-9            # the band-pass has w_p(0) = 0: no plant-forced bound


def test_verdicts_follow_the_limits(setup):
    study, model, P, _, _, _ = setup
    lim = performance_limits(study, P, model)
    v, why = _nominal_verdict(lim["paper"], 500.0)
    assert v == "impossible" and "S(0) = I" in why
    v, why = _nominal_verdict(lim["vibration"], 500.0)
    assert v == "impossible" and "500 V" in why


def test_ks_study_fields_validated_and_in_toml():
    assert study_from_dict({"ks": {"effort": 250.0}}).ks.effort == 250.0
    with pytest.raises(ConfigError, match="ks.effort"):
        KsDesign(effort=-1.0)
    with pytest.raises(ConfigError, match="ks.backoff"):
        study_from_dict({"ks": {"backoff": 0.5}})
    assert "[ks]" in example_study_toml()


def test_each_design_is_announced_as_it_is_made(setup):
    """``on_design`` (the study starts a controller's mu-analyses from it) sees every
    controller once, in design order, with the K and error that the result holds."""
    study, model, P, weight, d, _ = setup
    seen = []
    again = design_controllers(study, P, None, {}, weight,
                               on_design=lambda name, K, err: seen.append((name, K, err)))
    assert [name for name, _, _ in seen] == list(again["controllers"]) == list(d["controllers"])
    assert [name for name, _, _ in seen] == ["none", "DVF", "H2", "Hinf", "Ks"]
    for name, K, err in seen:
        assert again["controllers"][name] == (K, err)
    assert type(again["controllers"]) is dict
