"""The default study's summary against the stored one (``tests/data/summary_paper_study.json``).

A guard for changes that must not move a number: every float within 1e-12 relative (1e-300
absolute), every other value equal. Wall times (``timings_s``) and the platform record
(``provenance``) are skipped. Regenerate the stored file only for an intended, reviewed change
of the numbers: ``python tests/data/make_summary.py`` (see ``tests/data/README.md``).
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
RTOL, ATOL = 1e-12, 1e-300


def _compare(got, want, path: str, diffs: list[str]) -> None:
    if isinstance(want, dict):
        if not isinstance(got, dict):
            diffs.append(f"{path}: {type(got).__name__} != dict")
            return
        if set(got) - SKIP != set(want) - SKIP:
            diffs.append(f"{path}: keys {sorted(set(got) ^ set(want))} differ")
        for k in sorted((set(got) & set(want)) - SKIP):
            _compare(got[k], want[k], f"{path}.{k}", diffs)
    elif isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            diffs.append(f"{path}: {got!r} != {want!r}")
            return
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _compare(g, w, f"{path}[{i}]", diffs)
    elif isinstance(want, float) and not isinstance(want, bool):
        if not (isinstance(got, float | int) and not isinstance(got, bool)
                and math.isclose(got, want, rel_tol=RTOL, abs_tol=ATOL)):
            diffs.append(f"{path}: {got!r} != {want!r}")
    elif got != want or type(got) is not type(want):
        diffs.append(f"{path}: {got!r} != {want!r}")


def test_compare_finds_a_change():
    diffs: list[str] = []
    _compare({"a": [1.0, "nan"], "timings_s": 1}, {"a": [1.0 + 1e-9, "nan"], "timings_s": 2},
             "", diffs)
    assert diffs == [".a[0]: 1.0 != 1.000000001"]


def test_default_study_summary_matches_stored():
    want = json.loads(STORED.read_text())
    got = json.loads(json.dumps(run_study(paper_study()).summary()))
    diffs: list[str] = []
    _compare(got, want, "summary", diffs)
    assert not diffs, f"{len(diffs)} differences:\n" + "\n".join(diffs[:40])


@pytest.mark.parametrize("key", sorted(SKIP))
def test_skipped_keys_exist(key):
    assert key in json.loads(STORED.read_text())
