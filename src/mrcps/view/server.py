"""The web view's HTTP server (aiohttp): the page, its assets, and the frames pushed as server-sent events.

Routes (all on 127.0.0.1):

==========================  ==================================================================
``GET /``                   the page (``?step=K`` opens step K)
``GET /static/<file>``      the page's script and style, shipped in the package (nothing is
                            fetched from elsewhere)
``GET /api/header``         the run's header (the trace's header line, and ``source``)
``GET /api/frame?step=K``   step K's frame (a trace step line), deflated
``GET /api/steps?from=N``   the summaries ``{"step", "messages", "metrics"}`` of the frames from
                            the ``N``-th on (JSON array)
``GET /api/events?from=N``  server-sent events: one ``step`` event (a summary) per frame from the
                            ``N``-th on, as they come, then ``done`` when the source has no more
==========================  ==================================================================

The page keeps only the summaries (its scrubber and metric plots) and fetches the frame it
shows: a run of 1,024 robots (a few megabytes a frame) never sits whole in the browser.

aiohttp is one well-kept library that is at once the server and its event loop, with streamed
responses for server-sent events: no ASGI server beside it, and no thread per open page.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import zlib
from collections.abc import Callable
from importlib import resources

from aiohttp import web

from mrcps.errors import ConfigError
from mrcps.view.sources import FrameStore

__all__ = ["make_app", "serve"]

_TYPES = {".js": "text/javascript", ".css": "text/css", ".html": "text/html"}
_POLL = 0.05  # seconds between looks at the store while a page waits for frames
_SHUTDOWN = 1.0  # seconds a request may still run once the server stops


def _asset(name: str) -> bytes:
    return resources.files("mrcps.view").joinpath("static", name).read_bytes()


def _from(request: web.Request) -> int:
    try:
        return max(0, int(request.query.get("from", "0")))
    except ValueError:
        raise web.HTTPBadRequest(text="from must be an integer") from None


def _gone(request: web.Request) -> bool:
    """Whether the page that made ``request`` has closed its connection."""
    transport = request.transport
    return transport is None or transport.is_closing()


async def _nap(closing: asyncio.Event, seconds: float) -> None:
    """Sleep ``seconds``, or less when ``closing`` is set meanwhile."""
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(closing.wait(), seconds)


def make_app(store: FrameStore, closing: asyncio.Event | None = None) -> web.Application:
    """The application serving ``store``; its event streams end when ``closing`` is set (the server stops)."""
    closing = asyncio.Event() if closing is None else closing
    assets = {name: _asset(name) for name in ("index.html", "view.js", "view.css")}

    async def index(request: web.Request) -> web.Response:
        return web.Response(body=assets["index.html"], content_type="text/html", charset="utf-8")

    async def static(request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in assets:
            raise web.HTTPNotFound()
        kind = _TYPES[name[name.rindex(".") :]]
        return web.Response(body=assets[name], content_type=kind, charset="utf-8")

    async def header(request: web.Request) -> web.Response:
        return web.json_response({**store.header, "error": store.error})

    async def steps(request: web.Request) -> web.Response:
        return web.json_response(store.since(_from(request)))

    async def frame(request: web.Request) -> web.Response:
        try:
            step = int(request.query.get("step", ""))
        except ValueError:
            raise web.HTTPBadRequest(text="step must be an integer") from None
        data = store.frame(step)
        if data is None:
            raise web.HTTPNotFound(text=f"no frame for step {step} (yet)")
        if "deflate" not in request.headers.get("Accept-Encoding", ""):
            return web.Response(body=zlib.decompress(data), content_type="application/json")
        headers = {"Content-Encoding": "deflate", "Content-Type": "application/json"}
        return web.Response(body=data, headers=headers)

    async def events(request: web.Request) -> web.StreamResponse:
        n = _from(request)
        resp = web.StreamResponse(headers={"Content-Type": "text/event-stream", "Cache-Control": "no-cache"})
        await resp.prepare(request)
        try:
            while not (closing.is_set() or _gone(request)):
                done = store.done.is_set()
                new = store.since(n)
                for summary in new:
                    await resp.write(b"event: step\ndata: " + json.dumps(summary).encode() + b"\n\n")
                n += len(new)
                if done and not new:
                    await resp.write(b"event: done\ndata: {}\n\n")
                    break
                if not new:
                    await _nap(closing, _POLL)
        except ConnectionResetError:
            pass  # the page went away between two looks: nothing to tell anyone
        return resp

    async def favicon(request: web.Request) -> web.Response:
        return web.Response(status=204)

    app = web.Application()
    app.router.add_get("/", index)
    app.router.add_get("/favicon.ico", favicon)
    app.router.add_get("/static/{name}", static)
    app.router.add_get("/api/header", header)
    app.router.add_get("/api/steps", steps)
    app.router.add_get("/api/frame", frame)
    app.router.add_get("/api/events", events)
    return app


async def _serve(store: FrameStore, port: int, ready: Callable[[str], None], stop: asyncio.Event) -> None:
    # the streams end on ``stop``; a handler still running after _SHUTDOWN seconds is cancelled
    runner = web.AppRunner(make_app(store, stop), handle_signals=False, access_log=None, shutdown_timeout=_SHUTDOWN)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", port)
    try:
        await site.start()
    except OSError as exc:
        await runner.cleanup()
        reason = exc.strerror or str(exc).rsplit(": ", 1)[-1]
        raise ConfigError(f"--port: cannot listen on 127.0.0.1:{port}: {reason}") from None
    bound = runner.addresses[0][1]
    ready(f"http://127.0.0.1:{bound}/")
    try:
        await stop.wait()
    finally:
        await runner.cleanup()


def serve(store: FrameStore, port: int, ready: Callable[[str], None]) -> None:
    """Serve ``store`` on 127.0.0.1:``port`` (0: any free port) until SIGINT or SIGTERM; ``ready(url)`` once listening.

    Either signal stops the server within a second or two, pages connected or not: the event
    streams end, and a page that went away is let go without a word.

    Raises:
        ConfigError: the port cannot be listened on.
    """
    import signal

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await _serve(store, port, ready, stop)

    asyncio.run(main())
