"""Eclipse Zenoh as the transport (the ``distributed`` extra: ``pip install 'mrcps[distributed]'``).

Sessions are peers with multicast scouting off, explicit ``listen`` endpoints (Zenoh's peer
default would listen on every interface) and explicit ``connect`` endpoints. User/password
authentication and access control are switched on with :class:`ZenohAuth`.

TLS: use ``tls/HOST:PORT`` endpoints and set ``transport/link/tls/root_ca_certificate``,
``listen_certificate`` and ``listen_private_key`` (supervisor) and the root CA (robots) with
:attr:`ZenohTransport.extra_config`; see Zenoh's DEFAULT_CONFIG.json5.
"""

from __future__ import annotations

import contextlib
import json
import re
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mrcps.errors import ConfigError
from mrcps.runtime.transport import Handler, LivenessHandler

__all__ = ["ZenohAuth", "ZenohTransport", "check_authenticated", "reachable", "zenoh_config"]


def _zenoh() -> Any:
    try:
        import zenoh
    except ImportError:
        raise ConfigError("the distributed runtime needs Eclipse Zenoh: pip install 'mrcps[distributed]'") from None
    return zenoh


@dataclass
class ZenohAuth:
    """User/password authentication.

    Attributes:
        user, password: this participant's credentials (robots).
        dictionary: ``user -> password`` the listening side accepts (the supervisor).
        dictionary_file: the file of ``user:password`` lines it came from; Zenoh reads it in
            place (credentials are never written anywhere else).
        acl: for the supervisor: ``user -> the key expressions that user may publish on`` (puts
            and liveliness tokens). When given, access control is default-deny: each user
            publishes on its own keys and nowhere else, a user with no keys (an observer) publishes
            nothing, and every user may subscribe and watch liveliness anywhere (with
            ``dictionary``, nobody without valid credentials can connect at all).
    """

    user: str | None = None
    password: str | None = None
    dictionary: dict[str, str] = field(default_factory=dict)
    dictionary_file: Path | None = None
    acl: dict[str, list[str]] = field(default_factory=dict)


def zenoh_config(
    listen: Sequence[str],
    connect: Sequence[str] = (),
    auth: ZenohAuth | None = None,
    extra: dict[str, Any] | None = None,
) -> Any:
    """A peer-mode Zenoh config with multicast scouting off and explicit endpoints.

    Raises:
        ConfigError: no listen endpoint, an endpoint without a protocol, or a dictionary without
            the file it came from.
    """
    zenoh = _zenoh()
    if not listen:
        raise ConfigError("a Zenoh session needs explicit listen endpoints (for example tcp/127.0.0.1:0)")
    for e in [*listen, *connect]:
        if "/" not in e:
            raise ConfigError(f"endpoint {e!r} needs a protocol, for example tcp/127.0.0.1:7447")
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("listen/endpoints", json.dumps(list(listen)))
    c.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if auth is not None:
        if auth.user is not None:
            c.insert_json5("transport/auth/usrpwd/user", json.dumps(auth.user))
            c.insert_json5("transport/auth/usrpwd/password", json.dumps(auth.password or ""))
        if auth.dictionary:
            if auth.dictionary_file is None:
                raise ConfigError("a user dictionary needs the user:password file it came from (it is never copied)")
            c.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(auth.dictionary_file.resolve())))
        if auth.acl:
            c.insert_json5("access_control", json.dumps(_acl(auth.acl)))
    for key, value in (extra or {}).items():
        c.insert_json5(key, json.dumps(value))
    return c


_EVERY_MESSAGE = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
]
_READING = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]
_PUBLISHING = ["put", "liveliness_token"]


def _acl(acl: dict[str, list[str]]) -> dict[str, Any]:
    """Default-deny access control: every user may read (subscribe, watch liveliness, query)
    anywhere; a user publishes (puts, liveliness tokens) only on its own keys; this session sends
    anything. Only allow rules are used: Zenoh lets one matching subject's allow win over another's
    deny, and a deny over an allow only within one subject (``policy_decision_point``), so allow
    rules under default deny are the model whose outcome does not depend on how subjects overlap."""
    rules: list[dict[str, Any]] = [
        {"id": "send", "messages": _EVERY_MESSAGE, "flows": ["egress"], "permission": "allow", "key_exprs": ["**"]},
        {"id": "read", "messages": _READING, "flows": ["ingress"], "permission": "allow", "key_exprs": ["**"]},
    ]
    subjects: list[dict[str, Any]] = [{"id": "everyone"}]  # no field: matches every peer
    policies: list[dict[str, Any]] = [{"rules": ["send", "read"], "subjects": ["everyone"]}]
    for i, (user, keys) in enumerate(acl.items()):
        if not keys:
            continue  # an observer: reads only
        rules.append(
            {"id": f"own-{i}", "messages": _PUBLISHING, "flows": ["ingress"], "permission": "allow", "key_exprs": keys}
        )
        subjects.append({"id": f"user-{i}", "usernames": [user]})
        policies.append({"rules": [f"own-{i}"], "subjects": [f"user-{i}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


class ZenohTransport:
    """A :class:`~mrcps.runtime.transport.Transport` over one Zenoh session."""

    def __init__(
        self,
        listen: Sequence[str],
        connect: Sequence[str] = (),
        auth: ZenohAuth | None = None,
        extra_config: dict[str, Any] | None = None,
    ) -> None:
        zenoh = _zenoh()
        try:
            self.session = zenoh.open(zenoh_config(listen, connect, auth, extra_config))
        except ConfigError:
            raise
        except Exception as exc:  # zenoh raises its own ZError
            reason = re.sub(r" at /\S+", "", str(exc)).strip()  # drop the Rust source locations
            raise ConfigError(
                f"cannot open a Zenoh session (listen {list(listen)}, connect {list(connect)}): {reason}"
            ) from None
        self._handles: list[Any] = []
        self._publishers: dict[str, Any] = {}
        self._matching: dict[str, list[bool]] = {}

    def _publisher(self, key: str) -> Any:
        pub = self._publishers.get(key)
        if pub is None and len(self._publishers) < 4096:
            # express: sent at once, not held back to be batched with later frames (every step is
            # a round trip whose frames nothing follows until it is answered)
            pub = self._publishers[key] = self.session.declare_publisher(key, express=True)
        return pub

    def put(self, key: str, payload: bytes) -> None:
        """Publish (through a publisher declared once per key, up to 4,096 keys)."""
        pub = self._publisher(key)
        if pub is None:
            self.session.put(key, payload)
        else:
            pub.put(payload)

    def peers(self) -> int:
        """How many Zenoh peers this session is connected to."""
        return len(list(self.session.info.peers_zid()))

    def wanted(self, key: str) -> bool:
        """Whether Zenoh knows of a subscriber matching ``key`` (its publisher's matching status,
        kept up to date by a matching listener: asking Zenoh every step costs a round into Rust)."""
        state = self._matching.get(key)
        if state is None:
            pub = self._publisher(key)
            if pub is None:
                return True
            state = self._matching[key] = [False]
            self._handles.append(pub.declare_matching_listener(lambda s: state.__setitem__(0, bool(s.matching))))
            state[0] = bool(pub.matching_status.matching)  # read after the listener: no change is missed
        return state[0]

    def subscribe(self, key_expr: str, handler: Handler) -> Any:
        """Subscribe with a callback."""
        sub = self.session.declare_subscriber(key_expr, lambda s: handler(str(s.key_expr), s.payload.to_bytes()))
        self._handles.append(sub)
        return sub

    def declare_token(self, key: str) -> Any:
        """A liveliness token."""
        token = self.session.liveliness().declare_token(key)
        self._handles.append(token)
        return token

    def watch_liveliness(self, key_expr: str, handler: LivenessHandler) -> Any:
        """Liveliness changes, present tokens included (history)."""
        zenoh = _zenoh()

        def on_sample(s: Any) -> None:
            handler(str(s.key_expr), s.kind == zenoh.SampleKind.PUT)

        sub = self.session.liveliness().declare_subscriber(key_expr, on_sample, history=True)
        self._handles.append(sub)
        return sub

    def close(self) -> None:
        """Undeclare everything, then close the session (in that order: it avoids shutdown hangs)."""
        for h in [*reversed(self._handles), *self._publishers.values()]:
            with contextlib.suppress(Exception):
                h.undeclare()
        self._handles.clear()
        self._publishers.clear()
        self._matching.clear()
        self.session.close()


def reachable(endpoint: str) -> bool:
    """Whether something accepts TCP connections at a ``tcp/HOST:PORT`` endpoint."""
    proto, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if proto != "tcp" or not port.isdigit():
        return False
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=1.0):
            return True
    except OSError:
        return False


def check_authenticated(transport: ZenohTransport, connect: Sequence[str], user: str, wait: float) -> None:
    """With credentials: a supervisor that is listening but forms no Zenoh session with us refused
    them (Zenoh drops the link silently; without this the join would just time out).

    Args:
        transport: our session, opened with the credentials.
        connect: the supervisor's endpoints.
        user: the user name (said in the error).
        wait: seconds to wait for a peer.

    Raises:
        ConfigError: an authentication failure.
    """
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        if transport.peers():
            return
        time.sleep(0.1)
    listening = [e for e in connect if reachable(e)]
    if listening and not transport.peers():
        raise ConfigError(
            f"authentication failed at {', '.join(listening)}: the supervisor refused user {user!r} "
            "(wrong user name or password in --password-file)"
        )
