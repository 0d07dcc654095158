"""Report, figures, exports and the atomic output folder (smartbeam.report, smartbeam.io)."""

from __future__ import annotations

import datetime
import json
import re
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import smartbeam as sb
from smartbeam import _outdir as od
from smartbeam._cores import usable_cores
from smartbeam.errors import ConfigError
from smartbeam.report import figures as F

# dotted paths summary.json must have (issue 6)
SUMMARY_PATHS = [
    "natural_frequencies_hz", "h2.norm", "hinf.gamma", "hinf.achieved",
    "robust_stability.margin", "robust_stability.critical_frequency_rad_s",
    "robust_stability.destabilizing.mass", "robust_stability.destabilizing.damping",
    "robust_stability.destabilizing.stiffness", "nominal_performance.peak",
    "nominal_performance.peak_band", "robust_performance.peak",
    "robust_performance.peak_band", "spillover.stable", "assumptions", "timings_s",
    "provenance",
]
LOADS = ("impulse", "sinusoid", "periodic_impulse", "white_noise")
LOAD_FIELDS = ("tip_peak_m", "tip_rms_m", "voltage_peak_v", "saturated_fraction")


def fast_mu_stubs(monkeypatch):
    """Replace the mu sweeps by the unstructured bound (a valid, loose mu upper bound).

    mu-analysis of the paper's structure currently takes ~20 s per frequency; these tests are
    about the outputs, not about mu. sigma-bar(M) >= mu(M) >= 0, so margin = (1/peak sigma,
    inf) is a true (if pessimistic) bracket. The slow end-to-end test uses the real thing.
    """
    from smartbeam.robust import margins, performance, sampling
    from smartbeam.systems._ss import as_arrays
    from smartbeam.systems.freqresp import sigma
    from smartbeam.systems.lft import lft

    def robstab(up, K, omega=None, **kw):
        a = as_arrays(lft(up.sys, K))
        n = up.n_delta
        w = np.logspace(-2, 4, 60) if omega is None else np.asarray(omega)
        s = sigma((a.A, a.B[:, :n], a.C[:n], a.D[:n, :n]), w)[0]
        i = int(np.argmax(s))
        return margins.StabilityMargin(
            margin=(1 / s[i], np.inf), critical_frequency=float(w[i]), destabilizing=None,
            destabilizing_percent=None, physical=None, robustly_stable=bool(s[i] < 1) or None,
            omega=w, upper=s, lower=np.zeros_like(s), sigma_max=s, peak_upper=s[i],
            peak_lower=0.0, peak_frequency=float(w[i]), sigma_peak=s[i], verification={},
            notes=("test stub: unstructured bound",), elapsed=0.0)

    def robust_performance(up, K, weight, omega=None, band_rad_s=None, **kw):
        # nominal performance exactly (sigma-bar(w_p S) on a grid); mu not computed: NaN
        from smartbeam.study.frequency import sensitivity_curves
        from smartbeam.study.spec import paper_study

        c = sensitivity_curves(up.nominal, K, weight, paper_study())
        nom = c.S_max / c.inv_weight
        i = int(np.argmax(nom))
        nan = np.full_like(nom, np.nan)
        inb = (c.omega >= band_rad_s[0]) & (c.omega <= band_rad_s[1])
        return performance.RobustPerformance(
            omega=c.omega, nominal=nom, upper=nan, lower=nan, sigma_max=nan,
            nominal_peak=nom[i], nominal_peak_frequency=c.omega[i], peak_upper=np.nan,
            peak_lower=np.nan, peak_frequency=np.nan, sigma_peak=np.nan, band=band_rad_s,
            band_peaks={"nominal": nom[inb].max(), "mu_upper": np.nan, "mu_lower": np.nan,
                        "sigma_max": np.nan}, robust_performance=None,
            nominal_performance=bool(nom[i] < 1), notes=("test stub",), elapsed=0.0)

    monkeypatch.setattr(margins, "robstab", robstab)
    monkeypatch.setattr(performance, "robust_performance", robust_performance)
    monkeypatch.setattr(sampling, "sample_robustness",
                        lambda *a, **k: (_ for _ in ()).throw(sb.ConvergenceError("skipped")))


def small_study():
    from smartbeam.study.spec import Analysis, paper_study

    return paper_study(analysis=replace(Analysis(), t_end=0.5, dt=1e-3, samples=20,
                                        n_frequencies=80, truth_elements=8,
                                        convergence_elements=(2, 4, 8)))


@pytest.fixture(scope="module")
def result():
    import warnings

    from smartbeam.study.run import run_study

    mp = pytest.MonkeyPatch()
    fast_mu_stubs(mp)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")              # sampled-loop warnings of dt = 1 ms
            res = run_study(small_study())
    finally:
        mp.undo()
    return res


def _get(d, path):
    for k in path.split("."):
        d = d[k]
    return d


# ---- figures -------------------------------------------------------------------------------

@given(st.integers(10, 20_000), st.integers(4, 3000), st.integers(0, 2**31 - 1))
def test_decimate_keeps_extremes_and_bounds_points(n, max_points, seed):
    y = np.random.default_rng(seed).standard_normal(n).cumsum()
    t = np.arange(n) * 0.01
    td, yd = F.decimate(t, y, max_points)
    assert len(td) <= max(max_points, 2) or n <= max_points
    assert yd.max() == y.max() and yd.min() == y.min()
    assert np.all(np.diff(td) > 0)                       # time order, no duplicates
    assert np.all(np.isin(td, t))


def _runs():
    model = sb.assemble(sb.paper_beam())
    return sb.simulate_many(model, sb.Impulse(), {"none": None, "DVF": 50 * np.eye(4)},
                            t_end=0.5, dt=2e-4)


def test_time_figures_follow_the_paper_and_leave_global_state_alone():
    import matplotlib
    from matplotlib import _pylab_helpers

    before = dict(matplotlib.rcParams)
    runs = _runs()
    fig = F.plot_node_responses(runs["none"], runs["DVF"], label="DVF")
    assert len(fig.axes) == 2 * 4                       # 4 free nodes x (w, theta)
    a = fig.axes[0]
    free, ctrl = a.get_lines()[:2]
    assert free.get_linestyle() == ":" and ctrl.get_linestyle() == "-"   # Figs 6-17
    assert all(len(ln.get_xdata()) <= F.MAX_POINTS for ax in fig.axes for ln in ax.get_lines())
    # the clamped node 0 is left out: node 1 is the first row, its peak survives decimation
    np.testing.assert_allclose(np.max(np.abs(ctrl.get_ydata())),
                               1e3 * np.max(np.abs(runs["DVF"].displacement[:, 1])))
    assert _pylab_helpers.Gcf.get_num_fig_managers() == 0
    assert dict(matplotlib.rcParams) == before
    fig2, axes = F.new_figure(1, 2)
    assert F.plot_tip_response(runs["none"], runs["DVF"], axes=axes) is fig2


def test_frequency_figures_use_the_papers_line_styles_and_given_axes():
    w = np.logspace(-2, 3, 50)
    fig, axes = F.new_figure(1, 3, (9, 3), sharex=False)
    assert F.plot_mu(w, 0.5 + 0 * w, 0.4 + 0 * w, 0.9 + 0 * w, ax=axes[0, 0]) is fig
    styles = {ln.get_label(): ln.get_linestyle() for ln in axes[0, 0].get_lines()}
    assert styles[r"$\mu$ upper"] == "--" and styles[r"$\mu$ lower"] == ":"   # Figure 18
    assert styles[r"$\bar\sigma$ (unstructured)"] == "-"
    F.plot_weighted_sensitivity(w, 0 * w + 1, 0 * w + 2, ax=axes[0, 1])
    assert [ln.get_linestyle() for ln in axes[0, 1].get_lines()] == ["-", "--"]  # Figure 19
    F.plot_sensitivity(w, 0 * w + 1, 0 * w + 0.5, ax=axes[0, 2])
    assert [ln.get_linestyle() for ln in axes[0, 2].get_lines()] == ["-", "--"]  # Figure 20


def test_frequency_figures_scale_to_the_positive_frequencies():
    """A sweep's point at 0 rad/s (tiny values there, e.g. a band-pass weight's DC gain)
    does not stretch the magnitude axis: log axes scale to the points at omega > 0."""
    w = np.concatenate([[0.0], np.logspace(-2, 3, 50)])
    nominal = np.concatenate([[1e-14], 0.01 + 0 * w[1:]])
    fig = F.plot_performance(w, nominal, 0.1 + 0 * w, 0 * w)
    assert fig.axes[0].get_ylim()[0] > 1e-4
    fig = F.plot_mu(w, nominal, 0 * w, 1 + 0 * w)
    assert fig.axes[0].get_ylim()[0] > 1e-4


# ---- report ---------------------------------------------------------------------------------

def test_report_has_summary_first_every_section_and_only_embedded_images(result):
    from smartbeam.report.html import render_html
    from smartbeam.report.study_figures import study_figures

    figs = study_figures(result)
    page = render_html(result, result.summary(), figs)
    ids = re.findall(r'<section id="(\w+)"', page)
    assert ids[0] == "summary"
    assert ids == ["summary", "model", "h2", "hinf", "ks", "mu", "robustness", "performance",
                   "time", "spillover", "paper", "claims", "assumptions", "closing"]
    srcs = re.findall(r'<img[^>]* src="([^"]+)"', page)
    assert len(srcs) == len(figs) > 0
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "http://" not in page and "https://" not in page and "<script" not in page
    names = {f.name for f in figs}
    for ld in LOADS:                                     # Figures 6-17 + voltages per load
        assert {f"nodes_{ld}_H2", f"nodes_{ld}_Hinf", f"tip_{ld}", f"voltage_{ld}"} <= names
    assert {"mu", "weighted_sensitivity", "sensitivity", "mesh_convergence"} <= names
    for a in result.assumptions:                         # every assumption is listed
        assert a.replace("'", "&#x27;").replace('"', "&quot;") in page
    assert "0.859" in page and "0.13" in page            # the paper's numbers, beside ours


def test_monte_carlo_cross_check_is_in_the_summary_and_the_report(result):
    """The study's sampling of the box (the margin's cross-check) is reported: its counts,
    or the failure when the sampling failed."""
    from smartbeam.report.html import _summary_rows
    from smartbeam.robust.sampling import SampledRobustness
    from smartbeam.study.summary import _sampling

    s = result.summary()
    assert set(s["robust_stability"]["sampling"]) == set(result.sampling)
    entry = s["robust_stability"]["sampling"]["Hinf"]
    rows = [r for r in _summary_rows(s, result) if r[0].startswith("Monte Carlo")]
    assert len(rows) == 1
    sam = result.sampling["Hinf"]
    if isinstance(sam, SampledRobustness):
        assert entry["samples"] == len(sam.deltas) == result.study.analysis.samples
        assert entry["unstable"] == sam.n_unstable == int((~sam.stable).sum())
        assert f"{entry['samples']} samples, {entry['unstable']} unstable" in rows[0][1]
    else:
        assert entry["samples"] == 0 and entry["error"] == str(sam)
    fake = SampledRobustness(np.zeros((5, 3)), np.array([-1.0, -2, 0.5, -3, -1]),
                             np.array([True, True, False, True, True]), np.zeros(5), 1,
                             {"deltas": {}, "max_real": 0.5}, {}, 0.8, 1, False, 1.0, 0.0)
    out = _sampling(fake)
    assert out["samples"] == 5 and out["unstable"] == 1 and out["consistent"] is False
    assert out["inside_certified_margin_unstable"] == 1 and out["largest_real_part"] == 0.5


def test_every_figure_is_numbered_and_the_hinf_text_follows_the_setup(result):
    from smartbeam.report.html import render_html
    from smartbeam.report.study_figures import study_figures

    figs = study_figures(result)
    page = render_html(result, result.summary(), figs)
    nums = re.findall(r"<figcaption><b>Figure (\d+)\.</b>", page)
    assert nums == [str(i) for i in range(1, len(figs) + 1)]
    assert "The paper's Figure 18." in page and "The paper's Figures 13 and 17." in page
    hinf = re.search(r'<section id="hinf">.*?</section>', page, re.S).group(0)
    assert result.study.hinf.setup == "nominal"
    assert 'hinf.setup = "nominal"' in hinf and "not on the paper's Figure 5" in hinf
    robust = replace(result, study=replace(result.study, hinf=replace(result.study.hinf,
                                                                      setup="robust")))
    hinf = re.search(r'<section id="hinf">.*?</section>',
                     render_html(robust, result.summary(), ()), re.S).group(0)
    assert "on the plant of the paper's Figure 5" in hinf and 'setup = "robust"' in hinf
    assert 'setup = "nominal"' not in hinf and "H\u2082 problem's channels" not in hinf


def test_report_says_which_design_failed(result):
    from smartbeam.report.html import render_html

    s = result.summary()
    s["errors"] = {"Hinf": "InfeasibleError: no controller for gamma < 3"}
    broken = replace(result, errors={"Hinf": "InfeasibleError: no controller for gamma < 3"})
    page = render_html(broken, s, ())
    assert "The Hinf design failed" in page and "no controller for gamma &lt; 3" in page



def test_report_flags_a_controller_sampled_beyond_its_nyquist_frequency(result):
    """A controller pole beyond pi/dt: the time responses are the sampled loop's, and the
    report says so next to them (the CLI's one-line warning alone was easy to miss)."""
    from smartbeam.report.html import render_html

    s = result.summary()
    notes = s["simulation_sampling_notes"]
    first = next(iter(result.loads.values()))
    assert set(notes) == set(first)                # every simulated controller
    dt = first["none"].result.dt
    for c in first:                                # independently: the poles against pi / dt
        K = result.controllers[c].K
        A = np.zeros((0, 0)) if K is None else np.asarray(K.A)
        fast = float(np.abs(np.linalg.eigvals(A)).max()) if A.size else 0.0
        assert bool(notes[c]) == (fast > np.pi / dt), c
    # clear every note, then flag one controller: the report shows exactly that one
    load = next(iter(result.loads))
    note = "controller pole at |s| = 7.75e+04 rad/s, beyond the Nyquist frequency"
    loads = {ld: {c: replace(o, result=replace(o.result, sampling_note=""))
                  for c, o in per.items()} for ld, per in result.loads.items()}
    clean = replace(result, loads=loads)
    assert "Sampling</b>" not in render_html(clean, clean.summary(), ())
    per = dict(loads[load])
    per["Hinf"] = replace(per["Hinf"], result=replace(per["Hinf"].result, sampling_note=note))
    flagged = replace(clean, loads={**loads, load: per})
    s = flagged.summary()
    assert s["simulation_sampling_notes"]["Hinf"] == note
    assert not any(v for c, v in s["simulation_sampling_notes"].items() if c != "Hinf")
    page = render_html(flagged, s, ())
    assert "Sampling</b>" in page and "7.75e+04 rad/s" in page

# ---- exports --------------------------------------------------------------------------------

def test_summary_json_is_strict_json_with_the_issue_paths(result, tmp_path):
    from smartbeam.report.export import write_summary

    p = write_summary(tmp_path / "summary.json", result)
    data = json.loads(p.read_text(), parse_constant=lambda c: pytest.fail(f"bare {c}"))
    for path in SUMMARY_PATHS:
        _get(data, path)
    for ld in LOADS:
        for c in ("none", "DVF", "H2", "Hinf"):
            for f in LOAD_FIELDS:
                _get(data, f"loads.{ld}.{c}.{f}")
    assert len(data["robust_stability"]["margin"]) == 2
    np.testing.assert_allclose(data["natural_frequencies_hz"][:4],
                               result.model.natural_frequencies(4))
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]   # no temp file left


def test_mat_file_holds_model_controllers_and_time_data(result, tmp_path):
    import scipy.io

    from smartbeam.report.export import write_mat

    m = scipy.io.loadmat(write_mat(tmp_path / "results.mat", result), squeeze_me=True,
                         struct_as_record=False)
    np.testing.assert_array_equal(m["model"].M, np.asarray(result.model.M))
    np.testing.assert_array_equal(m["model"].K, np.asarray(result.model.K))
    K = result.controllers["H2"].K
    np.testing.assert_array_equal(m["controllers"].H2.A, np.asarray(K.A))
    np.testing.assert_array_equal(np.atleast_2d(m["controllers"].H2.D), np.asarray(K.D))
    r = result.loads["impulse"]["Hinf"].result
    np.testing.assert_array_equal(m["time"].impulse.Hinf.voltage, r.voltage)
    s = result.sensitivity["H2"]
    np.testing.assert_array_equal(m["frequency"].H2.sensitivity.S_max, s.S_max)


def test_netcdf_round_trips_time_histories(result, tmp_path):
    xr = pytest.importorskip("xarray")
    from smartbeam.report.export import write_netcdf

    ds = xr.open_dataset(write_netcdf(tmp_path / "results.nc", result))
    r = result.loads["sinusoid"]["H2"].result
    i = list(ds["controller"].values).index("H2")
    np.testing.assert_array_equal(ds["sinusoid_tip"].values[i], r.tip)
    ds.close()


# ---- output folder --------------------------------------------------------------------------

def test_outdir_appears_whole_or_not_at_all(tmp_path):
    target = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        with od.atomic_outdir(target) as out:
            (out.tmp / "half.txt").write_text("x")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []              # no OUTDIR, no temporary folder
    with od.atomic_outdir(target) as out:
        (out.tmp / "a.txt").write_text("1")
    assert out.path == target and (target / "a.txt").read_text() == "1"
    with pytest.raises(ConfigError, match="--force"):
        with od.atomic_outdir(target):
            pass
    with od.atomic_outdir(target, force=True) as out:
        (out.tmp / "b.txt").write_text("2")
    assert sorted(p.name for p in target.iterdir()) == ["b.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_default_outdirs_are_unique_within_one_second(tmp_path, monkeypatch):
    now = datetime.datetime(2024, 7, 24, 9, 5, 0)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(od, "default_outdir", lambda parent=".", now_=None:
                        od.Path(parent) / f"smartbeam-run-{now:%Y%m%d-%H%M%S}")
    paths = []
    for _ in range(3):
        with od.atomic_outdir() as out:
            (out.tmp / "f").write_text("x")
        paths.append(out.path.name)
    assert paths == ["smartbeam-run-20240724-090500", "smartbeam-run-20240724-090500-2",
                     "smartbeam-run-20240724-090500-3"]


def test_figures_are_built_and_rendered_in_the_workers_with_the_same_bytes(result):
    """``smartbeam run`` builds and renders each figure in a forked worker (building is a
    third of a figure's cost): the bytes equal a serial build and render in this process,
    and the parent never built the figures it handed out."""
    from smartbeam.report.html import figure_png
    from smartbeam.report.study_figures import study_figures
    from smartbeam.report.write import _render

    entries = study_figures(result)
    pooled = _render(entries)
    if len(entries) > 1 and usable_cores() > 1:
        assert not any("figure" in e.__dict__ for e in entries)
    assert pooled == [figure_png(e.figure) for e in study_figures(result)]
