"""The study's mu-synthesis controller ("mu", off by default) and worst-case gains."""

from __future__ import annotations

import pytest

from smartbeam.errors import ConfigError
from smartbeam.io.study_config import study_from_dict
from smartbeam.study.run import RP_SPEC, _worst_case_claims
from smartbeam.study.spec import MusynDesign, paper_study


def test_musyn_is_off_by_default_and_validated():
    assert not paper_study().musyn.enabled
    s = study_from_dict({"musyn": {"enabled": True, "level": 1.3, "order": 0}})
    assert s.musyn.enabled and s.musyn.level == 1.3 and s.musyn.order == 0
    assert any(a.startswith("mu-synthesis") for a in s.assumptions())
    with pytest.raises(ConfigError, match="musyn.level"):
        MusynDesign(level=0.9)
    with pytest.raises(ConfigError, match="musyn.max_iter"):
        study_from_dict({"musyn": {"max_iter": 0}})


class _W:
    def __init__(self, lo, hi):
        self.lower, self.upper = lo, hi


def test_worst_case_claims_follow_the_specification():
    g = 2.0
    claims = _worst_case_claims({"a": _W(2.0, 2.1), "b": _W(2.3, 2.4), "c": _W(2.1, 2.3)}, g)
    verdicts = {c.text.split(":")[0]: c.verdict for c in claims}
    assert RP_SPEC == 1.1
    assert verdicts == {"a": "holds", "b": "fails", "c": "undecided"}


@pytest.mark.slow
def test_robust_performance_example_designs_a_certified_mu_controller():
    from pathlib import Path

    from smartbeam.io.study_config import load_study
    from smartbeam.study.run import run_study

    study = load_study(Path(__file__).resolve().parents[1] / "examples"
                       / "robust-performance.toml")
    r = run_study(study)
    assert not r.errors
    mu = r.musyn
    assert mu.mu_upper < 1 and mu.reduced.stable and mu.reduced.mu_upper < 1
    wc = {k: (w.lower / r.gamma_opt, w.upper / r.gamma_opt) for k, w in r.worst_case.items()}
    # the nominal plant is in the box: no controller does better than gamma_opt; the mu
    # controller's certified worst case is no worse than the H-infinity controller's
    assert all(lo >= 1.0 - 1e-6 for lo, _ in wc.values())
    assert wc["mu"][1] <= wc["Hinf"][1]
