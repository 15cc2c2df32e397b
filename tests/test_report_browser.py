"""The report in a real browser: Debian's headless Chromium (driven by Playwright, no browser
download, as ``tests/test_browser.py``) opens the page of the small sweep and a run from its file,
every figure has loaded (``naturalWidth > 0``), and a screenshot goes to ``test-artifacts/`` and to
``web/report.png`` for the README."""

from __future__ import annotations

from pathlib import Path

import pytest
import sweeps
from test_browser import ARTIFACTS, CHROMIUM, CHROMIUM_ARGS, WEB

from spinoza.cli import main

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="Debian's chromium is not installed (.ci/run installs it)"
)


def test_the_report_opens_offline_with_every_figure_loaded(tmp_path: Path) -> None:
    from playwright.sync_api import sync_playwright

    page_file = tmp_path / "report.html"
    assert (
        main(["report", str(sweeps.small_sweep()), "--run", str(sweeps.small_run()), "--out", str(page_file)])
        == 0
    )
    expected = page_file.read_text(encoding="utf-8").count("<img ")
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        context = browser.new_context(viewport={"width": 1280, "height": 1000}, offline=True)
        page = context.new_page()
        requests: list[str] = []
        page.on("request", lambda request: requests.append(request.url))
        page.goto(page_file.as_uri())
        page.wait_for_load_state("load")
        sizes = page.eval_on_selector_all(
            "img", "imgs => imgs.map(i => [i.complete, i.naturalWidth, i.naturalHeight])"
        )
        assert len(sizes) == expected >= 13
        assert all(complete and width > 0 and height > 0 for complete, width, height in sizes), sizes
        assert page.locator("h2#findings").is_visible()
        # nothing but the page itself and its data: URIs was asked for
        assert all(url.startswith(("file:", "data:")) for url in requests), requests
        page.screenshot(path=str(ARTIFACTS / "report_full.png"), full_page=True)
        page.screenshot(path=str(WEB / "report.png"))  # the README's: the findings and the headline
        browser.close()
    assert (WEB / "report.png").stat().st_size > 10_000
