"""Results are read-only all the way down, still pickle, and failures are values."""

from __future__ import annotations

import dataclasses
import pickle
from types import MappingProxyType

import numpy as np
import pytest

import smartbeam as sb
from smartbeam.errors import ConvergenceError, Failure, InfeasibleError


@pytest.fixture(scope="module")
def results():
    model = sb.assemble(sb.paper_beam()).reduced(2)
    P = sb.plant(model)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    h2 = sb.h2syn(P)
    hinf = sb.hinfsyn(P, backoff=1.05)
    M = np.array([[1.0, 2.0], [0.5, -1.0]])
    return {"model": model, "plant": P, "uncertain": up, "h2": h2, "hinf": hinf,
            "margin": sb.robstab(up, h2.K),
            "mu": sb.mussv(M, [sb.RealRepeated(1), sb.ComplexFull(1, 1)]),
            "mu_response": sb.mu_response((-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))),
                                          [sb.ComplexRepeated(1), sb.ComplexRepeated(1)],
                                          omega=np.logspace(-1, 1, 5), refine=False),
            "sim": sb.simulate(model, sb.Impulse(), h2.K, t_end=0.01)}


def _arrays(r):
    return {f.name: getattr(r, f.name) for f in dataclasses.fields(r)
            if isinstance(getattr(r, f.name), np.ndarray) and getattr(r, f.name).size}


def _mappings(r):
    return {f.name: getattr(r, f.name) for f in dataclasses.fields(r)
            if isinstance(getattr(r, f.name), MappingProxyType | dict)}


@pytest.mark.parametrize("name", ["model", "plant", "uncertain", "h2", "hinf", "margin",
                                  "mu", "mu_response", "sim"])
def test_results_are_read_only_and_pickle(results, name):
    r = results[name]
    arrays = _arrays(r)
    assert arrays or name in ("plant", "uncertain", "mu")
    for a in arrays.values():
        with pytest.raises(ValueError):
            a.flat[0] = 0.0
    field = dataclasses.fields(r)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(r, field, None)
    for k, d in _mappings(r).items():
        if k.startswith("_"):
            continue
        assert isinstance(d, MappingProxyType), k
        with pytest.raises(TypeError):
            d["new"] = 1
    back = pickle.loads(pickle.dumps(r))
    assert type(back) is type(r)
    for k, a in _arrays(back).items():
        assert np.array_equal(a, arrays[k], equal_nan=True) and not a.flags.writeable
    for k, d in _mappings(back).items():
        if not k.startswith("_"):
            assert isinstance(d, MappingProxyType) and d.keys() == _mappings(r)[k].keys()


def test_nested_mappings_and_parts_are_read_only(results):
    hinf, m = results["hinf"], results["margin"]
    assert isinstance(hinf.lower_bounds, MappingProxyType)
    for d in (m.destabilizing, m.verification):
        if d is not None:
            assert isinstance(d, MappingProxyType)
            for v in d.values():
                if isinstance(v, np.ndarray):
                    assert not v.flags.writeable
    for v in results["uncertain"].factors.values():
        assert not v.flags.writeable
    b = results["mu"]
    for a in (b.scalings.D_left, b.scalings.D_right, b.scalings.G, b.perturbation):
        assert not a.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        b._state[0].lam = 0.0


def test_built_statespace_arrays_are_read_only_and_usable(results):
    import control as ct

    P, h2 = results["plant"], results["h2"]
    for sys in (h2.K, h2.closed_loop, P.sys, results["uncertain"].sys):
        for k in "ABCD":
            assert not getattr(sys, k).flags.writeable
    with pytest.raises(ValueError):
        h2.K.A[0, 0] = 1.0
    assert np.all(ct.poles(h2.closed_loop).real < 0)
    cl = P.sys.lft(h2.K, P.nu, P.ny)
    assert np.allclose(np.sort_complex(ct.poles(cl)), np.sort_complex(ct.poles(h2.closed_loop)))
    ct.frequency_response(h2.K, [1.0, 10.0])
    ct.feedback(h2.K, h2.K)


def test_caller_arrays_keep_their_flags():
    A = np.array([[-1.0]])
    B, C, D = np.ones((1, 2)), np.ones((2, 1)), np.zeros((2, 2))
    from smartbeam.systems._ss import recipe

    r = recipe(A, B, C, D)
    assert A.flags.writeable and not r.A.flags.writeable
    A[0, 0] = -2.0                     # the caller's array is still the caller's


def test_failure_keeps_the_text_and_the_fields():
    e = InfeasibleError("hinfsyn: gamma = 0.5 is not achievable", gamma=0.5, lower_bound=0.1,
                        stage="X")
    f = Failure.from_exception(e)
    assert (f.kind, f.message) == ("InfeasibleError", str(e))
    assert str(f) == "InfeasibleError: hinfsyn: gamma = 0.5 is not achievable"
    assert dict(f.fields) == {"gamma": 0.5, "lower_bound": 0.1, "stage": "X"}
    with pytest.raises(TypeError):
        f.fields["gamma"] = 1.0
    back = pickle.loads(pickle.dumps(f))
    assert (back.kind, back.message, dict(back.fields)) == (f.kind, f.message, dict(f.fields))
    c = ConvergenceError("stopped", iterations=3, elapsed=1.5, last=(1.0, 2.0))
    assert dict(Failure.from_exception(c).fields) == {"iterations": 3, "elapsed": 1.5,
                                                       "last": (1.0, 2.0)}
    assert str(ConvergenceError("plain")) == "plain"          # positional message as before
    cfg = Failure.from_exception(sb.ConfigError("beam.length", -1.0, "must be > 0"))
    assert cfg.fields["field"] == "beam.length" and cfg.fields["value"] == -1.0


def test_a_failed_analysis_is_stored_as_a_failure():
    from smartbeam.study.mu_phase import mu_analyses
    from smartbeam.study.result import error_texts
    from smartbeam.study.spec import paper_study

    model = sb.assemble(sb.paper_beam()).reduced(2)
    up = sb.uncertain_plant(model, sb.ParametricUncertainty(mass=0.1, damping=0.3,
                                                            stiffness=0.1))
    K = sb.h2syn(sb.plant(model)).K
    errors: dict = {}
    rs, _, perf = mu_analyses(up, {"H2": K}, "not a weight", paper_study().analysis, errors,
                              workers=1)
    f = perf["H2"]
    assert isinstance(f, Failure) and errors["robust_performance.H2"] is f
    fi = f.fields
    assert f.kind == "ConfigError" and (fi["field"], fi["value"]) == ("weight", "str")
    assert f.message == f"{fi['field']} = {fi['value']!r}: {fi['reason']}"
    assert error_texts(errors) == {"robust_performance.H2": f.message}
    assert not isinstance(rs["H2"], Failure)


def test_every_error_pickles_with_its_message_and_fields():
    """A ConfigError did not unpickle (its __init__ takes field, value, reason): raised in a
    worker process or a Dask task it could not reach the caller."""
    from smartbeam.errors import NO_VALUE, AssumptionError, ConfigError

    errors = [ConfigError("beam.thickness", -1.0, "must be > 0"),
              ConfigError("patches[9].d31", NO_VALUE, "the beam has 4 patches"),
              InfeasibleError("below gamma_opt", gamma=0.1, lower_bound=0.2, stage="riccati"),
              ConvergenceError("stopped", iterations=3, elapsed=1.5, last=(1.0, 2.0)),
              AssumptionError("D12 rank")]
    for e in errors:
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is type(e) and str(back) == str(e)
        assert dict(back.fields) == dict(e.fields)
    assert pickle.loads(pickle.dumps(errors[1])).value is NO_VALUE
    assert str(errors[1]) == "patches[9].d31: the beam has 4 patches"
