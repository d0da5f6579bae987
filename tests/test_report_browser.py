"""The report in a real browser: headless Chromium (through Playwright) renders every figure
with a nonzero size and makes no request but for the page itself. Marked `browser`: run with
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


def test_every_figure_renders_offline(tmp_path):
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
            sizes = page.eval_on_selector_all(
                "figure > svg", "els => els.map(e => [e.closest('figure').id, "
                "e.getBoundingClientRect().width, e.getBoundingClientRect().height])")
            page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
        finally:
            browser.close()
    assert len(sizes) >= 5, sizes  # curves, adaptation, sensitivity, tree, phi maps
    assert all(w > 50 and h > 50 for _, w, h in sizes), sizes
    assert [u for u in requests if not u.startswith("data:")] == [url], requests
    print("screenshot:", tmp_path / "report.png")
