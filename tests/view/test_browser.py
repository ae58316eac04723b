"""The web view in a real headless browser: Debian's chromium driven by Playwright."""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import pytest

from mrcps.cli import main
from tests.view.conftest import serving, trace_lines

pytestmark = pytest.mark.browser
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="module")
def browser():  # type: ignore[no-untyped-def]
    if not Path(CHROMIUM).exists():
        pytest.skip("no chromium found (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (the test extra)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _rows(page) -> list[str]:  # type: ignore[no-untyped-def]
    return [r.get_attribute("data-bits") for r in page.query_selector_all("#list tr[data-bits]")]


def _step(page) -> int:  # type: ignore[no-untyped-def]
    return int(page.text_content("#step"))


def _wait_step(page, k: int) -> None:  # type: ignore[no-untyped-def]
    page.wait_for_function(f"document.getElementById('step').textContent === '{k}'")


def test_the_page_plays_pauses_steps_and_shows_the_list_of_each_step(browser, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    trace = tmp_path / "clyde.jsonl"
    assert main(["sim", "clyde", "--steps", "40", "--trace", str(trace)]) == 0
    lines = trace_lines(trace)
    with serving("clyde", "--steps", "40", log=tmp_path / "view.log") as url:
        page = browser.new_page(viewport={"width": 1200, "height": 800})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url)
        page.wait_for_function("document.getElementById('last').textContent === '40'")
        page.click("#pause")
        page.click("#play")
        start = _step(page)
        page.wait_for_function(f"Number(document.getElementById('step').textContent) > {start}")
        page.click("#pause")
        paused = _step(page)
        page.wait_for_timeout(300)
        assert _step(page) == paused  # pausing stops the playback
        if paused == 40:
            page.click("#prev")
            _wait_step(page, 39)
            paused = 39
        page.click("#next")
        _wait_step(page, paused + 1)
        assert _rows(page) == lines[paused + 1]["messages"]
        assert page.text_content("#robots") == "1"
        page.fill("#scrubber", "7")
        _wait_step(page, 7)
        assert _rows(page) == lines[7]["messages"]
        cells = page.eval_on_selector_all("#list tr[data-bits] td:nth-child(4)", "tds => tds.map(t => t.textContent)")
        assert cells == [d["meaning"] for d in lines[7]["list"]]  # decoded, as the trace decodes it
        png = page.screenshot()
        assert not errors
    _assert_not_blank(png)


def test_step_k_in_the_address_opens_step_k_of_a_trace(browser, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    trace = tmp_path / "fleet.jsonl"
    assert main(["sim", "fleet", "--steps", "30", "--trace", str(trace)]) == 0
    lines = trace_lines(trace)
    with serving(str(trace), "--scenario", "fleet", log=tmp_path / "view.log") as url:
        page = browser.new_page()
        page.goto(url + "?step=23")
        page.wait_for_function("document.getElementById('step').textContent === '23'")
        assert _rows(page) == lines[23]["messages"]
        assert page.text_content("#robots") == "4"
        segments = page.eval_on_selector_all(
            "#list tr[data-bits] td:nth-child(2)", "tds => tds.map(t => t.textContent)"
        )
        assert segments == [d["segment"] for d in lines[23]["list"]] and "global" in segments  # the lock notices
        page.wait_for_timeout(300)
        assert _step(page) == 23  # opened paused


def test_the_metrics_are_small_multiples_with_ticked_axes_and_the_arena_has_an_occupant_legend(
    browser, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    trace = tmp_path / "fleet.jsonl"
    assert main(["sim", "fleet", "--steps", "60", "--trace", str(trace)]) == 0
    lines, k = trace_lines(trace), 45
    with serving(str(trace), "--scenario", "fleet", log=tmp_path / "view.log") as url:
        page = browser.new_page(viewport={"width": 1200, "height": 1300})
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(url + f"?step={k}")
        _wait_step(page, k)
        legend = [
            tuple(x)
            for x in page.eval_on_selector_all(
                "#occupants .occupant", "es => es.map(e => [e.dataset.kind, e.querySelector('.count').textContent])"
            )
        ]
        kinds = [o[0] for o in lines[k]["world"]["occupants"]]
        assert legend == [
            *((kind, str(kinds.count(kind))) for kind in ("human", "duck", "rat", "elephant")),
            ("robot", "4"),
        ]
        assert sorted(set(kinds)) == sorted(x for x, n in legend[:-1] if n != "0")  # every kind drawn is named
        names = [
            m
            for m in page.evaluate("fetch('/api/header').then(r => r.json()).then(h => h.metrics)")
            if any(x["metrics"][m] for x in lines)
        ]
        panels = page.eval_on_selector_all("#plots figure.metric", "fs => fs.map(f => f.dataset.metric)")
        assert panels == names and len(names) >= 4  # one panel per metric that is not 0 throughout
        for m in names:
            fig = f"#plots figure[data-metric='{m}']"
            yticks = [
                float(t)
                for t in page.eval_on_selector_all(f"{fig} .axis.y .tick text", "ts => ts.map(t => t.textContent)")
            ]
            xticks = [
                int(t)
                for t in page.eval_on_selector_all(f"{fig} .axis.x .tick text", "ts => ts.map(t => t.textContent)")
            ]
            seen = [x["metrics"][m] for x in lines[: k + 1]]
            assert len(yticks) >= 2 and yticks == sorted(yticks)  # its own scale, covering what it plots
            assert yticks[0] <= min(0, *seen) and yticks[-1] >= max(seen)
            assert xticks[0] == 0 and len(xticks) >= 2 and xticks[-1] <= 60
            assert float(page.text_content(f"{fig} figcaption .value") or "nan") == pytest.approx(seen[-1], abs=5e-3)
            points = page.get_attribute(f"{fig} polyline.line", "points") or ""
            assert len(points.split()) == k + 1  # one point a step so far
        png = page.screenshot(full_page=True)
        assert not errors
    _assert_not_blank(png)


def _assert_not_blank(png: bytes) -> None:
    from PIL import Image, ImageStat

    image = Image.open(io.BytesIO(png)).convert("L")
    assert image.size[0] > 600
    assert ImageStat.Stat(image).var[0] > 100  # a blank page has (almost) no variance
