"""The production system engine: ``{production_set, message_list_m}`` (paper §II).

One step, exactly as the paper says: every production is checked against the
current list; the list is erased; the new list is the set of distinct actions
of the satisfied productions plus what the outside world posts for that step,
cut to the capacity ``m`` by a selection policy (:mod:`mrcps.selection`).

A run repeats steps until a terminal condition (:meth:`ProductionSystem.run`):

* ``halt``: the list is empty and the outside world has nothing more to post. "Once an empty
  message list appears, the system stops processing": no production fires on an empty list
  (not even one whose conditions are all negated); while the outside world still has steps to
  come the run keeps stepping, one quiet step after another, and its later postings start it again;
* ``cycle`` / ``fixed_point``: a list repeats, checked only once the outside
  world has finished and only over steps whose selection drew no random
  numbers, so that the repetition really is forever;
* ``max_steps``.

**Extending the engine.** A system built on this one (the multi-robot system
:class:`~mrcps.mrc.system.MRCSystem`, a worker's :class:`~mrcps.runtime.worker.HostedSet`)
uses these public seams and nothing private:

* *grouping*: the constructor's ``group`` and ``local`` arrays (each production's group, for
  instance its robot 0-based, and its index within the group) and ``by_group`` (rank candidates
  within their group); :meth:`ProductionSystem.load` recompiles with new ones, keeping the list;
* *over-capacity selection*: the constructor's ``choose``, a :data:`Choose` function given the
  outside world's messages and the competing candidates when the list overflows (default:
  :func:`mrcps.selection.select` under the system's policy);
* *records*: :meth:`ProductionSystem.start` and :meth:`ProductionSystem.advance` make a step's
  new list and return it as a :class:`~mrcps.trace.ListMade` without building a record; a
  subclass's ``reset``/``step`` (the only methods it overrides, both public) build their own,
  complete record from it (:meth:`ProductionSystem.record_of` gives the core one).
  ``advance(external, candidates)`` makes the list from candidates matched elsewhere (robot
  processors) instead of matching here; :meth:`ProductionSystem.encode` checks a posting first
  (an :class:`Encoded` is passed back as is);
* *reading the list*: :attr:`ProductionSystem.messages`, :meth:`ProductionSystem.list_rows`,
  :attr:`ProductionSystem.labels`, :attr:`ProductionSystem.producers`.

Examples:
    >>> from mrcps.rulefile import parse_rules
    >>> ps = parse_rules("00011 / 10000\\n10000 / 10001\\n")
    >>> run = ProductionSystem(ps).run(["00011"])
    >>> [r.messages for r in run]
    [['00011'], ['10000'], ['10001'], []]
    >>> run.end.end
    'halt'

    A step's list before any record, and the core record made from it:

    >>> system = ProductionSystem(ps)
    >>> made = system.start(["00011"])
    >>> made.step, list(made.values()), system.list_rows().tolist()
    (0, [3], [[3]])
    >>> system.record_of(system.advance()).fired
    ['p1']
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, cast

import numpy as np
import numpy.typing as npt

from mrcps._backends import MATCHERS, ArrayBackend, as_ints, make_backend
from mrcps.array_matcher import MEMO_BYTES, ArrayMatcher
from mrcps.bidding import BidParams
from mrcps.errors import ConfigError
from mrcps.matching import CompiledSet, ReferenceMatcher
from mrcps.message_list import MessageList, Rows, ints_to_rows
from mrcps.production import ProductionSet
from mrcps.runloop import CYCLE_WINDOW, CycleDetector, Run, settled_heap
from mrcps.selection import Candidate, CandidateColumns, Producers, Selection, candidates, check_policy, select
from mrcps.trace import ListMade, StepRecord
from mrcps.world import OutsideWorld, Posting, Silence

__all__ = [
    "CYCLE_WINDOW",
    "MATCHERS",
    "Choose",
    "CycleDetector",
    "Encoded",
    "ListMade",
    "ProductionSystem",
    "Run",
    "settled_heap",
]

Groups = npt.NDArray[np.int64] | int
"""Each production's group (an array) or one group for all (an int)."""

Choose = Callable[[list[int], list[Candidate]], Selection]
"""Over-capacity selection: given the outside world's distinct messages (in posting order) and the
candidates competing with them (those whose message the world did not post), the new list's
messages and the dropped ones. Called only when the list overflows the capacity."""


class Encoded(NamedTuple):
    """A posting checked and encoded by :meth:`ProductionSystem.encode`, in the engine's form."""

    value: Any


class ProductionSystem:
    """A production set and its message list.

    Args:
        productions: the production set.
        capacity: the list capacity ``m``; defaults to the set's ``capacity`` header, else no limit.
        policy: ``priority``, ``strength``, ``random`` or ``bid``; defaults to the set's header, else
            ``priority``.
        seed: seeds the generator that the ``strength`` and ``random`` policies draw from.
        external_first: keep messages from the outside world before internal ones.
        matcher: ``auto`` (hash for small sets, vectorised for large), ``reference``, ``hash``,
            ``numpy`` or ``numba``.
        group: each production's group (an array, or one group for all), for candidates ranked
            within their group and for the group bits of their order.
        local: each production's index within its group (default: within the whole set).
        by_group: over capacity, rank candidates within their group (one per group and message).
        choose: over-capacity selection (default: :func:`mrcps.selection.select` under ``policy``).
        memo_bytes: bytes of prepared external postings the vectorised matcher keeps for reuse
            (:attr:`mrcps.array_matcher.ArrayMatcher.memo_bytes`; 0 prepares every posting afresh).

    Attributes:
        strengths: the current strength of every production (``bid`` and ``strength`` rank by it;
            learning changes it).
        bid_params: the bidding parameters of the ``bid`` policy.
        noise: draws the bid noise when set (learning); ``None`` bids without noise.

    Raises:
        ConfigError: an unknown policy or matcher, or a capacity below 1.
    """

    def __init__(
        self,
        productions: ProductionSet,
        *,
        capacity: int | None = None,
        policy: str | None = None,
        seed: int | None = None,
        external_first: bool = True,
        matcher: str = "auto",
        group: Groups = 0,
        local: npt.NDArray[np.int64] | None = None,
        by_group: bool = False,
        choose: Choose | None = None,
        memo_bytes: int = MEMO_BYTES,
    ) -> None:
        self.capacity = capacity if capacity is not None else productions.capacity
        if self.capacity is not None and self.capacity < 1:
            raise ConfigError(f"capacity must be >= 1, got {self.capacity}")
        self.policy = check_policy(policy or productions.policy or "priority")
        self.external_first = external_first
        self.rng = np.random.default_rng(seed)
        self.bid_params = BidParams()
        self.noise: np.random.Generator | None = None
        self.by_group = by_group
        self._choose = choose or self._select
        self._matcher_kind = matcher
        self._memo_bytes = memo_bytes
        self._state: Any = None
        self.load(productions, group=group, local=local)
        self.step_index = 0

    def load(
        self,
        productions: ProductionSet,
        *,
        group: Groups = 0,
        local: npt.NDArray[np.int64] | None = None,
    ) -> None:
        """Compile ``productions`` for matching and candidate building; the list is kept and the
        strengths are the new productions' own.

        Args:
            productions: the new production set.
            group: as the constructor's.
            local: likewise.
        """
        old = getattr(self, "_backend", None)
        self.productions = productions
        self.width = productions.width
        self._labels = [p.label for p in productions]
        self._compiled = CompiledSet.build(productions)
        self._producers = Producers.of(
            productions, cast("Sequence[int] | int", group), cast("Sequence[int] | None", local)
        )
        self.strengths = self._producers.strength.copy()
        self._backend = make_backend(self._matcher_kind, self._compiled, productions, memo_bytes=self._memo_bytes)
        self._matched: tuple[Any, Any, Any] | None = None
        self._state = self._backend.from_ints(() if old is None else old.to_ints(self._state))

    @property
    def labels(self) -> list[str]:
        """Every production's label, in the set's order."""
        return self._labels

    @property
    def producers(self) -> Producers:
        """The compiled producers (actions, priorities, strengths, groups) candidates are built from."""
        return self._producers

    @property
    def matcher_name(self) -> str:
        """Which matcher runs: ``reference``, ``hash``, ``numpy`` or ``numba``."""
        m = self._backend.matcher
        if isinstance(m, ArrayMatcher):
            return "numba" if m.compiled_loop else "numpy"
        return "reference" if isinstance(m, ReferenceMatcher) else "hash"

    @property
    def messages(self) -> MessageList:
        """The current message list."""
        return MessageList(self._backend.to_ints(self._state), self.width)

    def list_rows(self) -> Rows:
        """The current list as ``uint64`` rows, one per message (most significant word first), ascending."""
        state = self._state
        return state if isinstance(state, np.ndarray) else ints_to_rows(list(state), self.width)

    def encode(self, posting: Posting) -> Encoded:
        """``posting`` checked and encoded once, for :meth:`advance` (which takes it as is).

        Raises:
            WidthError, MessageError: for a malformed message.
        """
        return Encoded(self._backend.encode(posting, self.width))

    def reset(self, messages: Posting = ()) -> StepRecord:
        """Erase the list and place the initial messages on it (step 0).

        Initial messages count as external; beyond the capacity they are dropped like any other.

        Raises:
            WidthError, MessageError: for a malformed message.
        """
        return self.record_of(self.start(messages))

    def step(self, external: Posting = ()) -> StepRecord:
        """Run one step: match, erase, post the satisfied actions and ``external``.

        Raises:
            WidthError, MessageError: for a malformed external message (the list is left as it was).
        """
        return self.record_of(self.advance(external))

    def start(self, messages: Posting | Encoded = ()) -> ListMade:
        """:meth:`reset` without the record: the initial list (step 0).

        Raises:
            WidthError, MessageError: for a malformed message.
        """
        ext = messages.value if isinstance(messages, Encoded) else self._backend.encode(messages, self.width)
        self.step_index = 0
        return self._make(ext, None)

    def advance(self, external: Posting | Encoded = (), candidates: Sequence[Candidate] | None = None) -> ListMade:
        """:meth:`step` without the record; with ``candidates``, the new list is made from them (what
        productions matched elsewhere post: robot processors, group and order set) instead of
        matching here.

        Raises:
            WidthError, MessageError: for a malformed external message (the list is left as it was).
        """
        ext = external.value if isinstance(external, Encoded) else self._backend.encode(external, self.width)
        sat = self._match() if candidates is None else None
        self.step_index += 1
        return self._make(ext, sat, candidates)

    def record_of(self, made: ListMade) -> StepRecord:
        """The core record of a list this system made."""
        return StepRecord.of(made, self._labels)

    def satisfied_now(self) -> list[int]:
        """Indices (ascending) of the productions the current list satisfies: the ones the next
        step fires. Matching is done once per list; the next :meth:`step` reuses it."""
        return self._backend.sat_indices(self._match())

    def satisfied_by(self, messages: Posting, *, whole: int | None = None) -> list[int]:
        """Indices (ascending) of the productions a list of ``messages`` would satisfy (nothing
        on an empty one); the system's own list and matching state are not touched.

        Args:
            messages: the list.
            whole: when ``messages`` are the part of a list that these productions can match (a
                routed list), the whole list's size: nothing fires only when the whole is empty.
        """
        backend: Any = self._backend  # either backend: its own state form, in and out
        encoded = backend.encode(messages, self.width)
        if not (len(encoded) if whole is None else whole):
            return []
        state = backend.from_ints(encoded if isinstance(backend, ArrayBackend) else as_ints(encoded))
        return list(backend.sat_indices(backend.satisfied(state)))

    def _match(self) -> Any:
        """The current list's satisfied set, in the backend's form, matched at most once per list."""
        state, backend = self._state, self._backend
        cached = self._matched
        if cached is not None and cached[0] is state and cached[1] is backend:
            return cached[2]
        # "Once an empty message list appears, the system stops processing": nothing fires on it
        sat = backend.satisfied(state) if len(state) else backend.nothing()
        self._matched = (state, backend, sat)
        return sat

    def candidates(self, satisfied: Sequence[int], *, by_group: bool = False) -> list[Candidate]:
        """What the ``satisfied`` productions post, ranked by this system's policy and strengths
        (:func:`mrcps.selection.candidates`)."""
        return candidates(
            self._producers,
            satisfied,
            self.policy,
            strengths=self.strengths,
            bid_params=self.bid_params,
            noise=self.noise,
            by_group=by_group,
        )

    def _make(self, ext: Any, sat: Any, posted: Sequence[Candidate] | None = None) -> ListMade:
        """Make the new list from ``ext`` and the satisfied productions ``sat`` (``None`` at reset),
        or from candidates ``posted`` elsewhere (robot processors)."""
        backend = self._backend
        dropped: list[int] = []
        drew = False
        state: Any = None
        cands: Sequence[Candidate] | None = None
        if isinstance(posted, CandidateColumns) and self.width <= 64:
            cands = posted  # its tuples are made only if something asks (over capacity, priorities)
            state = backend.union_values(ext, posted.message, self.capacity)
        elif posted is not None:
            cands = list(posted)
            union = {*as_ints(ext), *(c.message for c in cands)}
            if self.capacity is None or len(union) <= self.capacity:
                state = backend.from_ints(union)
        elif sat is None:
            fits = self.capacity is None or len(set(as_ints(ext))) <= self.capacity
            state = backend.from_ints(ext) if fits else None
        else:
            state = backend.fast_union(sat, ext, self.capacity)
        if state is None:  # over capacity: the selection policy decides
            if cands is None:
                cands = self.candidates(backend.sat_indices(sat) if sat is not None else [], by_group=self.by_group)
            external = list(dict.fromkeys(as_ints(ext)))
            ext_set = set(external)
            chosen = self._choose(external, [c for c in cands if c.message not in ext_set])
            state, dropped, drew = backend.from_ints(chosen.kept), chosen.dropped, chosen.drew_random
        self._state = state
        return ListMade(self.step_index, self.width, state, backend, sat, ext, dropped, drew, cands)

    def _select(self, external: list[int], cands: list[Candidate]) -> Selection:
        """The default over-capacity selection: :func:`mrcps.selection.select` under the policy."""
        return select(external, cands, self.capacity, self.policy, self.rng, external_first=self.external_first)

    def state_key(self) -> bytes | tuple[int, ...]:
        """A hashable, exact key of the current list (for cycle detection)."""
        return self._backend.key(self._state)

    def run(
        self,
        init: Posting = (),
        world: OutsideWorld | None = None,
        *,
        max_steps: int = 1000,
        step: Callable[[Posting], StepRecord] | None = None,
        resume: bool = False,
        cycle_window: int | None = None,
    ) -> Run:
        """Start a run; iterate the returned :class:`Run` for its records.

        Args:
            init: messages of the initial list (joined by what ``world`` posts for step 0).
            world: the outside world; by default one that never posts.
            max_steps: the last step to run.
            step: what makes one step from the world's postings (default :meth:`step`; the
                supervisor passes one that gathers the robot processors' posts).
            resume: go on from the current list and step instead of starting afresh.
            cycle_window: lists the cycle detector remembers exactly (default
                :data:`CYCLE_WINDOW`; see :class:`CycleDetector`).
        """
        if max_steps < 0:
            raise ConfigError(f"max_steps must be >= 0, got {max_steps}")
        return Run(self, init, world or Silence(), max_steps, step=step, resume=resume, cycle_window=cycle_window)
