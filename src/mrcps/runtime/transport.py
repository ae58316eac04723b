"""The transport boundary: publish, subscribe, liveliness. One in-process implementation here.

Key expressions follow Zenoh's: ``/``-separated chunks, ``*`` matches one chunk and ``**``
any number of chunks.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, Protocol

__all__ = ["InProcessBus", "InProcessTransport", "Transport", "key_matches"]

Handler = Callable[[str, bytes], None]
LivenessHandler = Callable[[str, bool], None]


class Transport(Protocol):
    """What the runtime needs from a network."""

    def put(self, key: str, payload: bytes) -> None:
        """Publish ``payload`` on ``key``."""
        ...

    def subscribe(self, key_expr: str, handler: Handler) -> Any:
        """Call ``handler(key, payload)`` for every publication matching ``key_expr``."""
        ...

    def wanted(self, key: str) -> bool:
        """Whether anybody subscribes to ``key`` now (publishing may be skipped otherwise)."""
        ...

    def declare_token(self, key: str) -> Any:
        """Announce that this participant is alive under ``key`` (``undeclare()`` withdraws it)."""
        ...

    def watch_liveliness(self, key_expr: str, handler: LivenessHandler) -> Any:
        """Call ``handler(key, alive)`` when a token matching ``key_expr`` appears or disappears
        (tokens already present are reported too)."""
        ...

    def close(self) -> None:
        """Release the transport."""
        ...


def key_matches(expr: str, key: str) -> bool:
    """Whether ``key`` matches the key expression ``expr``."""
    e, k = expr.split("/"), key.split("/")

    def match(i: int, j: int) -> bool:
        if i == len(e):
            return j == len(k)
        if e[i] == "**":
            return any(match(i + 1, jj) for jj in range(j, len(k) + 1))
        return j < len(k) and (e[i] == "*" or e[i] == k[j]) and match(i + 1, j + 1)

    return match(0, 0)


class _Token:
    def __init__(self, bus: InProcessBus, key: str) -> None:
        self.bus, self.key, self.live = bus, key, True

    def undeclare(self) -> None:
        if self.live:
            self.live = False
            self.bus._token_event(self.key, False, self)


class InProcessBus:
    """A message bus shared by the transports of one process (deliveries are synchronous)."""

    def __init__(self) -> None:
        self._subs: list[tuple[str, Handler]] = []
        self._matched: dict[str, tuple[tuple[tuple[str, Handler], ...], list[Handler]]] = {}
        self._watchers: list[tuple[str, LivenessHandler]] = []
        self._tokens: list[_Token] = []
        self._lock = threading.RLock()

    def handlers(self, key: str) -> list[Handler]:
        """The handlers subscribed to ``key`` (remembered per key while the subscriptions stay the same)."""
        with self._lock:
            subs = tuple(self._subs)
            cached = self._matched.get(key)
            if cached is None or cached[0] != subs:
                if len(self._matched) > 4096:
                    self._matched.clear()
                cached = self._matched[key] = (subs, [h for e, h in subs if key_matches(e, key)])
            return cached[1]

    def put(self, key: str, payload: bytes) -> None:
        for h in self.handlers(key):
            h(key, payload)

    def _token_event(self, key: str, alive: bool, token: _Token) -> None:
        with self._lock:
            if alive:
                self._tokens.append(token)
            elif token in self._tokens:
                self._tokens.remove(token)
            watchers = [h for e, h in self._watchers if key_matches(e, key)]
        for h in watchers:
            h(key, alive)


class InProcessTransport:
    """A :class:`Transport` over an :class:`InProcessBus`."""

    def __init__(self, bus: InProcessBus) -> None:
        self.bus = bus
        self._tokens: list[_Token] = []

    def put(self, key: str, payload: bytes) -> None:
        """Publish."""
        self.bus.put(key, payload)

    def wanted(self, key: str) -> bool:
        """Whether a subscription matches ``key``."""
        return bool(self.bus.handlers(key))

    def subscribe(self, key_expr: str, handler: Handler) -> Any:
        """Subscribe."""
        with self.bus._lock:
            self.bus._subs.append((key_expr, handler))
        return handler

    def declare_token(self, key: str) -> Any:
        """Declare a liveliness token."""
        token = _Token(self.bus, key)
        self._tokens.append(token)
        self.bus._token_event(key, True, token)
        return token

    def watch_liveliness(self, key_expr: str, handler: LivenessHandler) -> Any:
        """Watch tokens, reporting the present ones first."""
        with self.bus._lock:
            self.bus._watchers.append((key_expr, handler))
            present = [t.key for t in self.bus._tokens if key_matches(key_expr, t.key)]
        for key in present:
            handler(key, True)
        return handler

    def close(self) -> None:
        """Withdraw this transport's tokens."""
        for t in self._tokens:
            t.undeclare()
