"""Configuration files and specification validation: every error names its field."""

import math
import subprocess
import sys
from dataclasses import replace

import pytest

import smartbeam as sb
from smartbeam.errors import ConfigError
from smartbeam.io.config import beam_from_dict, example_toml


def test_example_config_round_trips_to_the_paper_beam():
    import tomllib

    assert beam_from_dict(tomllib.loads(example_toml())) == sb.paper_beam()


def test_partial_file_takes_paper_values():
    spec = beam_from_dict({"beam": {"n_elements": 16, "length": 2.0}})
    assert spec.n_elements == 16 and spec.width == sb.paper_beam().width
    assert spec.patches[-1].end == 2.0  # patches follow the overridden length


@pytest.mark.parametrize("data, field", [
    ({"beam": {"thickness": -0.001}}, "beam.thickness"),
    ({"beam": {"width": 0.0}}, "beam.width"),
    ({"beam": {"length": math.nan}}, "beam.length"),
    ({"beam": {"length": 1023.0}}, "beam.length"),
    ({"beam": {"thickness": 2.0}}, "beam.thickness"),
    ({"beam": {"n_elements": 0}}, "beam.n_elements"),
    ({"beam": {"n_elements": 4.5}}, "beam.n_elements"),
    ({"beam": {"n_elements": "4"}}, "beam.n_elements"),
    ({"beam": {"theory": "bernoulli"}}, "beam.theory"),
    ({"beam": {"lenght": 1.0}}, "beam.lenght"),
    ({"materials": {}}, "materials"),
    ({"material": {"density": -1.0}}, "material.density"),
    ({"piezo": {"d31": 0.0}}, "piezo.d31"),
    ({"patches": [{"start": 0.5, "end": 2.0}]}, "patches[0].end"),
    ({"patches": [{"start": 0.5, "end": 0.2}]}, "patches[0].end"),
    ({"patches": [{"start": 0.0, "end": 0.5}, {"start": 0.4, "end": 0.6}]}, "patches[1].start"),
    ({"patches": [{"start": 0.0, "end": 0.5, "thickness": -1e-3}]}, "patches[0].thickness"),
    ({"damping": {"ratios": [0.01, -0.02]}}, "damping.ratios[1]"),
    ({"damping": {"kind": "viscous"}}, "damping.kind"),
])
def test_bad_values_raise_config_error_naming_the_field(data, field):
    with pytest.raises(sb.ConfigError) as info:
        beam_from_dict(data)
    assert info.value.field == field, str(info.value)
    assert str(info.value).startswith(field)


def test_dataclasses_validate_on_construction_and_replace():
    with pytest.raises(sb.ConfigError, match="beam.thickness"):
        replace(sb.paper_beam(), thickness=-1.0)
    with pytest.raises(sb.ConfigError, match="material.youngs_modulus"):
        sb.Material(youngs_modulus=float("inf"), density=1.0)
    with pytest.raises(sb.ConfigError, match="beam.width"):
        replace(sb.paper_beam(), width="wide")


def test_thick_euler_bernoulli_beam_warns_towards_timoshenko():
    with pytest.warns(UserWarning, match="timoshenko"):
        replace(sb.paper_beam(), thickness=0.2)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "smartbeam.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def test_cli_modes_prints_the_frequency_table():
    r = _cli("modes", "--elements", "8", "--count", "3")
    assert r.returncode == 0, r.stderr
    rows = [ln.split() for ln in r.stdout.splitlines() if ln.strip()[:1].isdigit()]
    f = [float(row[1]) for row in rows]
    ref = sb.assemble(sb.paper_beam(n_elements=8)).natural_frequencies(3)
    assert len(f) == 3 and all(abs(a - b) < 1e-5 * b for a, b in zip(f, ref, strict=True))


def test_more_modes_than_the_model_has_are_all_of_them_with_a_warning():
    r = _cli("modes", "--count", "1000")
    rows = [ln for ln in r.stdout.splitlines() if ln.strip()[:1].isdigit()]
    assert r.returncode == 0 and len(rows) == 8
    assert r.stderr.strip() == ("smartbeam: warning: the model has 8 modes (8 free DOFs); "
                                "showing all of them, not 1000")


@pytest.mark.parametrize("n", [-1, 0, 2.5, "3", True])
def test_mode_count_must_be_a_positive_integer(n):
    """natural_frequencies(-1) used to return all modes but the last, silently."""
    model = sb.assemble(sb.paper_beam())
    for f in (model.natural_frequencies, model.mode_shapes):
        with pytest.raises(ConfigError, match="positive integer"):
            f(n)


def test_cli_no_command_prints_the_usage_on_stderr_with_exit_2():
    r = _cli()
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.startswith("usage:") and "a command is required" in r.stderr


def test_cli_bad_file_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam]\nthickness = -0.001\n")
    r = _cli("modes", str(bad))
    assert r.returncode == 2
    assert r.stderr.strip() == "smartbeam: error: beam.thickness = -0.001: must be > 0 (m)"
    broken = tmp_path / "broken.toml"
    broken.write_text("[beam\n")
    r = _cli("modes", str(broken))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "not valid TOML" in r.stderr
    r = _cli("modes", str(tmp_path / "missing.toml"))
    assert r.returncode == 2 and "cannot be read" in r.stderr
    r = _cli("modes", "--elements", "x")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_cli_config_example_is_valid_toml(tmp_path):
    r = _cli("config", "--example")
    assert r.returncode == 0
    f = tmp_path / "paper.toml"
    f.write_text(r.stdout)
    r2 = _cli("modes", str(f), "--count", "2")
    assert r2.returncode == 0, r2.stderr


def test_import_is_light():
    code = ("import sys, smartbeam as sb; sb.plant; m = sb.assemble(sb.paper_beam()); "
            "heavy = [k for k in ('control', 'matplotlib', 'pydantic', 'dask', 'xarray') "
            "if k in sys.modules]; print(heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_study_example_round_trips_and_tables_validate():
    import tomllib

    from smartbeam.io.study_config import example_study_toml, study_from_dict
    from smartbeam.study.spec import paper_study

    assert study_from_dict(tomllib.loads(example_study_toml())) == paper_study()
    for data, field in [
        ({"uncertainty": {"mass": 1.5}}, "uncertainty.mass"),
        ({"hinf": {"backoff": 0.5}}, "hinf.backoff"),
        ({"hinf": {"backof": 1.1}}, "hinf.backof"),
        ({"analysis": {"band_rad_s": [10.0, 1.0]}}, "analysis.band_rad_s"),
        ({"loads": {"kick": {"kind": "impulse", "forc": 1.0}}}, "loads.kick.forc"),
        ({"loads": {"kick": {"kind": "hammer"}}}, "loads.kick.kind"),
        ({"loads": {"kick": {"kind": "impulse", "duration": -1.0}}}, "loads.kick.duration"),
        ({"weights": {"performance": "fast"}}, "weights.performance"),
    ]:
        with pytest.raises(sb.ConfigError) as info:
            study_from_dict(data)
        assert info.value.field == field, str(info.value)


@pytest.mark.parametrize("analysis, field", [
    ({"band_rad_s": [1.0, 2.0, 3.0]}, "analysis.band_rad_s"),
    ({"band_rad_s": [1.0]}, "analysis.band_rad_s"),
    ({"n_frequencies": 100_000_000}, "analysis.n_frequencies"),
    ({"samples": 1_000_000_000}, "analysis.samples"),
    ({"truth_elements": 1_000_000}, "analysis.truth_elements"),
    ({"convergence_elements": [4, 1_000_000]}, "analysis.convergence_elements[1]"),
    ({"dt": 1e-12}, "analysis.dt"),
])
def test_study_analysis_limits_name_the_analysis_field(analysis, field):
    """Found by a new-user review: these crashed (unpacking, out of memory) or were reported
    as beam.n_elements / dt after the model and design phases."""
    from smartbeam.io.study_config import study_from_dict

    with pytest.raises(sb.ConfigError) as info:
        study_from_dict({"analysis": analysis})
    assert info.value.field == field, str(info.value)


@pytest.mark.parametrize("load, field", [
    ({"kind": "impulse", "node": 100}, "loads.tap.node"),
    ({"kind": "impulse", "node": 0}, "loads.tap.node"),        # the clamped node
    ({"kind": "sinusoid", "amplitude": 1.0, "frequency": 3.0, "nodes": [1, 99]},
     "loads.tap.nodes"),
])
def test_load_nodes_are_checked_on_the_design_mesh_before_the_designs(load, field):
    from smartbeam.io.study_config import study_from_dict
    from smartbeam.study.run import _check_loads

    s = study_from_dict({"loads": {"tap": load}})
    with pytest.raises(sb.ConfigError) as info:
        _check_loads(s, sb.assemble(s.beam))
    assert info.value.field == field, str(info.value)


def test_load_case_fields_missing_or_unknown_are_named():
    from smartbeam.study.spec import LoadCase

    with pytest.raises(sb.ConfigError) as info:
        LoadCase("tap", "sinusoid", (("frequency", 3.0),)).build()
    assert info.value.field == "loads.tap.amplitude" and "required" in str(info.value)
    with pytest.raises(sb.ConfigError) as info:
        LoadCase("tap", "impulse", (("force", 1.0), ("frequency", 3.0))).build()
    assert info.value.field == "loads.tap.frequency" and "not a field" in str(info.value)
