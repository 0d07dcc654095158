"""New model inputs (issue #17, item 1): the tip mass/inertia and the per-patch d31 override."""

import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize

import smartbeam as sb
from smartbeam.io.config import beam_from_dict
from smartbeam.io.study_config import example_study_toml, study_from_dict, study_to_dict
from smartbeam.io.toml import dumps
from smartbeam.study.spec import paper_study


def _bare(**kw) -> sb.SmartBeam:
    base = sb.paper_beam()
    return sb.SmartBeam(length=base.length, width=base.width, thickness=base.thickness,
                        material=base.material, **kw)


def _dense(a):
    return a.toarray() if hasattr(a, "toarray") else np.asarray(a)


def _analytic_f1(spec: sb.SmartBeam) -> float:
    """First frequency (Hz) of an Euler-Bernoulli cantilever with a tip point mass."""
    rhoA = spec.material.density * spec.width * spec.thickness
    EI = spec.material.youngs_modulus * spec.width * spec.thickness**3 / 12.0
    ratio = spec.tip_mass / (rhoA * spec.length)

    def f(bl):
        return (1.0 + math.cos(bl) * math.cosh(bl)
                + ratio * bl * (math.cos(bl) * math.sinh(bl) - math.sin(bl) * math.cosh(bl)))

    bl = scipy.optimize.brentq(f, 0.1, 1.9, xtol=1e-15, rtol=1e-15)
    beta = bl / spec.length
    return beta**2 * math.sqrt(EI / rhoA) / (2.0 * math.pi)


@pytest.mark.parametrize("ratio", [0.0, 0.2, 1.0, 5.0])
def test_cantilever_with_tip_mass_matches_the_analytic_first_frequency(ratio):
    base = _bare(n_elements=64)
    m_t = ratio * base.material.density * base.width * base.thickness * base.length
    spec = replace(base, tip_mass=m_t)
    f1 = float(sb.assemble(spec).natural_frequencies(1)[0])
    assert f1 == pytest.approx(_analytic_f1(spec), rel=1e-4)


@pytest.mark.parametrize("theory", ["euler-bernoulli", "timoshenko"])
def test_zero_tip_mass_leaves_the_mass_matrix_bit_identical(theory):
    spec = sb.paper_beam(n_elements=8, theory=theory)
    explicit = replace(spec, tip_mass=0.0, tip_inertia=0.0)
    M0, M1 = _dense(sb.assemble(spec).M), _dense(sb.assemble(explicit).M)
    assert np.array_equal(M0, M1)


@pytest.mark.parametrize("theory", ["euler-bernoulli", "timoshenko"])
def test_tip_mass_and_inertia_add_exactly_at_the_tip_dofs(theory):
    spec = sb.paper_beam(n_elements=8, theory=theory)
    m_t, j_t = 0.0123, 4.5e-5
    m0 = sb.assemble(spec)
    m1 = sb.assemble(replace(spec, tip_mass=m_t, tip_inertia=j_t))
    M0, M1 = _dense(m0.M), _dense(m1.M)
    last = m0.nodes.size - 1
    iw = m0.dof_labels.index((last, "w"))
    it = m0.dof_labels.index((last, "theta"))
    assert M1[iw, iw] == M0[iw, iw] + m_t
    assert M1[it, it] == M0[it, it] + j_t
    D = M1.copy()
    D[iw, iw], D[it, it] = M0[iw, iw], M0[it, it]
    assert np.array_equal(D, M0)
    assert np.array_equal(_dense(m1.K), _dense(m0.K))


def test_tip_mass_on_a_sparse_model():
    spec = _bare(n_elements=400)
    M0 = sb.assemble(spec).M
    M1 = sb.assemble(replace(spec, tip_mass=0.5)).M
    assert not isinstance(M0, np.ndarray)  # above DENSE_LIMIT: sparse
    diff = (M1 - M0).toarray()
    n = diff.shape[0]
    assert np.count_nonzero(diff) == 1 and diff[n - 2, n - 2] == pytest.approx(0.5, rel=1e-12)


def test_patch_d31_override_scales_only_that_patch():
    spec = sb.paper_beam(n_elements=8)
    d = spec.piezo.d31
    patches = list(spec.patches)
    patches[1] = replace(patches[1], d31=2.0 * d)
    m0 = sb.assemble(spec)
    m1 = sb.assemble(replace(spec, patches=tuple(patches)))
    B0, B1 = m0.actuator_matrix, m1.actuator_matrix
    C0, C1 = m0.sensor_charge_matrix, m1.sensor_charge_matrix
    assert np.array_equal(B1[:, 1], 2.0 * B0[:, 1]) and np.any(B0[:, 1])
    assert np.array_equal(C1[1], 2.0 * C0[1]) and np.any(C0[1])
    others = [0, 2, 3]
    assert np.array_equal(B1[:, others], B0[:, others])
    assert np.array_equal(C1[others], C0[others])
    assert np.array_equal(_dense(m1.M), _dense(m0.M))
    assert np.array_equal(_dense(m1.K), _dense(m0.K))
    # the override equal to the material's value changes nothing
    patches[1] = replace(patches[1], d31=d)
    m2 = sb.assemble(replace(spec, patches=tuple(patches)))
    assert np.array_equal(m2.actuator_matrix, B0)
    assert np.array_equal(m2.sensor_charge_matrix, C0)


TWO = [{"start": 0.0, "end": 0.5}, {"start": 0.5, "end": 1.0}]


@pytest.mark.parametrize("data, field, value", [
    ({"beam": {"tip_mass": -0.01}}, "beam.tip_mass", -0.01),
    ({"beam": {"tip_mass": math.inf}}, "beam.tip_mass", math.inf),
    ({"beam": {"tip_mass": True}}, "beam.tip_mass", True),
    ({"beam": {"tip_inertia": -1e-6}}, "beam.tip_inertia", -1e-6),
    ({"beam": {"tip_mass": 0.01, "boundary": "simply-supported"}}, "beam.tip_mass", 0.01),
    ({"beam": {"tip_inertia": 1e-6, "boundary": "clamped-clamped"}}, "beam.tip_inertia", 1e-6),
    ({"patches": [TWO[0], {**TWO[1], "d31": 0.0}]}, "patches[1].d31", 0.0),
    ({"patches": [TWO[0], {**TWO[1], "d31": math.nan}]}, "patches[1].d31", None),
    ({"patches": [TWO[0], {**TWO[1], "d31": 1e-3}]}, "patches[1].d31", 1e-3),
    ({"patches": [TWO[0], {**TWO[1], "d31": "big"}]}, "patches[1].d31", "big"),
])
def test_bad_values_name_the_field(data, field, value):
    with pytest.raises(sb.ConfigError) as info:
        beam_from_dict(data)
    assert info.value.field == field, str(info.value)
    if value is not None:
        assert info.value.value == value
    assert str(info.value).startswith(field)


def test_dataclasses_validate_the_new_fields():
    with pytest.raises(sb.ConfigError, match=r"beam\.tip_mass"):
        replace(sb.paper_beam(), tip_mass=-1.0)
    with pytest.raises(sb.ConfigError, match=r"patch\.d31"):
        sb.PiezoPatch(0.0, 0.1, 0.01, 0.001, d31=0.0)


def test_toml_loads_the_new_inputs_and_round_trips():
    text = ("[beam]\ntip_mass = 0.01\ntip_inertia = 2.5e-6\n\n"
            "[[patches]]\nstart = 0.0\nend = 0.5\n\n"
            "[[patches]]\nstart = 0.5\nend = 1.0\nd31 = -2.0e-10\n")
    study = study_from_dict(tomllib.loads(text))
    assert study.beam.tip_mass == 0.01 and study.beam.tip_inertia == 2.5e-6
    assert study.beam.patches[0].d31 is None and study.beam.patches[1].d31 == -2.0e-10
    again = study_from_dict(tomllib.loads(dumps(study_to_dict(study))))
    assert again == study
    # the default study still round-trips and writes no d31 for the patches
    d = study_to_dict(paper_study())
    assert all("d31" not in p for p in d["patches"])
    assert d["beam"]["tip_mass"] == 0.0 and d["beam"]["tip_inertia"] == 0.0


def test_example_documents_the_new_inputs():
    text = example_study_toml()
    assert "tip_mass = 0.0  # kg" in text and "tip_inertia = 0.0  # kg m^2" in text
    assert "d31 = -2.0e-10" in text and "override piezo.d31" in text
    assert study_from_dict(tomllib.loads(text)) == paper_study()


def test_report_model_section_mentions_set_inputs():
    from smartbeam.report.html import _model_inputs

    spec = sb.paper_beam()
    assert _model_inputs(spec) == ""
    patches = list(spec.patches)
    patches[2] = replace(patches[2], d31=-2e-10)
    spec = replace(spec, tip_mass=0.01, tip_inertia=1e-6, patches=tuple(patches))
    text = _model_inputs(spec)
    assert "tip mass of 0.01 kg" in text and "1e-06 kg m" in text
    assert "d31 = -2e-10 m/V on patch pair 3" in text
