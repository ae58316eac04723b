"""The multi-robot production system ``{production_set_1 … production_set_r, message_list_m}`` (§3.1).

Each robot has its own production set, compiled from a robot-relative program for
its index (:mod:`mrcps.mrc.program`), and every set is matched *separately* against
the one shared message list, as it would be on a robot processor of its own. The
robots' postings and the outside world's messages are merged into the new list
under the list's capacity, optionally with per-robot fairness
(:func:`mrcps.selection.select_fair`). Then each robot's control messages on the new
list (selected with its control segment's mask) are translated by its codebook into
robot control commands, interpretation conflicts are resolved
(:mod:`mrcps.mrc.conflicts`), and the commands are applied to the robot's state
model (:mod:`mrcps.mrc.robot`); refusals and conflicts are recorded.

Example:
    >>> from mrcps.mrc.program import parse_program
    >>> prog = parse_program("00011 / 10000\\n10000 / 10001\\n")
    >>> mrc = MRCSystem([RobotSpec("a", prog), RobotSpec("b", prog)], payload=3)
    >>> mrc.layout.width
    7
    >>> rec = mrc.reset(["0100011"])   # robot 1 sees the elephant far away
    >>> rec = mrc.step()
    >>> rec.messages, rec.robots[0].commands
    (['0110000'], ['HALT'])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mrcps.bits import to_bits
from mrcps.errors import ConfigError
from mrcps.matching import ArrayMatcher, CompiledSet, HashMatcher, Matcher
from mrcps.message_list import MessageList, encode_messages
from mrcps.mrc.commands import Codebook, RobotCommand
from mrcps.mrc.conflicts import Conflict, resolve
from mrcps.mrc.program import RobotProgram
from mrcps.mrc.robot import Nothing, Outcome, Robot, RobotState, Surroundings
from mrcps.mrc.tags import TagLayout
from mrcps.production import Condition, ProductionSet
from mrcps.selection import Candidate, Selection, check_policy, select, select_fair
from mrcps.system import AUTO_ARRAY_THRESHOLD, Run
from mrcps.trace import StepRecord
from mrcps.world import OutsideWorld, Posting

__all__ = [
    "MRCStepRecord",
    "MRCSystem",
    "RobotPosting",
    "RobotSpec",
    "RobotStep",
    "make_matcher_for",
    "rank_candidates",
]


@dataclass(frozen=True)
class RobotSpec:
    """One robot of a system: its name, program, codebook and arm.

    Attributes:
        name: an identifier, used as the prefix of its productions' labels.
        program: the robot-relative program it runs.
        codebook: control payload → command; ``None`` means the default codebook.
        subroutines: N, the number of EXECUTE subroutines.
        epsilon: ε, the LEFT/RIGHT rotation in degrees.
        state: the initial robot state (coupled and halted by default).
        controller: ``program`` (its productions decide) or another controller name that a
            simulation understands (``random``: one legal command drawn each step).
    """

    name: str
    program: RobotProgram
    codebook: Codebook | None = None
    subroutines: int = 0
    epsilon: float = 15.0
    state: RobotState = field(default_factory=RobotState)
    controller: str = "program"


@dataclass(frozen=True)
class RobotPosting:
    """What one robot processor posts for a step: its candidate messages and the labels that fired."""

    candidates: tuple[Candidate, ...]
    fired: tuple[str, ...]


@dataclass
class RobotStep:
    """What one robot did in one step."""

    index: int
    name: str
    fired: list[str]
    commands: list[str]
    outcomes: list[Outcome]
    conflicts: list[Conflict]

    def to_json(self) -> dict[str, Any]:
        """``{"name", "fired", "commands", "refused", "conflicts"}``."""
        return {
            "name": self.name,
            "fired": self.fired,
            "commands": self.commands,
            "refused": [{"command": o.name, "reason": o.reason} for o in self.outcomes if not o.applied],
            "conflicts": [c.to_json() for c in self.conflicts],
        }


class MRCStepRecord(StepRecord):
    """A step record with what each robot did (``robots``, in index order)."""

    robots: list[RobotStep]

    def to_json(self) -> dict[str, Any]:
        """The core record plus ``"robots": {"1": {...}, …}``."""
        out = super().to_json()
        out["robots"] = {str(r.index): r.to_json() for r in self.robots}
        return out


class MRCSystem:
    """r production sets and one shared message list.

    Args:
        robots: the robots, indexed 1..r in this order.
        payload: the payload width k; defaults to the widest program's payload.
        capacity: the list capacity m (default: no limit).
        policy: ``priority``, ``strength`` or ``random``.
        seed: seeds the random policies.
        fairness: deal list space round-robin between robots when it overflows.
        external_first: keep external messages first.
        conflicts: ``precedence``, ``priority`` or ``refuse``.
        surroundings: what the robots can sense (default: nothing).
        protect: patterns of messages that capacity selection never drops (lock messages, say);
            they are kept first and count against the capacity.

    Raises:
        ConfigError: no robots, duplicate names, a program wider than the payload, and the like.
    """

    def __init__(
        self,
        robots: Sequence[RobotSpec],
        *,
        payload: int | None = None,
        capacity: int | None = None,
        policy: str | None = None,
        seed: int | None = None,
        fairness: bool = False,
        external_first: bool = True,
        conflicts: str = "precedence",
        surroundings: Surroundings | None = None,
        protect: Sequence[str] = (),
    ) -> None:
        if not robots:
            raise ConfigError("a multi-robot system needs at least one robot")
        names = [r.name for r in robots]
        if len(set(names)) != len(names):
            raise ConfigError(f"robot names must be distinct: {names}")
        self.specs = list(robots)
        self.layout = TagLayout(len(robots), payload or max(r.program.payload for r in robots))
        self.width = self.layout.width
        if capacity is not None and capacity < 1:
            raise ConfigError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.policy = check_policy(policy or "priority")
        resolve([], conflicts)  # validates the resolver name
        self.conflicts = conflicts
        self.fairness = fairness
        self.external_first = external_first
        self.rng = np.random.default_rng(seed)
        self.surroundings: Surroundings = surroundings or Nothing()
        self.sets: list[ProductionSet] = [
            spec.program.compile(self.layout, j, prefix=f"{spec.name}.") for j, spec in enumerate(robots, 1)
        ]
        self.codebooks = [spec.codebook or _default_codebook(self.layout.payload) for spec in robots]
        self.robots = [
            Robot(j, subroutines=spec.subroutines, epsilon=spec.epsilon, state=spec.state)
            for j, spec in enumerate(robots, 1)
        ]
        self._matchers: list[Matcher] = [_matcher(ps) for ps in self.sets]
        self._control = [self.layout.segment(j, "control") for j in range(1, len(robots) + 1)]
        self._protect = [(c.mask, c.value) for c in map(Condition, protect)]
        from mrcps.learning.bidding import BidParams

        self.bid_params = BidParams()
        self.step_index = 0
        self._state: tuple[int, ...] = ()

    @property
    def messages(self) -> MessageList:
        """The shared message list."""
        return MessageList(self._state, self.width)

    def state_key(self) -> tuple[int, ...]:
        """The list, as an exact hashable key."""
        return self._state

    def reset(self, messages: Posting = ()) -> MRCStepRecord:
        """Place the initial messages on the list (step 0) and interpret its control messages."""
        self.step_index = 0
        ext = encode_messages(messages, self.width)
        return self._build(ext, [[] for _ in self.specs], [[] for _ in self.specs])

    def step(self, external: Posting = ()) -> MRCStepRecord:
        """Match every robot's set against the list, rebuild it, and run the robots' commands."""
        ext = encode_messages(external, self.width)
        sat = [m.satisfied_ints(self._state) for m in self._matchers]
        self.step_index += 1
        return self._build(ext, [self.candidates(j, s) for j, s in enumerate(sat)], self._fired_labels(sat))

    def step_with(self, external: Posting, postings: Sequence[RobotPosting | None]) -> MRCStepRecord:
        """A step whose matching was done elsewhere (by robot processors): merge their postings.

        Args:
            external: the outside world's messages for the new list.
            postings: per robot (index order), what its processor posted, or ``None`` when it is
                absent: its segment then gets nothing from it.

        Raises:
            ConfigError: a posting list of the wrong length.
        """
        if len(postings) != len(self.specs):
            raise ConfigError(f"expected {len(self.specs)} postings, got {len(postings)}")
        ext = encode_messages(external, self.width)
        self.step_index += 1
        return self._build(
            ext, [list(p.candidates) if p else [] for p in postings], [list(p.fired) if p else [] for p in postings]
        )

    def candidates(self, robot: int, satisfied: Sequence[int]) -> list[Candidate]:
        """What robot ``robot`` (0-based) posts when its productions ``satisfied`` fire.

        Under the ``bid`` policy each candidate's ``strength`` is its best producer's effective bid
        (without noise, :mod:`mrcps.learning.bidding`).
        """
        if self.policy == "bid":
            return bid_candidates(self.sets[robot], robot, satisfied, self.bid_params)
        return rank_candidates(self.sets[robot], robot, satisfied)

    def _fired_labels(self, sat: Sequence[Sequence[int]]) -> list[list[str]]:
        return [[self.sets[j][i].label for i in idx] for j, idx in enumerate(sat)]

    def run(self, init: Posting = (), world: OutsideWorld | None = None, *, max_steps: int = 1000) -> Run:
        """A run, as :meth:`mrcps.ProductionSystem.run`, yielding :class:`MRCStepRecord` objects."""
        from mrcps.world import Silence

        return Run(self, init, world or Silence(), max_steps)  # type: ignore[arg-type]

    # ---------------------------------------------------------------------------------------------

    def _build(self, ext: list[int], per_robot: list[list[Candidate]], fired: list[list[str]]) -> MRCStepRecord:
        external = list(dict.fromkeys(ext))
        ext_set = set(external)
        groups: list[list[Candidate]] = []
        best: dict[int, Candidate] = {}
        for mine in per_robot:
            for c in mine:
                a = c.message
                if a not in ext_set and (
                    a not in best or (c.priority, c.strength) > (best[a].priority, best[a].strength)
                ):
                    best[a] = c
            groups.append([c for c in mine if c.message not in ext_set])
        protected = [m for m in dict.fromkeys([*external, *best]) if self._protected(m)] if self._protect else []
        capacity, pool = self.capacity, best
        if protected:  # kept first, whatever the policy; they count against the capacity
            keep = set(protected)
            external = [m for m in external if m not in keep]
            groups = [[c for c in g if c.message not in keep] for g in groups]
            pool = {a: c for a, c in best.items() if a not in keep}
            capacity = None if capacity is None else max(0, capacity - len(keep))
        if capacity == 0:
            chosen = Selection([], [*external, *pool], False)
        elif self.fairness:
            chosen = select_fair(
                external,
                groups,
                capacity,
                self.policy,
                self.rng,
                external_first=self.external_first,
                start=self.step_index,
            )
        else:
            chosen = select(
                external, list(pool.values()), capacity, self.policy, self.rng, external_first=self.external_first
            )
        state = tuple(sorted({*protected, *chosen.kept}))
        self._state = state
        robots = self._interpret(state, fired, best)
        labels = [label for f in fired for label in f]
        record = MRCStepRecord(
            self.step_index,
            self.width,
            len(state),
            lambda: state,
            lambda: range(len(labels)),
            labels,
            chosen.dropped,
            lambda: ext,
            chosen.drew_random,
        )
        record.robots = robots
        return record

    def _protected(self, message: int) -> bool:
        return any(message & mask == value for mask, value in self._protect)

    def _interpret(self, state: tuple[int, ...], fired: list[list[str]], best: dict[int, Candidate]) -> list[RobotStep]:
        steps = []
        k = self.layout.payload
        for j, spec in enumerate(self.specs):
            seg, book, robot = self._control[j], self.codebooks[j], self.robots[j]
            mask, value = seg.mask, seg.value
            commands: list[RobotCommand] = []
            priorities: dict[RobotCommand, int] = {}
            outcomes: list[Outcome] = []
            for m in state:
                if m & mask != value:
                    continue
                payload = to_bits(m, self.width)[-k:]
                cmd = book.command(payload)
                if cmd is None:
                    outcomes.append(
                        Outcome(None, False, f"no command in the codebook for control payload {payload}", code=payload)
                    )
                    continue
                commands.append(cmd)
                c = best.get(m)
                priorities[cmd] = max(priorities.get(cmd, c.priority if c else 0), c.priority if c else 0)
            kept, conflicts = resolve(commands, self.conflicts, priorities)
            outcomes += [robot.apply(c, self.surroundings) for c in kept]
            steps.append(RobotStep(j + 1, spec.name, fired[j], [str(c) for c in kept], outcomes, conflicts))
        return steps


def rank_candidates(ps: ProductionSet, robot: int, satisfied: Sequence[int]) -> list[Candidate]:
    """One candidate per distinct action of the satisfied productions, carrying its best producer's
    priority and strength; ``order`` is ``robot * 1_000_000 + index`` (robot 0-based), so that ties
    break the same way wherever the matching ran."""
    mine: dict[int, Candidate] = {}
    for i in satisfied:
        p = ps.productions[i]
        a = p.action_value
        cur = mine.get(a)
        if cur is None or (p.priority, p.strength) > (cur.priority, cur.strength):
            mine[a] = Candidate(a, p.priority, p.strength, robot * 1_000_000 + i)
    return list(mine.values())


def bid_candidates(
    ps: ProductionSet,
    robot: int,
    satisfied: Sequence[int],
    params: Any,
    strengths: Sequence[float] | None = None,
    rng: np.random.Generator | None = None,
) -> list[Candidate]:
    """One candidate per distinct action, carrying the highest effective bid among its producers.

    Args:
        strengths: current strengths by production (default: the productions' own).
        rng: draws the bid noise when given.
    """
    from mrcps.learning.bidding import effective_bid, specificity

    mine: dict[int, Candidate] = {}
    for i in satisfied:
        p = ps.productions[i]
        s = p.strength if strengths is None else strengths[i]
        e = effective_bid(s, specificity(p), params, rng)
        cur = mine.get(p.action_value)
        if cur is None or e > cur.strength:
            mine[p.action_value] = Candidate(p.action_value, p.priority, e, robot * 1_000_000 + i)
    return list(mine.values())


def make_matcher_for(ps: ProductionSet) -> Matcher:
    """The matcher ``auto`` picks: hash for small sets, the vectorised one for large."""
    return _matcher(ps)


def _default_codebook(payload: int) -> Codebook:
    return Codebook.default(payload) if payload >= 3 else Codebook({}, payload)


def _matcher(ps: ProductionSet) -> Matcher:
    compiled = CompiledSet.build(ps)
    if len(ps) > AUTO_ARRAY_THRESHOLD:
        return ArrayMatcher(compiled)
    return HashMatcher(compiled)
