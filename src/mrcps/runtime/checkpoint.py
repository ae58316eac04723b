"""Checkpoints of a distributed run: versioned, signed JSON that names data only and can run no code.

A checkpoint is one UTF-8 JSON object (docs/distributed.md, "Checkpoints"):

.. code-block:: text

    {"format": "mrcps-checkpoint", "version": 4, "signed_with": "supervisor-key" | "key-file",
     "mac": HMAC-SHA256(secret, canonical JSON of {"format", "version", "signed_with", "body"}),
     "body": {"scenario": name, "scenario_sha256": digest of the scenario's system and world,
              "seed": S, "step": t, "list": [bits…], "absent": [[step, robot, reason]…],
              "sim": {field: value…}}}

The MAC is keyed: a plain digest detects corruption but not an edit (whoever edits the body
recomputes it). The secret is derived from the supervisor's long-term key (``--key FILE``:
:meth:`~mrcps.runtime.session.KeyPair.derive`) when it has one; without one, it is the key file
beside the checkpoint (``PATH.key``, 32 random bytes as hex, created mode 0600 on the first
write and kept), so a run without ``--key`` is signed too. ``--resume`` verifies with the key it
is given (``--key``, else the key file beside the resumed file) and never with one the file
names, so nobody who can write the checkpoint but not read the key can make it resume.

A checkpoint is the simulation's snapshot and nothing else
(:meth:`mrcps.sim.simulation.Simulation.snapshot`, the snapshots of its parts): the multi-robot
system's list and step are the body's ``list`` and ``step``, the rest of its state and the
world's parts' are ``sim``. ``--resume`` rebuilds the simulation from the scenario and seed,
then writes these fields back (:meth:`~mrcps.sim.simulation.Simulation.restore`), each checked
by its part against the fresh simulation's (type, dtype, shape) and against its range, so a file
from another scenario, another version, edited, corrupted, or well signed but inconsistent, is
refused with one clear line naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import json
import os
import re
import secrets
from pathlib import Path
from typing import Any

from mrcps.errors import CheckpointError, ConfigError
from mrcps.files import open_regular, read_bounded, read_text
from mrcps.limits import (
    MAX_CHECKPOINT_BYTES,
    MAX_REASON,
    MAX_SEED,
    MAX_SMALL_FILE_BYTES,
    MAX_STEP,
    MAX_TRACE_LINE_BYTES,
)
from mrcps.runtime.session import KeyPair
from mrcps.runtime.sim_state import restore_sim, sim_state  # re-exported: what the tests and docs call them
from mrcps.sim.scenario import Scenario
from mrcps.sim.simulation import Simulation

__all__ = [
    "FORMAT",
    "MAX_REASON",
    "VERSION",
    "CheckpointError",
    "CheckpointKey",
    "continue_trace",
    "key_file",
    "read_checkpoint",
    "restore_sim",
    "sim_state",
    "write_checkpoint",
]

FORMAT = "mrcps-checkpoint"
VERSION = 4
_BODY = {"scenario", "scenario_sha256", "seed", "step", "list", "absent", "sim"}
_SIGNERS = {"supervisor-key": "the supervisor's --key", "key-file": "the key file beside it"}


# --- keys --------------------------------------------------------------------------------------


def key_file(path: Path) -> Path:
    """The key file beside checkpoint ``path`` (``PATH.key``), used when there is no ``--key``."""
    return path.with_name(path.name + ".key")


@dataclasses.dataclass(frozen=True)
class CheckpointKey:
    """The secret checkpoints are signed with, and what it is (``signed_with``)."""

    secret: bytes = dataclasses.field(repr=False)
    signed_with: str

    @classmethod
    def of(cls, path: Path, supervisor_key: KeyPair | None = None, *, create: bool = False) -> CheckpointKey:
        """The key for checkpoint ``path``: derived from ``supervisor_key``, else its key file.

        Args:
            path: the checkpoint.
            supervisor_key: the supervisor's long-term key (``--key FILE``), if it has one.
            create: make the key file (mode 0600) when it is missing.

        Raises:
            CheckpointError: the key file is missing (without ``create``), unreadable or malformed.
        """
        if supervisor_key is not None:
            return cls(supervisor_key.derive("mrcps-checkpoint"), "supervisor-key")
        where = key_file(path)
        if create and not where.exists():
            try:
                fd = os.open(where, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
                with os.fdopen(fd, "w", encoding="utf-8") as f:
                    f.write(secrets.token_hex(32) + "\n")
            except FileExistsError:
                pass  # made meanwhile: read it
            except OSError as exc:
                raise CheckpointError(f"cannot create its key file {where}: {exc.strerror}") from None
        if not where.exists():
            raise CheckpointError(
                f"its key file {where} is missing: it cannot be verified (copy a checkpoint with its key file)"
            )
        try:
            text = read_text(where, "key file", MAX_SMALL_FILE_BYTES).strip()
        except ConfigError as exc:
            raise CheckpointError(f"{where}: {exc.reason}") from None
        if not re.fullmatch(r"[0-9a-f]{64}", text):
            raise CheckpointError(f"{where} is not a checkpoint key file (64 hex digits)")
        return cls(bytes.fromhex(text), "key-file")

    def mac(self, body: Any) -> str:
        """The MAC of a checkpoint ``body`` under this key (hex).

        Raises:
            ValueError: the body is not canonical JSON (a NaN, say).
        """
        signed = {"format": FORMAT, "version": VERSION, "signed_with": self.signed_with, "body": body}
        return hmac.new(self.secret, _canonical(signed), hashlib.sha256).hexdigest()


# --- files -------------------------------------------------------------------------------------


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")


def scenario_digest(scenario: Scenario) -> str:
    """A digest of what a run depends on: the scenario's world, system and programs."""
    text = repr((scenario.world, scenario.system))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def write_checkpoint(
    path: Path,
    *,
    sim: Simulation,
    step: int | None = None,
    messages: list[str] | None = None,
    absent: list[tuple[int, int, str]],
    key: CheckpointKey | None = None,
) -> None:
    """Write a checkpoint atomically (a temporary file, then renamed over the old one).

    The body is the simulation's snapshot (:meth:`~mrcps.sim.simulation.Simulation.snapshot`):
    the multi-robot system's list and step beside ``sim``, the rest inside it.

    Args:
        path: where.
        sim: the simulation.
        step: the step the caller is at: must be its system's (the default).
        messages: the current list, as bit strings: must be the system's (the default).
        absent: the absences so far, ``(step, robot, reason)``.
        key: what it is signed with (default: the key file beside ``path``, created when missing).

    Raises:
        CheckpointError: the key file cannot be made or read.
        ValueError: a ``step`` or ``messages`` that are not the system's.
    """
    key = CheckpointKey.of(path, create=True) if key is None else key
    state = sim.snapshot()
    at, made = state.pop("step"), state.pop("list")
    if (step is not None and step != at) or (messages is not None and list(messages) != made):
        raise ValueError(f"a checkpoint at step {step} of another list than its system's (at step {at})")
    body = {
        "scenario": sim.scenario.name,
        "scenario_sha256": scenario_digest(sim.scenario),
        "seed": sim.seed,
        "step": at,
        "list": made,
        "absent": [[s, k, why[:MAX_REASON]] for s, k, why in absent],
        "sim": state,
    }
    data = {"format": FORMAT, "version": VERSION, "signed_with": key.signed_with, "mac": key.mac(body), "body": body}
    tmp = path.with_name(path.name + ".tmp")
    # no fsync: the rename is atomic against a crash of the process, which is what a resume is
    # for; syncing every step would cost more than the step (milliseconds on a shared disk)
    tmp.write_bytes(_canonical(data))
    os.replace(tmp, path)


def read_checkpoint(
    path: Path, scenario: Scenario, *, supervisor_key: KeyPair | None = None
) -> tuple[Simulation, int, list[str], list[tuple[int, int, str]]]:
    """The simulation, step, list and absences a checkpoint holds, for ``scenario``.

    Args:
        path: the checkpoint.
        scenario: the scenario it must have been written for.
        supervisor_key: the supervisor's long-term key: the checkpoint must be signed with it
            (without one: with the key file beside ``path``).

    Raises:
        CheckpointError: one line naming the file and what is wrong.
    """
    try:
        return _read(path, scenario, supervisor_key)
    except CheckpointError as exc:
        raise CheckpointError(f"--resume {path}: {exc}") from None


def _verified_body(path: Path, supervisor_key: KeyPair | None) -> dict[str, Any]:
    """The body of the checkpoint at ``path``, once its MAC is verified."""
    try:
        raw = read_bounded(path, "checkpoint", MAX_CHECKPOINT_BYTES)
    except ConfigError as exc:
        raise CheckpointError(exc.reason) from None
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise CheckpointError("not a JSON checkpoint (corrupt, or an old pickle checkpoint)") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CheckpointError("not an mrcps checkpoint")
    if data.get("version") != VERSION:
        raise CheckpointError(f"checkpoint version {str(data.get('version'))[:20]}; this mrcps reads version {VERSION}")
    body, mac, claimed = data.get("body"), data.get("mac"), data.get("signed_with")
    if set(data) != {"format", "version", "signed_with", "mac", "body"} or not isinstance(body, dict):
        raise CheckpointError("expected the keys format, version, signed_with, mac, body")
    if not isinstance(mac, str) or claimed not in _SIGNERS:
        raise CheckpointError("no signature (mac, signed_with)")
    ours = "supervisor-key" if supervisor_key is not None else "key-file"
    if claimed != ours:  # only a hint: the key is the one we are given, never one the file names
        hint = "resume with the same --key FILE" if claimed == "supervisor-key" else "resume without --key"
        raise CheckpointError(f"signed with {_SIGNERS[claimed]}, not {_SIGNERS[ours]}: {hint}")
    key = CheckpointKey.of(path, supervisor_key)
    try:
        expected = key.mac(body)
    except (ValueError, RecursionError):
        expected = ""
    if not hmac.compare_digest(expected.encode(), mac.encode("utf-8", "replace")):
        raise CheckpointError(f"signature mismatch: edited, corrupted, or not signed with {_SIGNERS[ours]}")
    return body


def _read(
    path: Path, scenario: Scenario, supervisor_key: KeyPair | None
) -> tuple[Simulation, int, list[str], list[tuple[int, int, str]]]:
    body = _verified_body(path, supervisor_key)
    if set(body) != _BODY:
        raise CheckpointError(f"body: expected the keys {', '.join(sorted(_BODY))}")
    if body["scenario_sha256"] != scenario_digest(scenario):
        raise CheckpointError(f"written for another scenario ({str(body['scenario'])[:60]!r}) or other programs")
    seed, step, messages, absent = body["seed"], body["step"], body["list"], body["absent"]
    if type(seed) is not int or not 0 <= seed <= MAX_SEED:
        raise CheckpointError("seed: expected an integer in 0..2**128-1")
    if type(step) is not int or not 0 <= step <= MAX_STEP:
        raise CheckpointError(f"step: expected an integer in 0..{MAX_STEP:,}")
    try:
        sim = Simulation(scenario, seed=seed)
    except (ValueError, TypeError):
        raise CheckpointError(f"seed {seed} is not usable") from None
    _check_absent(absent, sim.n, step)
    state = body["sim"]
    if isinstance(state, dict):  # the system's list and step, beside "sim", back in its snapshot
        state = {**state, "list": messages, "step": step}
    sim.restore(state, step)
    return sim, step, list(messages), [(a[0], a[1], a[2]) for a in absent]


def _check_absent(absent: Any, robots: int, step: int) -> None:
    if not isinstance(absent, list) or len(absent) > (step + 1) * robots:
        raise CheckpointError(f"absent: expected at most {(step + 1) * robots:,} [step, robot, reason] entries")
    for a in absent:
        if not (isinstance(a, list) and len(a) == 3 and type(a[0]) is int and type(a[1]) is int):
            raise CheckpointError("absent: expected [step, robot, reason] entries")
        if not 0 <= a[0] <= step:
            raise CheckpointError(f"absent: step {a[0]:,} is outside 0..{step:,}")
        if not 1 <= a[1] <= robots:
            raise CheckpointError(f"absent: robot {a[1]:,} is outside 1..{robots}")
        if not isinstance(a[2], str) or len(a[2]) > MAX_REASON:
            raise CheckpointError(f"absent: a reason must be a string of at most {MAX_REASON} characters")


# --- the trace of a resumed run ----------------------------------------------------------------


def continue_trace(path: Path, step: int, sim: Simulation) -> int:
    """Make the trace at ``path`` ready for a run resumed at ``step``: cut what follows that step.

    A missing or empty file is left as it is (the resumed run's lines are the whole file).
    Otherwise it must be the trace of the run the checkpoint was taken from: a header of the
    same scenario and seed, then a line for each step up to ``step``. The lines after it (the
    first run wrote each step's trace line before its checkpoint, and up to ``--checkpoint-every``
    of them past the last one) are cut: the resumed run writes them again, so the file becomes
    the uninterrupted run's trace.

    Returns:
        How many lines were cut.

    Raises:
        ConfigError: the file is not that trace (nothing is changed).
    """
    if not path.exists():
        return 0
    f = open_regular(path, "trace to continue", option="--trace")  # a FIFO or a device is refused unread

    def readline() -> bytes:
        line = f.readline(MAX_TRACE_LINE_BYTES + 1)
        if len(line) > MAX_TRACE_LINE_BYTES:
            raise ConfigError(f"--trace {path}: a line longer than MAX_TRACE_LINE_BYTES ({MAX_TRACE_LINE_BYTES:,})")
        return line

    with f:
        head = readline()
        if not head:
            return 0
        header = _json_line(head)
        if header.get("format") != "mrcps-trace" or "step" in header:
            raise ConfigError(f"--trace {path}: not a trace with a header: give a new path for the resumed run")
        if header.get("scenario") != sim.scenario.name or header.get("seed") != sim.seed:
            raise ConfigError(
                f"--trace {path}: the trace of another run (scenario {str(header.get('scenario'))[:40]!r}, seed "
                f"{str(header.get('seed'))[:20]}), not the checkpoint's: give a new path for the resumed run"
            )
        line, seen = b"", -1
        for seen in range(step + 1):
            line = readline()
            if not line.endswith(b"\n") or _json_line(line).get("step") != seen:
                break
        else:
            seen = step + 1
        if seen <= step:
            raise ConfigError(
                f"--trace {path}: holds steps 0..{seen - 1} only, the checkpoint is at step {step}: "
                "not the trace of the run that wrote it (give a new path for the resumed run)"
            )
        cut = f.tell()
        rest = sum(1 for _ in f)
    os.truncate(path, cut)
    return rest


def _json_line(line: bytes) -> dict[str, Any]:
    try:
        value = json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError):
        return {}
    return value if isinstance(value, dict) else {}
