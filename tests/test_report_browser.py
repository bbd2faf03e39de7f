"""The HTML report in a real headless browser: it loads, every image renders, no console errors,
and the summary at the top says what checks.json says.

Chromium is the Debian package (/usr/bin/chromium; `./run.sh` installs it). It is driven through
the Chrome DevTools Protocol over ``--remote-debugging-pipe`` (file descriptors 3 and 4, JSON
messages ended by NUL bytes): no Python package, no downloaded browser, no network port. Without
Chromium the tests skip, except under CI=true, where they fail.
"""

from __future__ import annotations

import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from validation import checks as vchecks
from validation.checks import Suite, SuiteResult, check_close, finding, tally

CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage",
                  "--disable-extensions", "--mute-audio")


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return "/usr/bin/chromium" if os.access("/usr/bin/chromium", os.X_OK) else None


def require_chromium() -> str:
    path = find_chromium()
    if path is None:
        reason = ("Chromium is not installed (Debian: apt-get install chromium; ./run.sh test "
                  "installs it)")
        if os.environ.get("CI", "").lower() in ("true", "1", "yes"):
            pytest.fail(f"CI=true: {reason}")
        pytest.skip(reason)
    return path


class Browser:
    """A headless Chromium and a minimal CDP client over --remote-debugging-pipe."""

    def __init__(self, binary: str, timeout_s: float = 300.0):  # a hang guard, not a speed test
        self.timeout_s = timeout_s
        self.profile = tempfile.mkdtemp(prefix="cornercal-chromium-")
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()

        # Copies above fd 9, so that dup2 onto 3 and 4 never maps an fd onto itself (which would
        # keep its close-on-exec flag and close it in the browser).
        child_r = fcntl.fcntl(to_child_r, fcntl.F_DUPFD_CLOEXEC, 10)
        child_w = fcntl.fcntl(from_child_w, fcntl.F_DUPFD_CLOEXEC, 10)
        for fd in (to_child_r, from_child_w):
            os.close(fd)

        def wire_fds():  # the child reads commands on fd 3 and writes replies on fd 4
            os.dup2(child_r, 3)
            os.dup2(child_w, 4)

        self.proc = subprocess.Popen(
            [binary, *CHROMIUM_FLAGS, f"--user-data-dir={self.profile}",
             "--remote-debugging-pipe", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            # close_fds=False: the fds made by dup2 must survive; Python's own fds are
            # non-inheritable (PEP 446), so nothing else leaks into the browser.
            close_fds=False, preexec_fn=wire_fds)
        os.close(child_r)
        os.close(child_w)
        self._buffer = b""
        self._next_id = 0
        self.events: list[dict] = []

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._next_id += 1
        msg = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"CDP {method}: {reply['error']}")
                return reply.get("result", {})

    def wait_for(self, method: str) -> dict:
        for event in self.events:
            if event.get("method") == method:
                return event
        while True:
            event = self._read()
            if event.get("method") == method:
                return event

    def drain(self, seconds: float) -> None:
        """Collect the events that arrive within ``seconds`` (late console errors)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if not select.select([self._from_child], [], [], max(0.0, end - time.monotonic()))[0]:
                break
            self._read()

    def _read(self) -> dict:
        deadline = time.monotonic() + self.timeout_s
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._from_child], [], [], left)[0]:
                raise TimeoutError("no answer from Chromium over the DevTools pipe")
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                err = self.proc.stderr.read().decode(errors="replace")[-2000:]
                raise RuntimeError(f"Chromium closed the DevTools pipe: {err}")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        msg = json.loads(raw)
        if "method" in msg:
            self.events.append(msg)
        return msg

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except Exception:  # noqa: BLE001 - it is going away either way
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)
        for fd in (self._to_child, self._from_child):
            try:
                os.close(fd)
            except OSError:
                pass
        self.proc.stderr.close()
        shutil.rmtree(self.profile, ignore_errors=True)


def load_page(binary: str, html: Path) -> dict:
    """Load ``html`` and return its images, console errors and summary numbers."""
    browser = Browser(binary)
    try:
        target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = browser.send("Target.attachToTarget",
                               {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            browser.send(f"{domain}.enable", session=session)
        browser.send("Page.navigate", {"url": html.resolve().as_uri()}, session=session)
        browser.wait_for("Page.loadEventFired")
        browser.drain(0.5)
        probe = """JSON.stringify({
            title: document.title,
            images: Array.from(document.images).map(i => ({src: i.getAttribute('src'),
                complete: i.complete, width: i.naturalWidth, height: i.naturalHeight})),
            summary: Object.fromEntries(['n-checks', 'n-passed', 'n-failed', 'n-findings',
                'n-suites'].map(id => [id, Number(document.getElementById(id).dataset.value)])),
            shown: Object.fromEntries(['n-checks', 'n-passed', 'n-failed'].map(
                id => [id, Number(document.getElementById(id).textContent)])),
            checkRows: document.querySelectorAll('table.checks tr[id]').length,
            pass: document.querySelectorAll('table.checks td.PASS').length,
            fail: document.querySelectorAll('table.checks td.FAIL').length,
            findingRows: document.querySelectorAll('table.findings tr[id]').length,
            warnings: document.getElementById('warnings') !== null,
            external: Array.from(document.querySelectorAll('[src],[href]')).map(
                e => e.getAttribute('src') || e.getAttribute('href')).filter(
                u => /^(https?:)?\\/\\//.test(u)),
        })"""
        result = browser.send("Runtime.evaluate", {"expression": probe, "returnByValue": True},
                              session=session)
        page = json.loads(result["result"]["value"])
        errors = []
        for ev in browser.events:
            m, p = ev.get("method"), ev.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                errors.append(" ".join(str(a.get("value", a.get("description", "")))
                                       for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                details = p.get("exceptionDetails", {})
                errors.append(" ".join(filter(None, (
                    details.get("text"), details.get("exception", {}).get("description")))))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                errors.append(p["entry"].get("text", "") + " " + p["entry"].get("url", ""))
        page["console_errors"] = errors
        return page
    finally:
        browser.close()


def tally_of(records: list[dict]) -> dict:
    """validation.checks.tally of checks.json records."""
    return tally([vchecks.Check(**r) for r in records])


# -- a test-only suite with one dataset of each figure kind ---------------------------------------

def _demo_suite(profile: str) -> SuiteResult:
    rng = np.random.default_rng(20240611)
    theta = np.linspace(0.0, 40.0, 41)
    line = xr.Dataset({"sigma_dbsm": ("theta_deg", -10 + np.cos(np.radians(theta)),
                                      {"units": "dBsm", "label": "solver"}),
                       "closed_form": ("theta_deg", -10 + np.cos(np.radians(theta)) + 0.01,
                                       {"units": "dBsm", "role": "reference",
                                        "label": "closed form"})},
                      coords={"theta_deg": ("theta_deg", theta, {"units": "degree"})},
                      attrs={"caption": "a 1-D line plot", "seed": 20240611})
    image = xr.Dataset({"sigma_m2": (("theta", "phi"), rng.random((8, 9)),
                                     {"units": "m2", "label": "σ"})},
                       coords={"theta": np.arange(8.0), "phi": np.arange(9.0)},
                       attrs={"figure_kind": "image"})
    hist = xr.Dataset({"L_total": ("realization", rng.beta(20, 2, 500),
                                   {"units": "1", "label": "loss factor"})},
                      attrs={"seed": 7, "n_realizations": 500})
    table = xr.Dataset({"L_pro_db": ("case", [-0.1, -0.4, -1.2], {"units": "dB"})},
                       coords={"case": ["a", "b", "c"]}, attrs={"figure_kind": "table",
                                                                "caption": "a small table"})
    c = np.ones((2, 3, 4), dtype=complex) * (1 + 2j)
    cube = xr.Dataset({"S": (("freq", "theta", "phi"), c, {"units": "m", "label": "|S|"}),
                       "flag": ("freq", [True, False])},
                      coords={"freq": ("freq", [76e9, 77e9], {"units": "Hz"})},
                      attrs={"figure_kind": "image", "figure_vars": "S", "nested": {"a": 1}})
    checks = [check_close("demo value", 1.0, 1.0, 1e-9, unit="m", source="identity"),
              check_close("demo angle", 45.0, 45.0, 0.1, unit="deg", note="<b>escaped</b>"),
              finding("demo thesis number", 2.0, 2.5, unit="m", source="thesis p. 1",
                      note="the thesis rounds")]
    return SuiteResult(checks, {"line": line, "image": image, "hist": hist, "table": table,
                                "cube": cube})


@pytest.fixture
def demo_suite(monkeypatch):
    import validation.suites  # noqa: F401 - register the real suites first

    monkeypatch.setitem(vchecks._SUITES, "demo",
                        Suite("demo", "Demo: every figure kind", ("quick",), _demo_suite))
    return "demo"


def test_report_renders_in_headless_chromium(tmp_path, demo_suite):
    binary = require_chromium()
    from reports.report import build_report

    out = tmp_path / "report"
    summary = build_report("quick", out, only=["sizing", demo_suite])
    page = load_page(binary, out / "index.html")

    assert page["title"].startswith("cornercal validation report")
    assert page["console_errors"] == []
    assert len(page["images"]) == len(list((out / "figures").glob("*.png"))) >= 5
    for img in page["images"]:
        assert img["complete"] and img["width"] > 0 and img["height"] > 0, img
    assert page["external"] == []

    records = json.loads((out / "checks.json").read_text())
    checks = [c for c in records if c["kind"] == "check"]
    findings = [c for c in records if c["kind"] == "finding"]
    assert len(findings) >= 1  # the demo's one and the sizing section's thesis numbers
    n_passed = sum(c["passed"] for c in checks)
    assert page["summary"] == {"n-checks": len(checks), "n-passed": n_passed,
                               "n-failed": len(checks) - n_passed,
                               "n-findings": len(findings), "n-suites": 2}
    assert page["shown"] == {k: page["summary"][k] for k in ("n-checks", "n-passed", "n-failed")}
    assert page["checkRows"] == len(checks) and page["findingRows"] == len(findings)
    assert (page["pass"], page["fail"]) == (n_passed, len(checks) - n_passed)
    assert summary["n_checks"] == len(checks) and summary["n_failed"] == 0
    assert summary["n_findings"] == len(findings)
    assert not page["warnings"]


def test_a_failed_check_shows_as_fail_in_the_browser(tmp_path, monkeypatch):
    binary = require_chromium()
    import validation.suites  # noqa: F401
    from reports.report import build_report

    def failing(profile):
        return SuiteResult([check_close("off by two", 3.0, 1.0, 0.5, unit="m"),
                            check_close("fine", 1.0, 1.0, 0.0)], {})

    monkeypatch.setitem(vchecks._SUITES, "failing", Suite("failing", "Failing", ("quick",),
                                                           failing))
    out = tmp_path / "report"
    summary = build_report("quick", out, only=["failing"])
    page = load_page(binary, out / "index.html")
    assert page["console_errors"] == []
    assert summary["n_failed"] == 1
    assert page["summary"] == {"n-checks": 2, "n-passed": 1, "n-failed": 1, "n-findings": 0,
                               "n-suites": 1}
    assert (page["pass"], page["fail"]) == (1, 1)


@pytest.mark.slow
def test_quick_profile_report_renders(quick_report):
    """The whole quick profile (README's main command), in the browser: the report the quick
    gate built this session (tests/conftest.py), not a second run of the profile."""
    binary = require_chromium()
    out = quick_report.out
    assert quick_report.returncode in (0, 1, None), quick_report.stderr  # None: --gate-reports
    page = load_page(binary, out / "index.html")
    assert page["console_errors"] == []
    for img in page["images"]:
        assert img["width"] > 0, img
    checks = json.loads((out / "checks.json").read_text())
    assert page["summary"]["n-checks"] == tally_of(checks)["n_checks"]
    assert page["summary"]["n-findings"] == tally_of(checks)["n_findings"]


@pytest.mark.parametrize("ci", ["", "true"])
def test_missing_chromium_skips_outside_ci_and_fails_under_ci(monkeypatch, ci):
    import sys

    module = sys.modules[__name__]
    monkeypatch.setattr(module, "find_chromium", lambda: None)
    monkeypatch.setenv("CI", ci)
    expected = pytest.fail.Exception if ci else pytest.skip.Exception
    with pytest.raises(expected, match="Chromium is not installed"):
        require_chromium()


# -- the first screen (issue 23 item 8) --------------------------------------------------------

#: The window of a radar engineer's laptop: what shows before any scrolling.
FIRST_SCREEN = (1400, 900)
#: What the first screen must show: the boresight σ against eq. 2.2, the solver against the
#: closed forms (the figure's top), the tolerance verdicts and the counts by suite.
HEADLINE_IDS = ("boresight", "boresight-sigma", "summary-figure", "tolerance-verdicts",
                "suite-counts")


def first_screen(binary: str, html: Path, png: Path) -> dict:
    """Open ``html`` in a 1400×900 window, save a screenshot of it to ``png`` and return, per
    element id, its bounding box and whether it is rendered (display, visibility, size)."""
    import base64

    width, height = FIRST_SCREEN
    browser = Browser(binary)
    try:
        target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = browser.send("Target.attachToTarget",
                               {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime"):
            browser.send(f"{domain}.enable", session=session)
        browser.send("Emulation.setDeviceMetricsOverride",
                     {"width": width, "height": height, "deviceScaleFactor": 1,
                      "mobile": False}, session=session)
        browser.send("Page.navigate", {"url": html.resolve().as_uri()}, session=session)
        browser.wait_for("Page.loadEventFired")
        browser.drain(0.3)
        probe = """const ids = IDS; JSON.stringify({
            viewport: [window.innerWidth, window.innerHeight], scroll: window.scrollY,
            page_width: document.documentElement.scrollWidth,
            boxes: Object.fromEntries(ids.map(id => {
                const e = document.getElementById(id);
                if (!e) return [id, null];
                const r = e.getBoundingClientRect(), s = getComputedStyle(e);
                const img = e.querySelector('img');
                return [id, {top: r.top, left: r.left, bottom: r.bottom, right: r.right,
                    width: r.width, height: r.height, text: e.innerText.slice(0, 400),
                    visible: s.display !== 'none' && s.visibility !== 'hidden'
                        && Number(s.opacity) > 0 && r.width > 0 && r.height > 0,
                    image: img ? {complete: img.complete, width: img.naturalWidth,
                        top: img.getBoundingClientRect().top} : null}];
            })),
        })""".replace("IDS", json.dumps(list(HEADLINE_IDS)))
        result = browser.send("Runtime.evaluate", {"expression": probe, "returnByValue": True},
                              session=session)
        shot = browser.send("Page.captureScreenshot", {"format": "png"}, session=session)
        png.write_bytes(base64.b64decode(shot["data"]))
        return json.loads(result["result"]["value"])
    finally:
        browser.close()


def assert_headline_above_the_fold(page: dict, png: Path) -> None:
    width, height = FIRST_SCREEN
    assert page["viewport"] == [width, height] and page["scroll"] == 0
    # nothing on the page is wider than the window (no sideways scrolling at 1400 px)
    assert page["page_width"] <= width, f"the page is {page['page_width']} px wide ({png})"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in HEADLINE_IDS:
        box = page["boxes"][name]
        assert box is not None, f"#{name} is not on the page (screenshot {png})"
        assert box["visible"], f"#{name} is not rendered: {box} (screenshot {png})"
        assert 0 <= box["top"] < height and box["left"] >= 0 and box["right"] <= width, \
            f"#{name} starts outside the first {width}×{height} screen: {box} ({png})"
    for name in ("boresight", "tolerance-verdicts", "suite-counts"):  # wholly in view
        assert page["boxes"][name]["bottom"] <= height, \
            f"#{name} runs below the first screen: {page['boxes'][name]} ({png})"
    image = page["boxes"]["summary-figure"]["image"]
    assert image and image["complete"] and image["width"] > 0 and image["top"] < height - 200


@pytest.mark.slow
def test_quick_report_first_screen_shows_the_headline(quick_report, tmp_path):
    """The quick report at 1400×900 in Chromium: the boresight σ ± its uncertainty against
    eq. 2.2, the solver-against-closed-forms figure, the tolerance verdicts and the counts by
    suite are all on the first screen (screenshot: first_screen.png in tmp_path)."""
    binary = require_chromium()
    png = tmp_path / "first_screen.png"
    page = first_screen(binary, quick_report.out / "index.html", png)
    assert_headline_above_the_fold(page, png)
    text = page["boxes"]["boresight"]["text"]
    assert "eq. (2.2)" in text and "dBsm" in text and "±" in text, text
    records = json.loads((quick_report.out / "checks.json").read_text())
    t = tally_of(records)
    assert f"{t['n_passed']} of {t['n_checks']} checks passed" in \
        page["boxes"]["suite-counts"]["text"]
