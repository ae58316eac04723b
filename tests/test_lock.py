"""The lock files ``requirements-*.lock`` against ``pyproject.toml``.

A fresh machine installs exactly what the locks say (``make demo``, ``make test``), and a user who
runs ``pip install mrcps`` gets whatever ``pyproject.toml``'s lower bounds admit: the two must agree,
or the bounds are not honest (a bound the lock does not satisfy was never tested).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from packaging.markers import Marker
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent
LOCKS = ROOT

# ``name==version ; marker \`` at the start of a line; hashes and comments follow on other lines
_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?==([^\s;\\]+)\s*(?:;\s*([^\\]+?))?\s*\\?$")


def locked(path: Path) -> dict[str, Version]:
    """The versions a lock file installs on this interpreter (its markers evaluated here)."""
    pins: dict[str, Version] = {}
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line or line[0] in " #-":
            continue
        match = _PIN.match(line)
        if match is None:
            raise AssertionError(f"{path.name}:{number}: not a pin: {line!r}")
        name, _, version, marker = match.groups()
        if marker is None or Marker(marker).evaluate():
            pins[canonicalize_name(name)] = Version(version)
    return pins


def project() -> dict[str, list[Requirement]]:
    """``pyproject.toml``'s requirements: the core under ``""``, then each extra."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    groups = {"": meta["dependencies"], **meta["optional-dependencies"]}
    return {extra: [Requirement(text) for text in reqs] for extra, reqs in groups.items()}


def tools() -> list[Requirement]:
    lines = (LOCKS / "requirements-tools.in").read_text().splitlines()
    return [Requirement(line) for line in lines if line.strip() and not line.startswith("#")]


def _unsatisfied(requirements: list[Requirement], pins: dict[str, Version]) -> list[str]:
    problems = []
    for req in requirements:
        if req.marker is not None and not req.marker.evaluate({"extra": ""}):
            continue
        version = pins.get(canonicalize_name(req.name))
        if version is None:
            problems.append(f"{req} is not in the lock")
        elif not req.specifier.contains(version, prereleases=True):
            problems.append(f"{req}: the lock has {version}")
    return problems


def test_the_test_lock_satisfies_every_bound_in_pyproject() -> None:
    pins = locked(LOCKS / "requirements-test.lock")
    every = [req for reqs in project().values() for req in reqs] + tools()
    assert _unsatisfied(every, pins) == []


def test_the_demo_lock_holds_what_make_demo_installs_at_the_test_locks_versions() -> None:
    demo, test = locked(LOCKS / "requirements-demo.lock"), locked(LOCKS / "requirements-test.lock")
    groups = project()
    assert _unsatisfied(groups[""] + groups["fast"] + groups["render"] + tools(), demo) == []
    assert {name: version for name, version in demo.items() if test.get(name) != version} == {}


@pytest.mark.parametrize("name", ["requirements-test.lock", "requirements-demo.lock"])
def test_every_pin_carries_a_hash(name: str) -> None:
    text = (LOCKS / name).read_text()
    blocks = re.split(r"\n(?=[A-Za-z0-9])", text.split("\n", 2)[2])
    assert blocks and all("--hash=sha256:" in block for block in blocks), name


def test_a_bound_the_lock_does_not_meet_is_reported() -> None:
    pins = {"numpy": Version("1.26.0")}
    assert _unsatisfied([Requirement("numpy>=2.0")], pins) == ["numpy>=2.0: the lock has 1.26.0"]
    assert _unsatisfied([Requirement("scipy>=1.0")], pins) == ["scipy>=1.0 is not in the lock"]
