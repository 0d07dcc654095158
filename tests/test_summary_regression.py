"""The default study's summary against the stored one (``tests/data/summary_paper_study.json``).

A guard for changes that must not move a number: every non-float value equal, and every float
within 1e-12 relative (1e-300 absolute) when this process rounds as the one that stored the
file did (same ``provenance.numerics``: library versions, BLAS kernels, numpy's SIMD loops;
:mod:`smartbeam._numerics`). On another CPU the last bits differ and propagate by each
quantity's conditioning: then floats must agree within 1e-6 relative (1e-15 absolute, for
values that are zero up to round-off). Measured between two machines with the same
libraries (the file as first stored, and an AMD EPYC with AVX2 only): at most 2.2e-7, the real
part of the least damped closed-loop pole of the 64-element truth model under the Ks
controller (280 states), whose first-order error bound eps * cond(lambda) * ||A||_2 /
|Re lambda| = 2.2e-16 * 1.04 * 2.8e8 / 0.208 = 3.1e-7 is the largest of the summary's
quantities; the tolerance is 3x that. Peak frequencies of flat maxima move by about
sqrt(eps) (seen: 7e-8). A change of the code that moves a number by more than that fails on
any machine; one that moves it by less is caught on a machine that rounds like the one that
stored the file. Wall times (``timings_s``) and the platform record (``provenance``) are
skipped. Regenerate the stored file only for an intended, reviewed change of the numbers:
``python tests/data/make_summary.py`` (see ``tests/data/README.md``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from smartbeam.study.run import run_study
from smartbeam.study.spec import paper_study

STORED = Path(__file__).resolve().parent / "data" / "summary_paper_study.json"
SKIP = frozenset({"timings_s", "provenance"})
RTOL, ATOL = 1e-12, 1e-300          # same rounding: the same bits up to a last-digit wobble
RTOL_MACHINE, ATOL_MACHINE = 1e-6, 1e-15   # another CPU (see the module docstring)


def _compare(got, want, path: str, diffs: list[str], rtol: float = RTOL,
             atol: float = ATOL) -> None:
    if isinstance(want, dict):
        if not isinstance(got, dict):
            diffs.append(f"{path}: {type(got).__name__} != dict")
            return
        if set(got) - SKIP != set(want) - SKIP:
            diffs.append(f"{path}: keys {sorted(set(got) ^ set(want))} differ")
        for k in sorted((set(got) & set(want)) - SKIP):
            _compare(got[k], want[k], f"{path}.{k}", diffs, rtol, atol)
    elif isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            diffs.append(f"{path}: {got!r} != {want!r}")
            return
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _compare(g, w, f"{path}[{i}]", diffs, rtol, atol)
    elif isinstance(want, float) and not isinstance(want, bool):
        if not (isinstance(got, float | int) and not isinstance(got, bool)
                and math.isclose(got, want, rel_tol=rtol, abs_tol=atol)):
            diffs.append(f"{path}: {got!r} != {want!r}")
    elif got != want or type(got) is not type(want):
        diffs.append(f"{path}: {got!r} != {want!r}")


def test_compare_finds_a_change():
    diffs: list[str] = []
    _compare({"a": [1.0, "nan"], "timings_s": 1}, {"a": [1.0 + 1e-9, "nan"], "timings_s": 2},
             "", diffs)
    assert diffs == [".a[0]: 1.0 != 1.000000001"]


def test_compare_takes_the_machine_tolerance():
    diffs: list[str] = []
    _compare([1.0 + 1e-9, 5.5e-17], [1.0, 0.0], "", diffs, RTOL_MACHINE, ATOL_MACHINE)
    assert diffs == []
    _compare([1.0 + 1e-5], [1.0], "", diffs, RTOL_MACHINE, ATOL_MACHINE)
    assert diffs == ["[0]: 1.00001 != 1.0"]


def test_default_study_summary_matches_stored():
    want = json.loads(STORED.read_text())
    got = json.loads(json.dumps(run_study(paper_study()).summary()))
    same = got["provenance"].get("numerics") == want["provenance"].get("numerics")
    diffs: list[str] = []
    _compare(got, want, "summary", diffs, *((RTOL, ATOL) if same
                                            else (RTOL_MACHINE, ATOL_MACHINE)))
    where = ("this machine rounds as the stored file's did" if same else
             f"stored on '{want['provenance'].get('numerics')}', "
             f"run on '{got['provenance']['numerics']}'")
    assert not diffs, f"{len(diffs)} differences ({where}):\n" + "\n".join(diffs[:40])


@pytest.mark.parametrize("key", sorted(SKIP))
def test_skipped_keys_exist(key):
    assert key in json.loads(STORED.read_text())


def test_the_rounding_fingerprint_names_numpy_and_scipy_only():
    """Another package's BLAS (slycot bundles its own) does not change the fingerprint, so
    that a pytest process that imported it still compares at 1e-12."""
    from smartbeam._numerics import numerics_fingerprint

    before = numerics_fingerprint()
    pytest.importorskip("slycot")
    assert numerics_fingerprint() == before
    assert "numpy" in before and "simd" in before and "; blas " in before
