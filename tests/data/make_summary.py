"""Regenerate ``summary_paper_study.json``: the stored summary of the default study.

Run from the project root (only when a change of the numbers is intended and reviewed)::

    python tests/data/make_summary.py
"""

from __future__ import annotations

import json
from pathlib import Path

from smartbeam.study.run import run_study
from smartbeam.study.spec import paper_study

HERE = Path(__file__).resolve().parent

if __name__ == "__main__":
    summary = run_study(paper_study()).summary()
    path = HERE / "summary_paper_study.json"
    path.write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    print(f"wrote {path}")
