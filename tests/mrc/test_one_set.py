"""One compiled set for the whole system gives what per-robot matching gives (the reference)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from mrc.reference import ReferenceMRC
from mrcps.mrc.program import parse_program
from mrcps.mrc.system import MRCSystem, RobotSpec
from mrcps.mrc.tags import TagLayout
from mrcps.selection import POLICIES


def _bits(draw: st.DrawFn, n: int, alphabet: str) -> str:
    return "".join(draw(st.sampled_from(alphabet)) for _ in range(n))


@st.composite
def actions(draw: st.DrawFn, robots: int, payload: int, content: int) -> str:
    """An action in one of the robot's own segments (posted-global, addressed included)."""
    target = draw(st.sampled_from(["rel", "rel", "posted", "addressed"]))
    if target == "rel":
        return draw(st.sampled_from(["01", "10", "10", "11"])) + _bits(draw, payload, "01")
    if target == "posted" or content < 1:
        return "@self.posted:" + _bits(draw, payload, "01")
    return f"@self>{draw(st.integers(0, robots))}:" + _bits(draw, content, "01")


@st.composite
def programs(draw: st.DrawFn, robots: int, payload: int) -> str:
    """A robot-relative program: relative conditions and actions, negations, conjunctions, absolute references."""
    content = TagLayout(robots, payload).content_bits
    pool = [draw(actions(robots, payload, content)) for _ in range(draw(st.integers(1, 3)))]
    lines = []
    for n in range(draw(st.integers(1, 8))):
        conds = []
        for _ in range(draw(st.integers(1, 3))):
            kind = draw(st.sampled_from(["rel", "rel", "rel", "global", "posted"]))
            if kind == "rel":
                body = draw(st.sampled_from(["00", "01", "10", "11"])) + _bits(draw, payload, "01***")
            elif kind == "global":
                body = "@global:" + _bits(draw, payload, "01*")
            else:
                who = draw(st.sampled_from(["*", "self", *map(str, range(1, robots + 1))]))
                body = f"@{who}.posted:" + _bits(draw, payload, "01*")
            conds.append(("~" if draw(st.integers(0, 4)) == 0 else "") + body)
        action = draw(st.sampled_from(pool))  # few distinct actions: producers compete for them
        prio = draw(st.integers(0, 2))
        strength = draw(st.sampled_from([0.0, 0.5, 1.0, 2.0, 3.0]))
        lines.append(f"q{n}: {', '.join(conds)} / {action} priority={prio} strength={strength}")
    return "\n".join(lines) + "\n"


@st.composite
def cases(draw: st.DrawFn) -> tuple[MRCSystem, ReferenceMRC, list[list[int]]]:
    robots = draw(st.integers(1, 4))
    payload = draw(st.integers(3, 5))
    specs = [
        RobotSpec(f"r{j}", parse_program(draw(programs(robots, payload)), path=f"<r{j}>")) for j in range(1, robots + 1)
    ]
    capacity = draw(st.one_of(st.none(), st.integers(1, 4), st.integers(1, 10)))
    layout = TagLayout(robots, payload)
    protect = draw(st.sampled_from([[], [layout.segment().pattern], [layout.addressed(None, 0)]]))
    options = {
        "payload": payload,
        "capacity": capacity,
        "policy": draw(st.sampled_from(POLICIES)),
        "seed": draw(st.integers(0, 3)),
        "fairness": draw(st.booleans()),
        "external_first": draw(st.booleans()),
        "conflicts": draw(st.sampled_from(["precedence", "priority", "refuse"])),
        "protect": protect,
        "protect_share": draw(st.one_of(st.none(), st.integers(0, 3))),
        "matcher": draw(st.sampled_from(["auto", "hash", "numpy", "numba"])),
    }
    system = MRCSystem(specs, **options)  # type: ignore[arg-type]
    reference = ReferenceMRC(system, protect=list(protect), seed=options["seed"])  # type: ignore[arg-type]
    k = payload
    # messages in the robots' segments and the global one, so that productions fire and lists overflow
    message = st.builds(
        lambda robot, seg, bits: robot << (k + 2) | seg << k | bits,
        st.integers(0, robots),
        st.integers(0, 3),
        st.integers(0, (1 << k) - 1),
    )
    posts = [draw(st.lists(message, max_size=8)) for _ in range(draw(st.integers(2, 6)))]
    return system, reference, posts


@settings(max_examples=300)
@given(cases())
def test_one_compiled_set_equals_per_robot_matching(case: tuple[MRCSystem, ReferenceMRC, list[list[int]]]) -> None:
    system, reference, posts = case
    for t, post in enumerate(posts):
        got = system.reset(post) if t == 0 else system.step(post)
        want = reference.reset(post) if t == 0 else reference.step(post)
        assert got.values == want["messages"], f"step {t}: lists differ"
        assert sorted(got.dropped) == [format(m, f"0{system.width}b") for m in want["dropped"]]
        assert [r.fired for r in got.robots] == want["fired"], f"step {t}: fired productions differ"
        assert [r.commands for r in got.robots] == want["commands"], f"step {t}: commands differ"
        assert [r.state for r in system.robots] == [r.state for r in reference.robots]


def test_compiled_set_owner_and_local_index() -> None:
    prog = parse_program("a: 00000 / 01000\nb: 01000 / 10000\n")
    mrc = MRCSystem([RobotSpec("x", prog), RobotSpec("y", parse_program("c: 00001 / 10001\n"))], payload=3)
    assert len(mrc.productions) == 3
    assert [mrc.robot_of(i) for i in range(3)] == [(1, 0), (1, 1), (2, 0)]  # robots 1…r
    assert mrc.productions.productions[2].label == "y.c"
