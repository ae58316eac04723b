"""The multi-robot production system ``{production_set_1 … production_set_r, message_list_m}`` (§3.1).

Each robot has its own production set, compiled from a robot-relative program for its index
(:mod:`mrcps.mrc.program`). The robots' sets are compiled into **one** production set for the
whole system, with an owner (the robot) and an index within its robot's set for every
production, and matched **once** per step by the fast matcher: a production of robot ``j``
refers only to robot ``j``'s segments and the shared ones, so matching all sets at once
against the one list gives what each robot processor would find on its own (a hypothesis test
compares it with per-robot matching). :class:`MRCSystem` *is* a
:class:`~mrcps.system.ProductionSystem` over that set: one step, one candidate function
(:func:`mrcps.selection.candidates`), one run loop.

The robots' postings and the outside world's messages are merged into the new list under the
list's capacity ``m``, optionally with per-robot fairness (:func:`mrcps.selection.select_fair`).
**Protected** messages (the lock protocol's, say) are kept first when the list overflows, but
they count against ``m``: the outside world's protected messages come first, then the robots',
dealt round-robin from robot ``step mod r`` (so that no robot is always last), at most
``protect_share`` of them per robot (default ``ceil(m / (r + 1))``, a robot's fair share of the
list); the rest compete like any other message. Then each robot's control messages on the
new list (read from the control segment's tag bits, for all robots at once) are translated by its
codebook into robot control commands, interpretation conflicts are resolved
(:mod:`mrcps.mrc.conflicts`), and the commands are applied to the robot's state model
(:mod:`mrcps.mrc.robot`); refusals and conflicts are recorded. Only robots with control messages
do any work: interpretation is O(r + m) a step.

Examples:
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

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from mrcps.errors import ConfigError
from mrcps.message_list import rows_to_ints
from mrcps.mrc.commands import Codebook, RobotCommand
from mrcps.mrc.conflicts import Conflict, resolve
from mrcps.mrc.program import RobotProgram
from mrcps.mrc.robot import Nothing, Outcome, Robot, RobotState, Surroundings
from mrcps.mrc.tags import TagLayout
from mrcps.production import Condition, ProductionSet
from mrcps.selection import (
    Candidate,
    CandidateColumns,
    Selection,
    best_per_message,
    candidates,
    deal_round_robin,
    select,
    select_fair,
)
from mrcps.system import ProductionSystem
from mrcps.trace import StepRecord
from mrcps.world import Posting

__all__ = [
    "MRCStepRecord",
    "MRCSystem",
    "RobotPosting",
    "RobotSpec",
    "RobotStep",
    "refuse_unowned",
]


def refuse_unowned(layout: TagLayout, productions: ProductionSet, robots: np.ndarray) -> None:
    """Refuse a production whose action lies in a segment its robot may not write (the ownership
    table, :data:`~mrcps.mrc.tags.SEGMENT_WRITERS`), all productions at once. Every (re)load of an
    :class:`MRCSystem` runs it, whatever built the set (the compiler, learning's offspring).

    Args:
        layout: the system's tag layout.
        productions: the productions.
        robots: each production's robot (1..r).

    Raises:
        ConfigError: naming the first such production and the segment.
    """
    if layout.width <= 64:
        actions = np.fromiter((p.action_value for p in productions), dtype=np.uint64, count=len(productions))
        bad = np.flatnonzero(~layout.writable("robot", robots, actions)).tolist()
    else:
        owners = robots.tolist()
        bad = [i for i, p in enumerate(productions) if not layout.may_write("robot", owners[i], p.action_value)]
    if bad:
        p = productions[bad[0]]
        raise ConfigError(f"production {p.label}: {layout.refusal('robot', int(robots[bad[0]]), p.action_value)}")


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


class RobotPosting(NamedTuple):
    """What one robot processor posts for a step: its candidate messages and the labels that fired."""

    candidates: tuple[Candidate, ...] | np.ndarray  # tuples, or a batched post's structured array
    fired: tuple[str, ...]


@dataclass(slots=True)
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
    """A step record with what each robot did.

    ``robots`` lists every robot's :class:`RobotStep` (index order, built when first asked);
    ``acted`` holds only the robots that had control messages this step (0-based index → step),
    which is what a world with a thousand robots iterates.
    """

    acted: dict[int, RobotStep]
    _fired_by: Callable[[], list[list[str]]]
    _names: Sequence[str]

    @cached_property
    def robots(self) -> list[RobotStep]:
        """Every robot's step, in index order."""
        fired = self._fired_by()
        out = []
        for j, name in enumerate(self._names):
            done = self.acted.get(j)
            if done is None:
                out.append(RobotStep(j + 1, name, fired[j], [], [], []))
            else:
                done.fired = fired[j]
                out.append(done)
        return out

    def to_json(self) -> dict[str, Any]:
        """The core record plus ``"robots": {"1": {...}, …}``."""
        out = super().to_json()
        out["robots"] = {str(r.index): r.to_json() for r in self.robots}
        return out


class MRCSystem(ProductionSystem):
    """r production sets and one shared message list.

    Args:
        robots: the robots, indexed 1..r in this order.
        payload: the payload width k; defaults to the widest program's payload.
        capacity: the list capacity m (default: no limit).
        policy: ``priority``, ``strength``, ``random`` or ``bid``.
        seed: seeds the random policies.
        fairness: deal list space round-robin between robots when it overflows.
        external_first: keep external messages first.
        conflicts: ``precedence``, ``priority`` or ``refuse``.
        surroundings: what the robots can sense (default: nothing).
        protect: patterns of the messages kept first when the list overflows (the lock protocol's);
            they count against the capacity.
        protect_share: at most this many of one robot's protected messages are kept first
            (default ``ceil(m / (r + 1))``).
        matcher: as :class:`~mrcps.system.ProductionSystem`'s.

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
        protect_share: int | None = None,
        matcher: str = "auto",
    ) -> None:
        if not robots:
            raise ConfigError("a multi-robot system needs at least one robot")
        names = [r.name for r in robots]
        if len(set(names)) != len(names):
            raise ConfigError(f"robot names must be distinct: {names}")
        self.specs = list(robots)
        self.layout = TagLayout(len(robots), payload or max(r.program.payload for r in robots))
        if capacity is not None and capacity < 1:
            raise ConfigError(f"capacity must be >= 1, got {capacity}")
        resolve([], conflicts)  # validates the resolver name
        self.conflicts = conflicts
        self.fairness = fairness
        self.surroundings: Surroundings = surroundings or Nothing()
        self.sets: list[ProductionSet] = [
            spec.program.compile(self.layout, j, prefix=f"{spec.name}.") for j, spec in enumerate(robots, 1)
        ]
        default_book = _default_codebook(self.layout.payload)
        self.codebooks = [spec.codebook or default_book for spec in robots]
        tables: dict[int, dict[int, RobotCommand]] = {}
        for book in self.codebooks:
            tables.setdefault(id(book), _code_table(book))
        self._decode = [tables[id(book)] for book in self.codebooks]
        self._book_of = [id(book) for book in self.codebooks]
        self._plans: dict[tuple[int, tuple[int, ...]], _Plan] = {}
        self.robots = [
            Robot(j, subroutines=spec.subroutines, epsilon=spec.epsilon, state=spec.state)
            for j, spec in enumerate(robots, 1)
        ]
        self._protect = [(c.mask, c.value) for c in map(Condition, protect)]
        if protect_share is not None and protect_share < 0:
            raise ConfigError(f"protect_share must be >= 0, got {protect_share}")
        share = math.ceil(capacity / (len(robots) + 1)) if capacity is not None else None
        self.protect_share = protect_share if protect_share is not None else share
        super().__init__(
            self._combined(),
            capacity=capacity,
            policy=policy or "priority",
            seed=seed,
            external_first=external_first,
            matcher=matcher,
        )
        self._by_group = fairness
        self._names = [spec.name for spec in self.specs]

    # --- the one compiled set ---------------------------------------------------------------

    def _combined(self) -> ProductionSet:
        prods = tuple(p for ps in self.sets for p in ps.productions)
        return ProductionSet(prods, self.layout.width)

    def _load(self, productions: ProductionSet, group: Any = 0, local: Any = None) -> None:
        self.__dict__.pop("_label_index", None)
        sizes = [len(ps) for ps in self.sets]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.owner = np.repeat(np.arange(len(sizes), dtype=np.int64), sizes)
        local_index = np.arange(int(self.offsets[-1]), dtype=np.int64) - self.offsets[self.owner]
        refuse_unowned(self.layout, productions, self.owner + 1)
        super()._load(productions, self.owner, local_index)

    def set_program(self, robot: int, program: RobotProgram, strengths: Sequence[float] | None = None) -> None:
        """Give robot ``robot`` (0-based) a new program (learning's offspring); the list is kept.

        Args:
            strengths: the new productions' current strengths (default: the program's own).
        """
        self.set_programs({robot: (program, strengths)})

    def set_programs(self, programs: dict[int, tuple[RobotProgram, Sequence[float] | None]]) -> None:
        """Give several robots (0-based) new programs and strengths at once: one recompilation of the
        whole set, whatever their number; the other robots keep their strengths.

        Raises:
            ConfigError: a program that does not compile for its robot (nothing is changed then).
        """
        compiled = {
            j: program.compile(self.layout, j + 1, prefix=f"{self.specs[j].name}.")
            for j, (program, _) in programs.items()
        }
        kept = {j: self.strengths[self.offsets[j] : self.offsets[j + 1]].copy() for j in range(len(self.sets))}
        for j, ps in compiled.items():
            self.specs[j] = replace(self.specs[j], program=programs[j][0])
            self.sets[j] = ps
        self._load(self._combined())
        for j in range(len(self.sets)):
            if j not in compiled:
                self.strengths[self.offsets[j] : self.offsets[j + 1]] = kept[j]
            elif programs[j][1] is not None:
                self.set_strengths(j, programs[j][1])  # type: ignore[arg-type]

    def set_strengths(self, robot: int, strengths: Sequence[float]) -> None:
        """Set the current strengths of robot ``robot``'s (0-based) productions, in its file order."""
        lo, hi = int(self.offsets[robot]), int(self.offsets[robot + 1])
        if len(strengths) != hi - lo:
            raise ConfigError(f"robot {robot + 1} has {hi - lo} productions, got {len(strengths)} strengths")
        self.strengths[lo:hi] = strengths

    @cached_property
    def _label_index(self) -> dict[str, int]:
        return {label: i for i, label in enumerate(self._labels)}

    def robot_of(self, production: int) -> tuple[int, int]:
        """The robot (0-based) that owns production ``production`` of the whole set, and its index there."""
        j = int(self.owner[production])
        return j, production - int(self.offsets[j])

    # --- steps --------------------------------------------------------------------------------

    def reset(self, messages: Posting = ()) -> MRCStepRecord:
        """Place the initial messages on the list (step 0) and interpret its control messages."""
        record = super().reset(messages)
        assert isinstance(record, MRCStepRecord)
        return record

    def step(self, external: Posting = ()) -> MRCStepRecord:
        """Match every robot's set against the list (at once), rebuild it, and run the robots' commands."""
        record = super().step(external)
        assert isinstance(record, MRCStepRecord)
        return record

    def step_with(
        self,
        external: Posting,
        postings: Sequence[RobotPosting | None],
        made: Callable[[MRCStepRecord], None] | None = None,
    ) -> MRCStepRecord:
        """A step whose matching was done elsewhere (by robot processors): merge their postings.

        Args:
            external: the outside world's messages for the new list.
            postings: per robot (index order), what its processor posted, or ``None`` when it is
                absent: its segment then gets nothing from it.
            made: called with the step's record as soon as the new list is made, before its
                control messages are interpreted (interpreting does not change the list: a
                supervisor sends it out then, and the processors match it meanwhile); the
                record's ``acted`` is filled in after.

        Raises:
            ConfigError: a posting list of the wrong length, or a candidate in a segment its robot may
                not write (the ownership table, :meth:`~mrcps.mrc.tags.TagLayout.writable`); nothing
                changes then.
        """
        if len(postings) != len(self.specs):
            raise ConfigError(f"expected {len(self.specs)} postings, got {len(postings)}")
        ext = self._backend.encode(external, self.width)  # checked as step() checks it
        # a processor's candidates are its robot's: group and the order's robot bits are set here
        policy = None if self.fairness else self.policy
        cands: Sequence[Candidate]
        if self.width <= 64:
            cands = _posted_columns(postings, policy)
            owned = self.layout.writable("robot", cands.group + 1, cands.message)
            if not owned.all():  # the ownership table, for every candidate at once
                i = int(np.argmin(owned))
                why = self.layout.refusal("robot", int(cands.group[i]) + 1, int(cands.message[i]))
                raise ConfigError(f"refused the postings of step {self.step_index + 1}: {why}")
            self.step_index += 1
        else:
            for j, p in enumerate(postings):
                for c in _posted_tuples(p.candidates) if p else ():
                    why = self.layout.refusal("robot", j + 1, c.message)
                    if why is not None:
                        raise ConfigError(f"refused the postings of step {self.step_index + 1}: {why}")
            self.step_index += 1
            low = (1 << 32) - 1
            cands = [
                c._replace(group=j, order=j << 32 | c.order & low)
                for j, p in enumerate(postings)
                if p
                for c in _posted_tuples(p.candidates)
            ]
            if policy is not None:
                cands = best_per_message(cands, policy)
        self._posted_fired = [list(p.fired) if p else [] for p in postings]
        self._made = made
        try:
            record = self._build(ext, None, cands)
        finally:
            self._posted_fired = self._made = None
        assert isinstance(record, MRCStepRecord)
        return record

    _posted_fired: list[list[str]] | None = None
    _made: Callable[[MRCStepRecord], None] | None = None

    def _choose(self, external: list[int], cands: list[Candidate]) -> Selection:
        capacity = self.capacity
        assert capacity is not None  # only called when the list overflows
        keep: list[int] = []
        if self._protect:
            keep = self._keep_protected(external, cands, capacity)
            if keep:
                taken = set(keep)
                external = [m for m in external if m not in taken]
                cands = [c for c in cands if c.message not in taken]
                capacity -= len(keep)
        if capacity == 0:
            chosen = Selection([], [*external, *dict.fromkeys(c.message for c in cands)], False)
        elif self.fairness:
            groups: list[list[Candidate]] = [[] for _ in self.specs]
            for c in cands:
                groups[c.group].append(c)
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
            chosen = select(external, cands, capacity, self.policy, self.rng, external_first=self.external_first)
        return Selection([*keep, *chosen.kept], chosen.dropped, chosen.drew_random)

    def _keep_protected(self, external: list[int], cands: list[Candidate], capacity: int) -> list[int]:
        """The protected messages kept first: the outside world's (the supervisor's), then the robots',
        dealt round-robin from robot ``step % r``, at most ``protect_share`` each, all within ``capacity``."""
        keep = [m for m, p in zip(external, self._protected(external), strict=True) if p][:capacity]
        share = self.protect_share if self.protect_share is not None else capacity
        queues: list[list[int]] = [[] for _ in self.specs]
        for c, p in zip(cands, self._protected([c.message for c in cands]), strict=True):
            if p and len(queues[c.group]) < share:
                queues[c.group].append(c.message)
        deal_round_robin(queues, capacity, self.step_index, keep, set(keep))
        return keep

    def _protected(self, messages: list[int]) -> list[bool]:
        """Whether each message is protected, for all at once."""
        if not messages:
            return []
        if self.width <= 64:
            values = np.array(messages, dtype=np.uint64)
            hit = np.zeros(len(values), dtype=np.bool_)
            for mask, value in self._protect:
                hit |= (values & np.uint64(mask)) == np.uint64(value)
            return [bool(h) for h in hit.tolist()]
        return [any(m & mask == value for mask, value in self._protect) for m in messages]

    # --- interpretation -----------------------------------------------------------------------

    _record_type = MRCStepRecord

    def _annotate(self, record: StepRecord, state: Any, sat: Any, cands: Sequence[Candidate] | None) -> None:
        assert isinstance(record, MRCStepRecord)
        posted = self._posted_fired
        if posted is not None:
            labels = [label for f in posted for label in f]
            record._labels = labels
            record._fired = lambda: range(len(labels))
            record._fired_by = lambda: posted
            # indices into the whole set of the labels the processors reported (a processor running a
            # program of its own reports labels the set does not have: they are left out)
            record.__dict__["_satisfied"] = lambda: self._posted_satisfied(posted)
        else:
            fired_idx = record._fired
            record._fired_by = lambda: self._fired_by_robot(fired_idx())
        record._names = self._names
        if self._made is not None:
            self._made(record)
        record.acted = self._interpret(state, sat, cands)

    def _posted_satisfied(self, posted: list[list[str]]) -> list[int]:
        """Indices into the whole set of the labels the processors reported, each its own robot's."""
        index, owner = self._label_index, self.owner
        out = []
        for j, labels in enumerate(posted):
            for label in labels:
                i = index.get(label)
                if i is not None and owner[i] == j:
                    out.append(i)
        return sorted(out)

    def _fired_by_robot(self, fired: Any) -> list[list[str]]:
        idx = [int(i) for i in fired]
        labels = self._labels
        names = [labels[i] for i in idx]
        cuts = np.searchsorted(np.array(idx, dtype=np.int64), self.offsets[1:-1]).tolist()
        bounds = [0, *cuts, len(names)]
        return [names[a:b] for a, b in itertools.pairwise(bounds)]

    def _controls(self, state: Any) -> list[tuple[int, tuple[int, ...]]]:
        """Control payloads on the list, by robot (0-based, ascending), read from the tag bits of all
        messages at once; sorted, each robot's payloads come together and in order."""
        k, n = self.layout.payload, len(self.specs)
        if isinstance(state, np.ndarray) and state.shape[1] == 1:
            v = state[:, 0]
            v = np.sort(v[((v >> np.uint64(k)) & np.uint64(3)) == np.uint64(2)])
            robot = (v >> np.uint64(k + 2)).astype(np.int64)
            keep = (robot > 0) & (robot <= n)  # a primary tag above r names no robot
            robot, code = robot[keep], (v[keep] & np.uint64((1 << k) - 1)).astype(np.int64)
            if not len(robot):
                return []
            starts = np.flatnonzero(np.diff(robot, prepend=-1))
            codes = code.tolist()
            bounds = [*starts.tolist(), len(codes)]
            return [
                (r - 1, tuple(codes[a:b])) for r, a, b in zip(robot[starts].tolist(), bounds, bounds[1:], strict=False)
            ]
        ints = rows_to_ints(state) if isinstance(state, np.ndarray) else state
        out: dict[int, list[int]] = {}
        low = (1 << k) - 1
        for m in ints:
            owner = m >> (k + 2)
            if (m >> k) & 3 == 2 and 0 < owner <= n:
                out.setdefault(owner - 1, []).append(m & low)
        return [(j, tuple(sorted(codes))) for j, codes in sorted(out.items())]

    def posts_of(self, satisfied: Sequence[int]) -> list[int]:
        """The distinct messages (ascending) that the productions ``satisfied`` post, before
        capacity selection: what the robots send to the next list."""
        if not len(satisfied):
            return []
        producers = self._producers
        actions = producers.actions
        which = np.unique(producers.action[np.asarray(satisfied, dtype=np.int64)]).tolist()
        return sorted(actions[a] for a in which)

    def commands_in(self, messages: Sequence[int]) -> dict[int, tuple[RobotCommand, ...]]:
        """The commands the control messages among ``messages`` give each robot (from 1), after
        conflict resolution; nothing is applied and no random number is drawn. With the
        ``priority`` resolver, precedence decides here (the posters' ranks are not known)."""
        out: dict[int, tuple[RobotCommand, ...]] = {}
        for j, codes in self._controls(list(messages)):
            plan = self._plan(j, codes, None)
            if not plan.cacheable:
                plan = self._plan(j, codes, {})
            if plan.kept:
                out[j + 1] = plan.kept
        return out

    def _interpret(self, state: Any, sat: Any, cands: Sequence[Candidate] | None) -> dict[int, RobotStep]:
        acted: dict[int, RobotStep] = {}
        priority_of: dict[int, int] | None = None
        plans, book_of, robots, names, env = self._plans, self._book_of, self.robots, self._names, self.surroundings
        for j, codes in self._controls(state):
            key = (book_of[j], codes)
            plan = plans.get(key)
            if plan is None:
                plan = self._plan(j, codes, None)
                if plan.cacheable:
                    if len(plans) > 4096:
                        plans.clear()
                    plans[key] = plan
            if not plan.cacheable:  # several commands under the priority resolver: the posters' priorities decide
                if priority_of is None:
                    priority_of = self._command_priorities(sat, cands)
                base = (j + 1) << (self.layout.payload + 2) | 0b10 << self.layout.payload
                plan = self._plan(j, codes, {c: priority_of.get(base | c, 0) for c in codes})
            apply = robots[j].apply
            outcomes = [apply(c, env) for c in plan.kept]
            if plan.unknown:
                outcomes[:0] = plan.unknown
            acted[j] = RobotStep(j + 1, names[j], [], list(plan.names), outcomes, list(plan.conflicts))
        return acted

    def _plan(self, j: int, codes: tuple[int, ...], code_priority: dict[int, int] | None) -> _Plan:
        """What robot ``j``'s control payloads ``codes`` ask for: commands, unknown codes, conflicts."""
        table, k = self._decode[j], self.layout.payload
        commands: list[RobotCommand] = []
        unknown: list[Outcome] = []
        priorities: dict[RobotCommand, int] = {}
        for code in codes:
            cmd = table.get(code)
            if cmd is None:
                bits = format(code, f"0{k}b")
                unknown.append(
                    Outcome(None, False, f"no command in the codebook for control payload {bits}", code=bits)
                )
                continue
            commands.append(cmd)
            if code_priority is not None:
                p = code_priority.get(code, 0)
                priorities[cmd] = max(priorities.get(cmd, p), p)
        if self.conflicts == "priority" and code_priority is None and len(set(commands)) > 1:
            return _Plan((), (), (), [], cacheable=False)
        kept, conflicts = resolve(commands, self.conflicts, priorities or None)
        return _Plan(tuple(kept), tuple(unknown), tuple(conflicts), [str(c) for c in kept])

    def _command_priorities(self, sat: Any, cands: Sequence[Candidate] | None) -> dict[int, int]:
        """Each posted message's priority: its best candidate's (as selection ranks them)."""
        if cands is None:  # the ranks without bid noise: interpreting draws no random numbers
            sat_idx = self._backend.sat_indices(sat) if sat is not None else []
            cands = candidates(
                self._producers, sat_idx, self.policy, strengths=self.strengths, bid_params=self.bid_params
            )
        return {c.message: c.priority for c in best_per_message(cands, self.policy)}


@dataclass(frozen=True)
class _Plan:
    """One robot's interpretation of a set of control payloads (cached: the same codes mean the same)."""

    kept: tuple[RobotCommand, ...]
    unknown: tuple[Outcome, ...]
    conflicts: tuple[Conflict, ...]
    names: list[str]
    cacheable: bool = True


def _posted_columns(postings: Sequence[RobotPosting | None], policy: str | None) -> CandidateColumns:
    """Every posting's candidates (one-word messages) as columns, each robot's group and order set."""
    parts, groups = [], []
    structured = [p.candidates for p in postings if p and isinstance(p.candidates, np.ndarray)]
    if structured and len(structured) == sum(1 for p in postings if p):  # batched posts only: one concatenation
        dtypes = {c.dtype for c in structured}
        whole = (  # one dtype (the usual case): joined as bytes, which skips numpy's field promotion
            np.frombuffer(b"".join(c.tobytes() for c in structured), dtype=structured[0].dtype)
            if len(dtypes) == 1
            else np.concatenate(structured)
        )
        parts.append((whole["m"][:, 0], whole["p"], whole["s"], whole["o"]))
        groups = [(j, len(p.candidates)) for j, p in enumerate(postings) if p]
    else:
        for j, p in enumerate(postings):
            if not p:
                continue
            c = p.candidates
            if isinstance(c, np.ndarray):  # a batched post's structured array (message words, p, s, o)
                parts.append((c["m"][:, 0], c["p"], c["s"], c["o"]))
            else:
                parts.append(
                    (
                        np.array([x.message for x in c], dtype=np.uint64),
                        np.array([x.priority for x in c], dtype=np.int64),
                        np.array([x.strength for x in c], dtype=np.float64),
                        np.array([x.order for x in c], dtype=np.uint64),
                    )
                )
            groups.append((j, len(c)))
    if not parts:  # every robot absent (or silent): no candidates, not a failure
        parts.append((np.zeros(0, np.uint64), np.zeros(0, np.int64), np.zeros(0, np.float64), np.zeros(0, np.uint64)))
    message, priority, strength, order = (np.concatenate(col) for col in zip(*parts, strict=True))
    group = np.repeat(np.array([j for j, _ in groups], dtype=np.int64), [n for _, n in groups])
    order = (group.astype(np.uint64) << np.uint64(32)) | (order.astype(np.uint64) & np.uint64((1 << 32) - 1))
    return CandidateColumns(
        message.astype(np.uint64, copy=False),
        priority.astype(np.int64, copy=False),
        strength.astype(np.float64, copy=False),
        order,
        group,
        policy=policy,
    )


def _posted_tuples(c: Sequence[Candidate] | np.ndarray) -> Sequence[Candidate]:
    """A posting's candidates as tuples (a batched post's structured array converted)."""
    if not isinstance(c, np.ndarray):
        return c
    messages = [sum(int(w) << (64 * i) for i, w in enumerate(row)) for row in c["m"].tolist()]
    return [Candidate(*t) for t in zip(messages, c["p"].tolist(), c["s"].tolist(), c["o"].tolist(), strict=True)]


def _default_codebook(payload: int) -> Codebook:
    return Codebook.default(payload) if payload >= 3 else Codebook({}, payload)


def _code_table(book: Codebook) -> dict[int, RobotCommand]:
    """A codebook as payload value → command."""
    return {int(code, 2): cmd for code, cmd in book.items()}
