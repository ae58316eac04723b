"""Multi-robot systems described in TOML files.

Example file::

    [system]
    payload = 3              # payload bits k (default: the widest program's payload)
    capacity = 32            # list capacity m (default: no limit)
    policy = "priority"      # priority | strength | random
    fairness = true          # deal list space round-robin between robots on overflow
    conflicts = "precedence" # precedence | priority | refuse
    external_first = true
    seed = 0

    [[robot]]
    name = "scout"           # default: robot<j>
    program = "clyde.prs"    # a robot-relative program (or a list of them, combined), relative to this file
    controller = "program"   # program | random (a simulation's baseline: one legal command a step)
    codebook = "default"     # default | full | a table {code = "COMMAND"}
    subroutines = 2          # N for EXECUTE n
    epsilon = 15.0           # degrees for LEFT / RIGHT
    count = 1                # this many robots, named <name>1 … <name>count when count > 1

Every error names the file and the key, e.g. ``fleet.toml: robot[2].program: …``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mrcps.errors import ConfigError, MrcpsError
from mrcps.mrc.commands import Codebook
from mrcps.mrc.program import RobotProgram, load_program
from mrcps.mrc.system import MRCSystem, RobotSpec

__all__ = ["CONTROLLERS", "SystemConfig", "load_system", "parse_system_tables", "read_system_config", "read_toml"]

_SYSTEM_KEYS = {"payload", "capacity", "policy", "fairness", "conflicts", "external_first", "seed"}
_ROBOT_KEYS = {"name", "program", "codebook", "subroutines", "epsilon", "count", "controller"}
CONTROLLERS = ("program", "random")


@dataclass
class SystemConfig:
    """A parsed system file: robot specs and ``[system]`` options (as ``MRCSystem`` keywords)."""

    path: Path
    robots: list[RobotSpec]
    options: dict[str, Any]

    def build(self, **overrides: Any) -> MRCSystem:
        """An :class:`MRCSystem`; ``overrides`` (not ``None``) replace the file's options."""
        options = {**self.options, **{k: v for k, v in overrides.items() if v is not None}}
        try:
            return MRCSystem(self.robots, **options)
        except ConfigError as exc:
            raise ConfigError(f"{self.path}: {exc}") from None


def _typed(value: Any, kind: type | tuple[type, ...], where: str, what: str) -> Any:
    if isinstance(value, bool) and kind is not bool and bool not in (kind if isinstance(kind, tuple) else (kind,)):
        raise ConfigError(f"{where}: expected {what}, got {value!r}")
    if not isinstance(value, kind):
        raise ConfigError(f"{where}: expected {what}, got {value!r}")
    return value


def _table(value: Any, where: str, allowed: set[str]) -> dict[str, Any]:
    """``value`` as a TOML table whose keys are all ``allowed``."""
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: expected a table")
    unknown = set(value) - allowed
    if unknown:
        raise ConfigError(f"{where}.{sorted(unknown)[0]}: unknown key (expected {', '.join(sorted(allowed))})")
    return value


def _system_options(table: Any, path: Path) -> dict[str, Any]:
    where = f"{path}: system"
    table = _table(table, where, _SYSTEM_KEYS)
    out: dict[str, Any] = {}
    for key, kind, what in [
        ("payload", int, "an integer >= 1"),
        ("capacity", int, "an integer >= 1"),
        ("seed", int, "an integer"),
        ("policy", str, "a policy name"),
        ("conflicts", str, "a resolver name"),
        ("fairness", bool, "true or false"),
        ("external_first", bool, "true or false"),
    ]:
        if key in table:
            out[key] = _typed(table[key], kind, f"{where}.{key}", what)
    for key in ("payload", "capacity"):
        if key in out and out[key] < 1:
            raise ConfigError(f"{where}.{key}: expected an integer >= 1, got {out[key]}")
    return out


def _codebook(value: Any, payload: int, where: str) -> Codebook | None:
    try:
        if isinstance(value, str):
            return Codebook.named(value, payload)
        if isinstance(value, dict):
            return Codebook(
                {str(k): _typed(v, str, f"{where}.{k}", "a command name") for k, v in value.items()}, payload
            )
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    raise ConfigError(f"{where}: expected 'default', 'full' or a table of code = command")


def read_system_config(path: str | Path) -> SystemConfig:
    """Read a system file.

    Raises:
        ConfigError: naming the file and key of the first problem (including program syntax errors).
    """
    path = Path(path)
    data = read_toml(path)
    unknown = set(data) - {"system", "robot"}
    if unknown:
        raise ConfigError(f"{path}: {sorted(unknown)[0]}: unknown table (expected [system] and [[robot]])")
    return parse_system_tables(data, path)


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file.

    Raises:
        ConfigError: unreadable or invalid, naming the file.
    """
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def _load_programs(value: Any, base: Path, where: str) -> RobotProgram:
    files = value if isinstance(value, list) else [value]
    if not files or not all(isinstance(f, str) for f in files):
        raise ConfigError(f"{where}: expected a file name or a list of file names, got {value!r}")
    try:
        programs = [load_program(base / f) for f in files]
        return programs[0].combine(*programs[1:])
    except MrcpsError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def parse_system_tables(data: dict[str, Any], path: Path, *, min_payload: int = 1) -> SystemConfig:
    """Build a :class:`SystemConfig` from the ``[system]`` and ``[[robot]]`` tables of ``data``.

    Args:
        data: the parsed TOML document.
        path: the file it came from (for messages and relative program paths).
        min_payload: the least payload the caller needs (a simulation's lock messages, say).
    """
    options = _system_options(data.get("system", {}), path)
    entries = data.get("robot")
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{path}: robot: at least one [[robot]] table is needed")
    parsed = []
    for n, entry in enumerate(entries, 1):
        where = f"{path}: robot[{n}]"
        entry = _table(entry, where, _ROBOT_KEYS)
        controller = _typed(entry.get("controller", "program"), str, f"{where}.controller", "a controller name")
        if controller not in CONTROLLERS:
            raise ConfigError(f"{where}.controller: expected one of {', '.join(CONTROLLERS)}, got {controller!r}")
        if "program" not in entry:
            if controller == "program":
                raise ConfigError(f"{where}.program: missing (the robot-relative program file)")
            program = RobotProgram((), 3, path=f"{where} (no program)")
        else:
            program = _load_programs(entry["program"], path.parent, f"{where}.program")
        parsed.append((n, entry, where, program))
    payload = max(options.get("payload") or max(p.payload for *_, p in parsed), min_payload)
    if payload != options.get("payload"):
        options["payload"] = payload
    robots: list[RobotSpec] = []
    for _, entry, where, program in parsed:
        count = _typed(entry.get("count", 1), int, f"{where}.count", "an integer >= 1")
        if count < 1:
            raise ConfigError(f"{where}.count: expected an integer >= 1, got {count}")
        base = _typed(entry.get("name", ""), str, f"{where}.name", "a name")
        if base and not base.replace("_", "a").replace("-", "a").isalnum():
            raise ConfigError(f"{where}.name: {base!r} is not an identifier (letters, digits, '_' and '-')")
        book = _codebook(entry["codebook"], payload, f"{where}.codebook") if "codebook" in entry else None
        subs = _typed(entry.get("subroutines", 0), int, f"{where}.subroutines", "an integer >= 0")
        eps = float(_typed(entry.get("epsilon", 15.0), (int, float), f"{where}.epsilon", "a number of degrees"))
        controller = entry.get("controller", "program")
        for c in range(1, count + 1):
            index = len(robots) + 1
            name = (f"{base}{c}" if count > 1 else base) if base else f"robot{index}"
            robots.append(RobotSpec(name, program, book, subs, eps, controller=controller))
    names = [r.name for r in robots]
    dup = next((x for x in names if names.count(x) > 1), None)
    if dup:
        raise ConfigError(f"{path}: robot: the name {dup!r} is used twice")
    return SystemConfig(path, robots, options)


def load_system(path: str | Path, **overrides: Any) -> MRCSystem:
    """Read a system file and build the :class:`MRCSystem` (``overrides`` replace ``[system]`` options)."""
    return read_system_config(path).build(**overrides)
