"""The report in a real browser: headless Chromium (through Playwright) renders every figure
with a nonzero size inside the viewport, overflows no table cell, resolves every link of the
contents and makes no request but for the page itself. Marked `browser`: run with
`pytest -m browser` where Playwright and a Chromium are installed (a system `chromium` is used
when Playwright has no browser of its own)."""

from __future__ import annotations

import shutil

import pytest

from test_report import build_comparison

from hierarl.experiments.report import write_report

pytestmark = pytest.mark.browser


def _launch(playwright):
    """Playwright's own Chromium, else the system's."""
    try:
        return playwright.chromium.launch()
    except Exception:  # noqa: BLE001 -- Playwright's browser is not installed: try the system's
        path = shutil.which("chromium") or shutil.which("chromium-browser")
        if path is None:
            pytest.skip("no Chromium: `python -m playwright install chromium` or apt install chromium")
        return playwright.chromium.launch(executable_path=path, args=["--no-sandbox"])


_FIGURES = """() => [...document.querySelectorAll('figure')].map(f => {
    f.scrollIntoView({block: 'start'});
    const r = f.querySelector('svg').getBoundingClientRect();
    return {id: f.id, width: r.width, height: r.height, left: r.left, right: r.right,
            top: r.top, bottom: r.bottom, vw: window.innerWidth, vh: window.innerHeight};
})"""
_OVERFLOWING_CELLS = """() => [...document.querySelectorAll('td, th, caption')]
    .filter(c => c.scrollWidth > c.clientWidth).map(c => c.textContent)"""
_DANGLING_LINKS = """() => [...document.querySelectorAll('a[href^="#"]')]
    .filter(a => !document.getElementById(a.getAttribute('href').slice(1)))
    .map(a => a.getAttribute('href'))"""


def test_every_figure_renders_offline_and_in_view(tmp_path):
    """Every figure has a size and lies inside the viewport once scrolled to; no table cell's
    text overflows it; every link of the contents and the findings lands on an element."""
    sync_api = pytest.importorskip("playwright.sync_api")
    html, _ = write_report(build_comparison(tmp_path / "comparison"), tmp_path / "report.html")
    url = html.resolve().as_uri()
    requests: list[str] = []
    with sync_api.sync_playwright() as p:
        browser = _launch(p)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            page.on("request", lambda r: requests.append(r.url))
            # anything but the page itself is refused, so a stray reference fails loudly
            page.route("**/*", lambda route: route.continue_() if route.request.url == url
                       else route.abort())
            page.goto(url, wait_until="load")
            figures = page.evaluate(_FIGURES)
            overflowing = page.evaluate(_OVERFLOWING_CELLS)
            dangling = page.evaluate(_DANGLING_LINKS)
            toc = page.eval_on_selector_all("nav.toc a", "els => els.length")
            page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
        finally:
            browser.close()
    assert len(figures) >= 5, figures  # curves, adaptation, sensitivity, tree, phi maps
    for f in figures:
        assert f["width"] > 50 and f["height"] > 50, f
        assert 0 <= f["left"] and f["right"] <= f["vw"] + 0.5, f  # no sideways scroll needed
        assert f["top"] < f["vh"] and f["bottom"] > 0, f  # on screen when scrolled to
    assert overflowing == [], overflowing
    assert toc >= 4 and dangling == [], dangling
    assert [u for u in requests if not u.startswith("data:")] == [url], requests
    print("screenshot:", tmp_path / "report.png")
