"""The README and the documentation site stay true to the code.

``make test`` also runs ``mkdocs build --strict`` (``make docs``): a broken link, a missing page or a
docstring the API reference cannot render fails there. These tests check what the build cannot: that
the README stays a newcomer's page, that every module has its API page and its line in the layout,
and that the option lists the docs print are the code's own.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mrcps.selection import POLICIES

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src" / "mrcps"
DOCS = ROOT / "docs"


def modules() -> list[str]:
    """Every module of the package, dotted (``mrcps.sim.world``); packages by their own name."""
    names = []
    for path in sorted(SRC.rglob("*.py")):
        parts = path.relative_to(SRC.parent).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def test_the_readme_is_short_and_names_the_two_commands() -> None:
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    assert "make demo" in text and "make test" in text


def test_every_page_the_readme_links_exists() -> None:
    text = (ROOT / "README.md").read_text()
    targets = re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", text)
    assert targets, "the README links its pages"
    assert [t for t in targets if not (ROOT / t).exists()] == []


def test_every_public_module_has_an_api_page() -> None:
    documented = set(
        re.findall(r"^::: (\S+)$", "\n".join(p.read_text() for p in (DOCS / "reference").glob("*.md")), re.M)
    )
    public = [m for m in modules() if not any(part.startswith("_") for part in m.split(".")) and not m.endswith(".cli")]
    own = {"mrcps.bench", "mrcps.cli_check", "mrcps.cli_support"}  # the command line's own
    public = [m for m in public if m not in own]
    assert [m for m in public if m not in documented] == []


def test_the_layout_page_names_every_module() -> None:
    sections = re.split(r"^## ", (DOCS / "layout.md").read_text(), flags=re.M)[1:]
    folders = {re.search(r"`(?:src/mrcps/|([a-z]+)/)`", s.splitlines()[0]).group(1) or "": s for s in sections}
    missing = []
    for path in sorted(SRC.rglob("*.py")):
        folder = path.parent.relative_to(SRC).as_posix().replace(".", "")
        if f"| `{path.name}` |" not in folders.get(folder, ""):
            missing.append(path.relative_to(SRC).as_posix())
    assert missing == []


@pytest.mark.parametrize(
    ("page", "pattern"),
    [("cli.md", r"--policy ([a-z|]+)"), ("rules.md", r"^policy priority +# optional: ([a-z |]+)$")],
)
def test_every_policy_option_lists_every_policy(page: str, pattern: str) -> None:
    listed = re.findall(pattern, (DOCS / page).read_text(), re.M)
    assert listed, f"{page} shows the policies"
    assert all({p.strip() for p in choice.split("|")} == set(POLICIES) for choice in listed), listed


def test_docstring_examples_use_the_section_name_the_api_reference_renders() -> None:
    """Google style's ``Examples:`` is what griffe renders as code; ``Example:`` becomes prose."""
    offenders = [
        f"{path.relative_to(SRC)}:{number}"
        for path in sorted(SRC.rglob("*.py"))
        for number, line in enumerate(path.read_text().splitlines(), start=1)
        if line.strip() == "Example:"
    ]
    assert offenders == []
