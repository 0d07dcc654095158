"""`smartbeam run`: outputs, exit codes, atomic OUTDIR, Ctrl-C (reduced study, stubbed mu)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings

import pytest

from smartbeam.cli import main
from smartbeam.io.study_config import study_to_dict
from smartbeam.io.toml import dumps
from test_report import SUMMARY_PATHS, _get, fast_mu_stubs, small_study


@pytest.fixture(scope="module")
def study_toml(tmp_path_factory):
    s = small_study()
    d = study_to_dict(s)
    d["loads"] = {"impulse": d["loads"]["impulse"]}       # one load keeps the test fast
    p = tmp_path_factory.mktemp("study") / "small.toml"
    p.write_text(dumps(d))
    return p


@pytest.fixture
def stubs(monkeypatch):
    fast_mu_stubs(monkeypatch)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def test_run_writes_every_default_output(study_toml, tmp_path, stubs, capsys):
    out = tmp_path / "out"
    assert main(["run", str(study_toml), "-o", str(out), "--quiet"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["figures", "report.html", "results.mat", "study.toml", "summary.json"]
    assert capsys.readouterr().out.strip() == str(out.resolve())
    data = json.loads((out / "summary.json").read_text())
    for path in SUMMARY_PATHS:
        _get(data, path)
    pngs = sorted(p.stem for p in (out / "figures").glob("*.png"))
    assert pngs and not list((out / "figures").glob("*.svg"))        # the report uses PNG
    assert pngs.count("tip_impulse") == 1
    assert (out / "report.html").read_text().count("data:image/png;base64,") == len(pngs)
    assert [p.name for p in tmp_path.iterdir()] == ["out"]      # no temporary folder left


def test_json_only_and_existing_outdir_needs_force(study_toml, tmp_path, stubs, capsys):
    out = tmp_path / "o"
    assert main(["run", str(study_toml), "-o", str(out), "--format", "json", "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["study.toml", "summary.json"]
    mtime = (out / "summary.json").stat().st_mtime_ns
    capsys.readouterr()
    assert main(["run", str(study_toml), "-o", str(out), "--format", "json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--force" in err[0] and "Traceback" not in err[0]
    assert (out / "summary.json").stat().st_mtime_ns == mtime            # not clobbered
    assert main(["run", str(study_toml), "-o", str(out), "--format", "json", "--force",
                 "--quiet"]) == 0
    assert (out / "summary.json").stat().st_mtime_ns != mtime
    capsys.readouterr()
    assert main(["run", str(study_toml), "-o", str(out), "--format", "json", "--force"]) == 0
    err = capsys.readouterr().err
    assert "claims" in err and "report.html" not in err   # none written (a new-user review)


def test_bad_toml_and_bad_format_exit_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam]\nlength = 1023\n")
    assert main(["run", str(bad), "-o", str(tmp_path / "x"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "beam.length" in err[0]
    assert main(["run", "-o", str(tmp_path / "y"), "--format", "pdf"]) == 2
    assert "--format" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_output_under_a_file_or_where_nothing_can_be_created_exits_2(tmp_path, capsys,
                                                                    command):
    """Found by a new-user review: a traceback (NotADirectoryError, FileNotFoundError from
    mkdtemp), or 'does not exist' for a parent that is a file."""
    from pathlib import Path

    afile = tmp_path / "afile.toml"
    afile.write_text("")
    sweep = Path(__file__).parents[1] / "examples" / "sweep-uncertainty.toml"
    head = ["run"] if command == "run" else ["sweep", str(sweep), "--workers", "0"]
    cases = [(afile / "out", "is a file, not a folder"), (afile, "is not a folder")]
    if os.path.isdir("/proc") and not os.path.exists("/proc/smartbeam-x"):
        cases.append((Path("/proc/smartbeam-x"), "cannot create"))
    for out, text in cases:
        if command == "run" and out == afile:
            continue                 # run: an existing -o needs --force first
        assert main([*head, "-o", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and text in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile.toml"]


def test_failed_design_is_reported_and_exits_1(study_toml, tmp_path, stubs, monkeypatch,
                                               capsys):
    from smartbeam.errors import InfeasibleError
    from smartbeam.synthesis import hinf

    def broken(*a, **k):
        raise InfeasibleError("no stabilizing controller achieves gamma < 7")

    monkeypatch.setattr(hinf, "hinfsyn", broken)
    out = tmp_path / "f"
    assert main(["run", str(study_toml), "-o", str(out), "--quiet"]) == 1
    assert "Hinf failed" in capsys.readouterr().err
    page = (out / "report.html").read_text()
    assert "The Hinf design failed" in page and "gamma &lt; 7" in page
    data = json.loads((out / "summary.json").read_text())
    assert "Hinf" in data["errors"] and data["h2"]["norm"] > 0     # the rest still ran


def test_ctrl_c_leaves_no_partial_outdir(tmp_path):
    out = tmp_path / "never"
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.Popen([sys.executable, "-m", "smartbeam.cli", "run", "-o", str(out),
                             "--quiet"], cwd=tmp_path, env=env, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while not any(p.name.startswith(".never.partial-") for p in tmp_path.iterdir()):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert list(tmp_path.iterdir()) == []


def _marked_processes(marker: str) -> list[int]:
    """PIDs of the live processes whose environment holds ``marker`` (a run's descendants:
    the forkserver and the workers inherit the command's environment)."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/environ", "rb") as f:
                if marker.encode() in f.read():
                    found.append(int(d))
        except OSError:
            continue
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("when", ["start", "mu", "figures"])
def test_sigterm_cleans_up_like_ctrl_c(tmp_path, when):
    """SIGTERM to the command alone (a job scheduler's or an IDE's stop button): exit 143, one
    line on stderr, no partial OUTDIR, and no worker process outlives it, whether it lands
    while the study starts, while the mu workers run or while forked workers render figures."""
    out, marker = tmp_path / "never", f"SMARTBEAM_TEST_RUN={os.getpid()}-{when}"
    key, value = marker.split("=")
    env = {**os.environ, "PYTHONWARNINGS": "ignore", key: value}
    proc = subprocess.Popen([sys.executable, "-m", "smartbeam.cli", "run", "-o", str(out),
                             "--quiet"], cwd=tmp_path, env=env, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120

    def partial():
        return [p for p in tmp_path.iterdir() if p.name.startswith(".never.partial-")]

    def ready():
        if when == "figures":
            return any((p / "figures").is_dir() for p in partial())
        return bool(partial()) and (when == "start" or len(_marked_processes(marker)) > 3)

    while not ready():
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.decode().strip().splitlines() == ["smartbeam: terminated"]
    assert list(tmp_path.iterdir()) == []
    deadline = time.monotonic() + 15
    while _marked_processes(marker) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = _marked_processes(marker)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []


def test_signals_are_held_while_the_render_pool_forks():
    """A SIGTERM that lands while the figure pool forks its workers used to be raised inside
    an at-fork callback, where Python ignores exceptions: the run went on and exited 0
    (seen once in ten runs of the figures case above). Held, it is raised when the fork is
    done, by the handler it had."""
    from smartbeam._cli_common import Terminated, _raise_terminated
    from smartbeam.report.write import _held_signals

    old = signal.signal(signal.SIGTERM, _raise_terminated)
    reached = False
    try:
        with pytest.raises(Terminated):
            with _held_signals():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
                reached = True            # not raised inside: held
    finally:
        signal.signal(signal.SIGTERM, old)
    assert reached
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
