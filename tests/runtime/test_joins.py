"""Joins are refused before the expensive work and rate-limited per key (issue 21), over the
in-process bus with real robot processors."""

from __future__ import annotations

import io
import struct

from mrcps.runtime.processor import RobotProcessor
from mrcps.runtime.protocol import Keys, decode, encode
from mrcps.runtime.session import KeyPair, open_supervisor_frame
from mrcps.runtime.supervisor import JOIN_BURST, SIGNED_REFUSALS_PER_SECOND, Supervisor
from mrcps.runtime.transport import InProcessBus, InProcessTransport
from mrcps.sim.scenario import load_scenario

KEYS = Keys("j")


def _fleet(key: KeyPair | None = None) -> tuple[InProcessBus, Supervisor, io.StringIO]:
    bus, log = InProcessBus(), io.StringIO()
    sup = Supervisor(load_scenario("fleet"), InProcessTransport(bus), KEYS, log=log, step_timeout=0.05, key=key)
    for k in range(1, sup.n + 1):
        RobotProcessor(InProcessTransport(bus), KEYS, k, log=io.StringIO()).begin()
    sup.wait_for_robots(5)
    return bus, sup, log


def _join(k: int, nonce: str, dh: str) -> bytes:
    body = {"robot": k, "nonce": nonce, "dh": dh, "program": False, "previous": None, "batch": k}
    return b"\0" * 32 + encode(body)


def _answers(bus: InProcessBus, k: int) -> list[bytes]:
    got: list[bytes] = []
    InProcessTransport(bus).subscribe(KEYS.robot(k, "welcome"), lambda key, payload: got.append(payload))
    return got


def test_a_join_for_a_live_robot_is_refused_before_any_key_exchange() -> None:
    """Without a long-term key the refusal is unsigned (a tag under a fresh key proves nothing, and
    making one took two 2048-bit modexps a join); the robot processor still reads it."""
    bus, sup, log = _fleet()
    answers = _answers(bus, 2)
    impostor = RobotProcessor(InProcessTransport(bus), KEYS, 2, log=io.StringIO())
    impostor.begin()
    sup.wait_for_robots(1)  # handles what is queued
    assert impostor.refusal == "robot 2 is already live"
    assert "refused a second process claiming robot 2: robot 2 is already live" in log.getvalue()
    (count,) = struct.unpack_from(">I", answers[-1])
    refusal = decode(answers[-1][4:])
    assert count == 0 and "dh" not in refusal and refusal["accepted"] is False


def test_signed_refusals_are_bounded_a_second_with_a_long_term_key() -> None:
    """A robot that pins the supervisor's key reads only signed refusals: each costs a modexp, so at
    most SIGNED_REFUSALS_PER_SECOND go out a second (the joiner asks again every 0.25 s)."""
    key = KeyPair()
    bus, sup, _ = _fleet(key)
    answers = _answers(bus, 3)
    t, dh = InProcessTransport(bus), KeyPair().public_hex
    for i in range(2 * JOIN_BURST):  # through each key's join budget: four keys
        for k in (1, 2, 3, 4):
            t.put(KEYS.robot(k, "join"), _join(k, f"n{i}", dh))
    sup.wait_for_robots(1)  # handles what is queued
    signed = [a for a in answers if decode(a[4 + 20 * struct.unpack_from(">I", a)[0] :]).get("accepted") is False]
    assert 1 <= len(signed) <= SIGNED_REFUSALS_PER_SECOND
    nonce = decode(signed[0][4 + 20 :])["nonce"]
    i = int(nonce[1:])
    body = open_supervisor_frame(3, key.session_key(dh, f"j/3/{nonce}"), KEYS.robot(3, "welcome"), signed[0])
    assert decode(body)["reason"] == "robot 3 is already live" and i < JOIN_BURST


def test_joins_past_a_keys_burst_are_dropped_before_they_are_queued() -> None:
    bus, sup, log = _fleet()
    t, dh = InProcessTransport(bus), KeyPair().public_hex
    before = sup.dropped_events
    for i in range(200):
        t.put(KEYS.robot(2, "join"), _join(2, f"flood{i}", dh))
    dropped = sup.dropped_events - before
    assert 200 - JOIN_BURST - 1 <= dropped <= 200 - JOIN_BURST + 1  # robot 2 joined on its key just before
    # the other keys keep their own budgets: robot 1's, and the one all unknown ids share
    t.put(KEYS.robot(1, "join"), _join(1, "elsewhere", dh))
    t.put(KEYS.robot(9, "join"), _join(9, "x", dh))
    assert sup.dropped_events - before == dropped
    sup.wait_for_robots(1)  # handles what is queued
    assert log.getvalue().count("claiming robot 2") <= JOIN_BURST + 1 and "claiming robot 1" in log.getvalue()
