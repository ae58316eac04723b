"""Shared test helpers: hypothesis strategies and a plain reference of the paper's step."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from mrcps import Condition, Production, ProductionSet

settings.register_profile("ci", max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci" if os.environ.get("CI") else "dev")


def bits(width: int) -> st.SearchStrategy[str]:
    """Bit strings of exactly ``width`` characters."""
    return st.integers(0, (1 << width) - 1).map(lambda v: format(v, f"0{width}b"))


def instance(pattern: str, fill: int) -> str:
    """A message matching ``pattern``: stars filled from the bits of ``fill``."""
    out = []
    for i, ch in enumerate(pattern):
        out.append(str((fill >> (i % 61)) & 1) if ch == "*" else ch)
    return "".join(out)


@st.composite
def systems(draw: st.DrawFn, max_width: int = 300, max_productions: int = 12) -> tuple[ProductionSet, list[str]]:
    """A random production set and a message list that hits some of its conditions."""
    width = draw(st.one_of(st.integers(1, 8), st.integers(1, max_width)))
    star = draw(st.floats(0.0, 1.0))
    # few distinct care masks, as in real programs, so that groups hold several conditions
    masks = draw(st.lists(st.lists(st.booleans(), min_size=width, max_size=width), min_size=1, max_size=4))

    def pattern() -> str:
        mask = draw(st.sampled_from(masks))
        return "".join(
            "*" if (not m and draw(st.floats(0, 1)) < 0.5 + star / 2) else draw(st.sampled_from("01")) for m in mask
        )

    pool = [pattern() for _ in range(draw(st.integers(1, 8)))]
    prods = []
    for i in range(draw(st.integers(0, max_productions))):
        conds = tuple(
            Condition(draw(st.sampled_from(pool)), draw(st.booleans()) and draw(st.booleans()))
            for _ in range(draw(st.integers(1, 3)))
        )
        prods.append(
            Production(
                conds, draw(bits(width)), f"q{i}", draw(st.integers(-2, 2)), draw(st.sampled_from([0.0, 0.5, 1.0, 2.0]))
            )
        )
    ps = ProductionSet(tuple(prods), width)
    messages = [
        instance(draw(st.sampled_from(pool)), draw(st.integers(0, 2**61))) for _ in range(draw(st.integers(0, 6)))
    ]
    messages += draw(st.lists(bits(width), max_size=3))
    return ps, messages


def reference_step(
    ps: ProductionSet, messages: list[str], external: list[str], capacity: int | None = None
) -> tuple[list[str], list[str], list[str]]:
    """The paper's step with the ``priority`` policy, written as plainly as possible.

    Returns:
        (new list sorted, fired labels, dropped sorted).
    """

    def matches(pattern: str, m: str) -> bool:
        return all(p in ("*", b) for p, b in zip(pattern, m, strict=True))

    # "Once an empty message list appears, the system stops processing": nothing fires on it
    fired = [p for p in ps if all(any(matches(c.pattern, m) for m in messages) != c.negated for c in p.conditions)]
    fired = fired if messages else []
    ext = list(dict.fromkeys(external))
    internal: dict[str, Production] = {}
    for p in fired:
        if p.action in ext:
            continue
        best = internal.get(p.action)
        if best is None or (p.priority, p.strength) > (best.priority, best.strength):
            internal[p.action] = p
    order = {p.label: i for i, p in enumerate(ps)}
    ranked = sorted(internal.items(), key=lambda kv: (-kv[1].priority, -kv[1].strength, order[kv[1].label]))
    candidates = ext + [a for a, _ in ranked]
    kept = candidates if capacity is None else candidates[:capacity]
    dropped = [] if capacity is None else candidates[capacity:]
    return sorted(set(kept)), [p.label for p in fired], sorted(dropped)


ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
CLYDE = ROOT / "examples" / "clyde.prs"


def run_cli(capsys, *args: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    """``mrcps ARGS`` in this process: its exit code (a usage error refused while parsing too),
    stdout and stderr."""
    from mrcps.cli import main

    try:
        code = main(list(args))
    except SystemExit as exit:  # a usage error, refused while parsing
        code = int(exit.code or 0)
    out, err = capsys.readouterr()
    return code, out, err
