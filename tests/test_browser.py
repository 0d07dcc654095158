"""report.html in a real browser: headless Chromium through selenium (WebDriver).

Skipped only when CI is not set and Chromium/chromedriver are missing; with CI=true a
missing browser is a failure. The screenshot is saved next to the report (in tmp_path).
"""

from __future__ import annotations

import os
import shutil
import warnings
from dataclasses import replace

import pytest

from test_report import fast_mu_stubs, small_study

CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"),
                             "/usr/bin/chromium") if p and os.path.exists(p)), None)
DRIVER = next((p for p in (shutil.which("chromedriver"), "/usr/bin/chromedriver")
               if p and os.path.exists(p)), None)
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1200,1600")


def _browser(profile):
    if not (CHROMIUM and DRIVER):
        if os.environ.get("CI"):
            pytest.fail("CI: Chromium and chromedriver are required (apt-get install chromium "
                        "chromium-driver)")
        pytest.skip("chromium / chromedriver not installed")
    if os.environ.get("CI"):
        from selenium import webdriver
    else:
        webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for f in (*FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(f)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(DRIVER), options=opts)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from smartbeam.report.write import write_outputs
    from smartbeam.study.run import run_study

    s = small_study()
    s = replace(s, loads=tuple(c for c in s.loads if c.name == "impulse"))
    mp = pytest.MonkeyPatch()
    fast_mu_stubs(mp)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = run_study(s)
    finally:
        mp.undo()
    folder = tmp_path_factory.mktemp("report")
    write_outputs(res, folder, ("html",), svg=False)
    return folder / "report.html"


def test_report_loads_in_chromium_with_every_image_and_no_console_errors(report, tmp_path):
    driver = _browser(tmp_path / "profile")
    try:
        driver.get(report.as_uri())
        n_img, widths = driver.execute_script(
            "const im = Array.from(document.images);"
            "return [im.length, im.map(i => i.complete ? i.naturalWidth : 0)];")
        assert n_img > 10 and all(w > 0 for w in widths), widths
        first = driver.execute_script(
            "const s = document.querySelector('section'); return [s.id, "
            "s.querySelectorAll('table tbody tr').length];")
        assert first[0] == "summary" and first[1] >= 10            # summary table first
        # the wide figures use the text column, shown unscaled (no blurry upscaling)
        col, figs = driver.execute_script(
            "const b = document.body, cs = getComputedStyle(b);"
            "const col = b.clientWidth - parseFloat(cs.paddingLeft) - parseFloat(cs.paddingRight);"
            "return [col, Array.from(document.querySelectorAll("
            "'figure[id^=\"fig-nodes_\"] img, #fig-mu img, #fig-sensitivity img'))"
            ".map(i => [i.parentElement.id, i.getBoundingClientRect().width, i.naturalWidth])];")
        assert len(figs) >= 3, figs
        for name, shown, natural in figs:
            assert shown > 0.6 * col, (name, shown, col)
            assert shown <= natural + 2, (name, shown, natural)
        captions = driver.execute_script(
            "return Array.from(document.querySelectorAll('figcaption')).map(c => c.textContent);")
        assert all(c.startswith(f"Figure {i}.") for i, c in enumerate(captions, 1)), captions
        errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert errors == []
        shot = tmp_path / "report.png"
        assert driver.save_screenshot(str(shot)) and shot.stat().st_size > 10_000
        shutil.copy(shot, report.parent / "report-screenshot.png")
    finally:
        driver.quit()
