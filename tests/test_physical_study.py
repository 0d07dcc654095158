"""[uncertainty.physical] in the study TOML, the CLI's handling of bad input, and the report's
"which parameter matters" table (reduced study, stubbed mu as in test_report)."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace

import pytest

from smartbeam.cli import main
from smartbeam.errors import ConfigError
from smartbeam.io.study_config import load_study, study_from_dict, study_to_dict
from smartbeam.io.toml import dumps
from test_report import fast_mu_stubs, small_study

PHYS = {"piezo.d31": 0.2, "beam.tip_mass": {"half_width": 0.005}}


def test_toml_physical_table_defaults_and_round_trip():
    s = study_from_dict({"beam": {"tip_mass": 0.005}, "uncertainty": {"physical": PHYS}})
    u = s.uncertainty
    assert (u.mass, u.damping, u.stiffness, u.combine) == (0.0, 0.0, 0.0, False)
    assert u.physical_uncertainty().paths == ("piezo.d31", "beam.tip_mass")
    assert any(a.startswith("Physical uncertainty") and "piezo.d31" in a
               for a in s.assumptions())
    d = study_to_dict(s)
    assert d["uncertainty"]["physical"] == PHYS and "combine" not in d["uncertainty"]
    assert study_from_dict(d) == s
    c = study_from_dict({"beam": {"tip_mass": 0.005},
                         "uncertainty": {"physical": PHYS, "combine": True}})
    assert c.uncertainty.mass == 0.1 and isinstance(c.uncertainty.for_plant(), tuple)
    assert "combine" not in study_to_dict(small_study())["uncertainty"]     # default unchanged
    assert "physical" not in study_to_dict(small_study())["uncertainty"]


@pytest.mark.parametrize("table, field", [
    ({"uncertainty": {"physical": {"piezo.d3": 0.2}}}, "piezo.d3"),                # unknown
    ({"uncertainty": {"physical": {"piezo.d31": 0.0}}}, "piezo.d31"),              # empty
    ({"uncertainty": {"physical": {"material.density": 1.5}}}, "material.density"),  # < 0
    ({"uncertainty": {"physical": {"beam.sensor_gain": {"half_width": 2e4}}}},
     "beam.sensor_gain"),                                                          # gain <= 0
    ({"uncertainty": {"stiffness": 0.1, "physical": {"piezo.d31": 0.2}}},
     "uncertainty.stiffness"),                                                     # both kinds
])
def test_bad_input_library_and_cli(table, field, tmp_path, capsys):
    with pytest.raises(ConfigError) as e:
        study_from_dict(table)
    assert e.value.field == field
    p = tmp_path / "bad.toml"
    p.write_text(dumps(table))
    out = tmp_path / "out"
    assert main(["run", str(p), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    assert not out.exists() and [q.name for q in tmp_path.iterdir()] == ["bad.toml"]


def test_report_has_the_parameter_table(tmp_path, monkeypatch, capsys):
    fast_mu_stubs(monkeypatch)
    s = small_study()
    d = study_to_dict(replace(s, beam=replace(s.beam, tip_mass=0.005)))
    d["loads"] = {"impulse": d["loads"]["impulse"]}
    d["uncertainty"] = {"physical": PHYS}
    p = tmp_path / "phys.toml"
    p.write_text(dumps(d))
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["run", str(p), "-o", str(out), "--quiet", "--format", "html,json"]) == 0
    data = json.loads((out / "summary.json").read_text())
    assert set(data["parameter_margins"]["H2"]) == set(PHYS)
    html = (out / "report.html").read_text()
    assert "Which parameter matters" in html and "all together" in html
    assert (out / "figures" / "parameter_margins.png").exists()
    # the study.toml written back quotes the dotted keys
    assert load_study(out / "study.toml").uncertainty.physical_uncertainty().ranges == PHYS
