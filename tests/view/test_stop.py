"""``mrcps view`` holds up: a page that goes away is let go silently, and SIGTERM or SIGINT stops the
server within 2 s, with the page still connected or killed (issue 20, item 6).

The page is a real headless chromium started as a plain process (so that it can be SIGKILLed);
Playwright attaches to it over the DevTools port only to see that the page is playing.
"""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from tests.view.conftest import start_view
from tests.view.test_browser import ARGS, CHROMIUM
from tests.view.test_view import _free_port

pytestmark = [pytest.mark.browser, pytest.mark.slow]
LIVE = "clyde", "--steps", "100000", "--rate", "20"  # a run that goes on: its event stream stays open


@pytest.fixture(scope="module")
def playwright() -> Iterator[Any]:
    """Playwright's driver (it takes seconds to start: once for the module)."""
    if not Path(CHROMIUM).exists():
        pytest.skip("no chromium found (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (the test extra)")
    with sync_api.sync_playwright() as p:
        yield p


@contextmanager
def _chromium_playing(playwright: Any, url: str, profile: Path) -> Iterator[subprocess.Popen[bytes]]:
    """A headless chromium showing ``url``, once its page plays the live run; SIGKILLed at the end if still up."""
    argv = [CHROMIUM, *ARGS, "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0"]
    proc = subprocess.Popen(
        [*argv, f"--user-data-dir={profile}", url], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 60
        while not (port_file.exists() and port_file.read_text().strip()) and time.monotonic() < deadline:
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        browser = playwright.chromium.connect_over_cdp(f"http://127.0.0.1:{port}")
        page = next(pg for c in browser.contexts for pg in c.pages if pg.url.startswith(url))
        page.wait_for_function("Number(document.getElementById('step').textContent) > 2", timeout=60_000)
        assert "(live)" in (page.text_content("#status") or "")
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(30)


def _stops_within_2_s(proc: subprocess.Popen[bytes], sig: signal.Signals, log: Path) -> None:
    start = time.monotonic()
    proc.send_signal(sig)
    try:
        code = proc.wait(timeout=2)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"mrcps view still ran 2 s after {sig.name}; stderr: {log.read_text()}")
    finally:
        proc.stdout.close()  # type: ignore[union-attr]
    assert code == 0, log.read_text()
    assert time.monotonic() - start < 2


def _quiet(log: Path) -> None:
    lines = log.read_text().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mrcps view: serving http://127.0.0.1:"), "\n".join(lines)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("killed", [True, False], ids=["page-killed", "page-connected"])
def test_a_signal_stops_the_server_within_2_s_and_a_killed_page_is_let_go_silently(
    playwright: Any, sig: signal.Signals, killed: bool, tmp_path: Path
) -> None:
    log = tmp_path / "view.log"
    proc, url = start_view(*LIVE, log=log)
    try:
        with _chromium_playing(playwright, url, tmp_path / "profile") as chromium:
            if killed:
                chromium.kill()
                chromium.wait(30)
                time.sleep(1.5)  # some 30 steps the server sends to the page that is gone
                _quiet(log)
                _stops_within_2_s(proc, sig, log)
            else:
                _stops_within_2_s(proc, sig, log)
                assert chromium.poll() is None  # the page was still there
        _quiet(log)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.network
def test_connect_lets_a_killed_page_go_and_stops_on_sigterm_within_2_s(playwright: Any, tmp_path: Path) -> None:
    from mrcps.runtime.frames import encode_list
    from mrcps.runtime.protocol import Keys
    from mrcps.runtime.session import supervisor_frame
    from mrcps.runtime.zenoh_transport import ZenohTransport

    port = _free_port()
    publisher = ZenohTransport([f"tcp/127.0.0.1:{port}"])
    keys, stop = Keys("demo"), threading.Event()

    def publish() -> None:  # a supervisor's lists, 20 steps a second
        step = 0
        while not stop.wait(0.05):
            body = encode_list(keys.system, step, 6, [0b100001, 0b110011 if step % 2 else 0b100110])
            publisher.put(keys.list, supervisor_frame({1: b"k" * 32}, keys.list, body))
            step += 1

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    log = tmp_path / "view.log"
    proc, url = start_view("--connect", f"tcp/127.0.0.1:{port}", "--scenario", "clyde", log=log)
    try:
        with _chromium_playing(playwright, url, tmp_path / "profile") as chromium:
            chromium.kill()
            chromium.wait(30)
            time.sleep(1.5)
            _quiet(log)
            _stops_within_2_s(proc, signal.SIGTERM, log)
        _quiet(log)
    finally:
        stop.set()
        thread.join(5)
        publisher.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
