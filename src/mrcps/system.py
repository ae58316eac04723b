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

Examples:
    >>> from mrcps.rulefile import parse_rules
    >>> ps = parse_rules("00011 / 10000\\n10000 / 10001\\n")
    >>> run = ProductionSystem(ps).run(["00011"])
    >>> [r.messages for r in run]
    [['00011'], ['10000'], ['10001'], []]
    >>> run.end.end
    'halt'
"""

from __future__ import annotations

import gc
import hashlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

from mrcps.bidding import BidParams
from mrcps.errors import ConfigError
from mrcps.matching import ArrayMatcher, CompiledSet, HashMatcher, ReferenceMatcher
from mrcps.message_list import MessageList, Rows, encode_messages, ints_to_rows, rows_to_ints, words_for
from mrcps.production import ProductionSet
from mrcps.selection import Candidate, CandidateColumns, Producers, Selection, candidates, check_policy, select
from mrcps.trace import EndRecord, StepRecord
from mrcps.world import OutsideWorld, Posting, Silence

__all__ = ["CYCLE_WINDOW", "MATCHERS", "CycleDetector", "ProductionSystem", "Run"]

MATCHERS = ("auto", "reference", "hash", "numpy", "numba")

#: Above this many productions ``auto`` picks the vectorised matcher.
AUTO_ARRAY_THRESHOLD = 256


class _IntBackend:
    """Lists as sorted tuples of ints; matching by :class:`HashMatcher` or the reference."""

    def __init__(self, compiled: CompiledSet, matcher: HashMatcher | ReferenceMatcher) -> None:
        self.matcher = matcher
        self.actions = [compiled.actions[a] for a in compiled.prod_action]

    def encode(self, posting: Posting, width: int) -> list[int]:
        if isinstance(posting, np.ndarray) and posting.dtype == np.uint64 and posting.shape[1:] == (1,) and width < 64:
            values: list[int] = posting[:, 0].tolist()  # one word: the ints directly (a feed's encoded rows)
            if not values or max(values) >> width == 0:
                return values
        return encode_messages(posting, width)  # checks, and raises with the reason

    def from_ints(self, values: Iterable[int]) -> tuple[int, ...]:
        return tuple(sorted(set(values)))

    def to_ints(self, state: tuple[int, ...]) -> Sequence[int]:
        return state

    def satisfied(self, state: tuple[int, ...]) -> list[int]:
        return self.matcher.satisfied_ints(state)

    def nothing(self) -> list[int]:
        return []

    def sat_indices(self, sat: list[int]) -> list[int]:
        return sat

    def key(self, state: tuple[int, ...]) -> tuple[int, ...]:
        return state

    def union_values(self, ext: list[int], values: np.ndarray, capacity: int | None) -> tuple[int, ...] | None:
        new = {*ext, *values.tolist()}
        if capacity is not None and len(new) > capacity:
            return None
        return tuple(sorted(new))

    def fast_union(self, sat: list[int], ext: list[int], capacity: int | None) -> tuple[int, ...] | None:
        new = set(ext)
        actions = self.actions
        new.update([actions[i] for i in sat])
        if capacity is not None and len(new) > capacity:
            return None
        return tuple(sorted(new))


class _ArrayBackend:
    """Lists as sorted unique ``uint64`` rows; matching by :class:`ArrayMatcher`."""

    def __init__(self, compiled: CompiledSet, matcher: ArrayMatcher) -> None:
        self.matcher = matcher
        self.width = compiled.width
        self.words = words_for(compiled.width)
        self.prod_action = np.array(compiled.prod_action, dtype=np.int64)
        self.action_rows = ints_to_rows(list(compiled.actions), compiled.width)

    def encode(self, posting: Posting, width: int) -> Rows | list[int]:
        if isinstance(posting, np.ndarray):
            top = width - 64 * (self.words - 1)  # bits used in the first word
            if (
                posting.dtype != np.uint64
                or posting.ndim != 2
                or posting.shape[1] != self.words
                or (top < 64 and len(posting) and int(posting[:, 0].max()) >> top)
            ):
                encode_messages(posting, width)  # raises with the reason
            return posting
        if self.words == 1 and isinstance(posting, list) and posting and all(type(m) is int for m in posting):
            # a list of plain ints (the simulation's camera messages): checked and converted at once
            if min(posting) < 0 or max(posting) >> width:
                encode_messages(posting, width)  # raises with the reason
            return np.array(posting, dtype=np.uint64).reshape(-1, 1)
        return encode_messages(posting, width)

    def _rows(self, values: Rows | Sequence[int]) -> Rows:
        return values if isinstance(values, np.ndarray) else ints_to_rows(list(values), self.width)

    def from_ints(self, values: Rows | Iterable[int]) -> Rows:
        return _unique_rows(self._rows(values if isinstance(values, np.ndarray) else list(values)))

    def to_ints(self, state: Rows) -> Sequence[int]:
        return rows_to_ints(state)

    def satisfied(self, state: Rows) -> np.ndarray:
        return self.matcher.satisfied_mask(state)

    def nothing(self) -> np.ndarray:
        return np.zeros(len(self.prod_action), dtype=np.bool_)

    def sat_indices(self, sat: np.ndarray) -> list[int]:
        return [int(i) for i in np.flatnonzero(sat)]

    def fast_union(self, sat: np.ndarray, ext: Rows | list[int], capacity: int | None) -> Rows | None:
        ext_rows = self._rows(ext)
        if self.matcher.compiled_loop:  # the matcher builds the list, and next step matches it from memory
            new: Rows = self.matcher.union(ext_rows, sat)
        else:
            hit = np.zeros(len(self.action_rows), dtype=np.bool_)
            hit[self.prod_action[sat]] = True
            new = _unique_rows(np.concatenate([ext_rows, self.action_rows[hit]]))
        if capacity is not None and len(new) > capacity:
            return None
        return new

    def union_values(self, ext: Rows | list[int], values: np.ndarray, capacity: int | None) -> Rows | None:
        """``ext`` and one-word message ``values`` as a list, or ``None`` over ``capacity``."""
        new = np.unique(np.concatenate([self._rows(ext)[:, 0], values.astype(np.uint64, copy=False)])).reshape(-1, 1)
        if capacity is not None and len(new) > capacity:
            return None
        return new

    def key(self, state: Rows) -> bytes:
        return _unique_rows(state).tobytes()


def _unique_rows(rows: Rows) -> Rows:
    if rows.shape[1] == 1:
        return np.unique(rows[:, 0]).reshape(-1, 1)
    if not len(rows):
        return rows
    order = np.lexsort(rows.T[::-1])
    rows = rows[order]
    keep = np.ones(len(rows), dtype=np.bool_)
    keep[1:] = (rows[1:] != rows[:-1]).any(axis=1)
    return rows[keep]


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
    ) -> None:
        self.capacity = capacity if capacity is not None else productions.capacity
        if self.capacity is not None and self.capacity < 1:
            raise ConfigError(f"capacity must be >= 1, got {self.capacity}")
        self.policy = check_policy(policy or productions.policy or "priority")
        self.external_first = external_first
        self.rng = np.random.default_rng(seed)
        self.bid_params = BidParams()
        self.noise: np.random.Generator | None = None
        self._matcher_kind = matcher
        self._by_group = False
        self._load(productions)
        self.step_index = 0
        self._state: Any = self._backend.from_ints(())

    def _load(self, productions: ProductionSet, group: Any = 0, local: Any = None) -> None:
        """Compile ``productions`` for matching and candidate building (the list is kept)."""
        old = getattr(self, "_backend", None)
        self.productions = productions
        self.width = productions.width
        self._labels = [p.label for p in productions]
        self._compiled = CompiledSet.build(productions)
        self._producers = Producers.of(productions, group, local)
        self.strengths = self._producers.strength.copy()
        self._backend = self._make_backend(self._matcher_kind)
        self._matched: tuple[Any, Any, Any] | None = None
        if old is not None:
            self._state = self._backend.from_ints(old.to_ints(self._state))

    def _make_backend(self, matcher: str) -> _IntBackend | _ArrayBackend:
        if matcher not in MATCHERS:
            raise ConfigError(f"unknown matcher {matcher!r}: expected one of {', '.join(MATCHERS)}")
        if matcher == "auto":
            matcher = "hash" if len(self.productions) <= AUTO_ARRAY_THRESHOLD else "numba"
            if matcher == "numba":
                return _ArrayBackend(self._compiled, ArrayMatcher(self._compiled))
        if matcher == "reference":
            return _IntBackend(self._compiled, ReferenceMatcher(self.productions))
        if matcher == "hash":
            return _IntBackend(self._compiled, HashMatcher(self._compiled))
        return _ArrayBackend(self._compiled, ArrayMatcher(self._compiled, use_numba=matcher == "numba"))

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

    def reset(self, messages: Posting = ()) -> StepRecord:
        """Erase the list and place the initial messages on it (step 0).

        Initial messages count as external; beyond the capacity they are dropped like any other.

        Raises:
            WidthError, MessageError: for a malformed message.
        """
        self.step_index = 0
        return self._build(self._backend.encode(messages, self.width), None)

    def step(self, external: Posting = ()) -> StepRecord:
        """Run one step: match, erase, post the satisfied actions and ``external``.

        Raises:
            WidthError, MessageError: for a malformed external message (the list is left as it was).
        """
        ext = self._backend.encode(external, self.width)
        sat = self._match()
        self.step_index += 1
        return self._build(ext, sat)

    def satisfied_now(self) -> list[int]:
        """Indices (ascending) of the productions the current list satisfies: the ones the next
        step fires. Matching is done once per list; the next :meth:`step` reuses it."""
        return self._backend.sat_indices(self._match())

    def satisfied_by(self, messages: Posting) -> list[int]:
        """Indices (ascending) of the productions a list of ``messages`` would satisfy (nothing
        on an empty one); the system's own list and matching state are not touched."""
        ints = sorted(set(_as_ints(self._backend.encode(messages, self.width))))
        if not ints:
            return []
        backend: Any = self._backend  # either backend: its own state form, in and out
        return list(backend.sat_indices(backend.satisfied(backend.from_ints(ints))))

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

    def _build(self, ext: Any, sat: Any, posted: Sequence[Candidate] | None = None) -> StepRecord:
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
            union = {*_as_ints(ext), *(c.message for c in cands)}
            if self.capacity is None or len(union) <= self.capacity:
                state = backend.from_ints(union)
        elif sat is None:
            fits = self.capacity is None or len(set(_as_ints(ext))) <= self.capacity
            state = backend.from_ints(ext) if fits else None
        else:
            state = backend.fast_union(sat, ext, self.capacity)
        if state is None:  # over capacity: the selection policy decides
            if cands is None:
                cands = self.candidates(backend.sat_indices(sat) if sat is not None else [], by_group=self._by_group)
            external = list(dict.fromkeys(_as_ints(ext)))
            ext_set = set(external)
            chosen = self._choose(external, [c for c in cands if c.message not in ext_set])
            state, dropped, drew = backend.from_ints(chosen.kept), chosen.dropped, chosen.drew_random
        self._state = state
        return self._record(state, sat, dropped, ext, drew, cands)

    def _choose(self, external: list[int], cands: list[Candidate]) -> Selection:
        """Choose the new list when ``external`` and ``cands`` overflow the capacity."""
        return select(external, cands, self.capacity, self.policy, self.rng, external_first=self.external_first)

    def _record(
        self, state: Any, sat: Any, dropped: list[int], ext: Any, drew: bool, cands: Sequence[Candidate] | None
    ) -> StepRecord:
        backend = self._backend
        record = self._record_type(
            self.step_index,
            self.width,
            len(state),
            lambda: backend.to_ints(state),
            (lambda: backend.sat_indices(sat)) if sat is not None else (lambda: ()),
            self._labels,
            dropped,
            lambda: _as_ints(ext),
            drew,
        )
        self._annotate(record, state, sat, cands)
        return record

    _record_type: type[StepRecord] = StepRecord

    def _annotate(self, record: StepRecord, state: Any, sat: Any, cands: Sequence[Candidate] | None) -> None:
        """Add to a step's record (the multi-robot system interprets its commands here)."""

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


#: lists the cycle detector remembers exactly (by digest) before it falls back to Brent's algorithm
CYCLE_WINDOW = 16_384


def _digest(key: bytes | tuple[int, ...]) -> bytes | tuple[int, ...]:
    """What the detector stores for a list key: a short key itself, else its 128-bit BLAKE2b digest."""
    if isinstance(key, tuple):
        return key if len(key) <= 2 else hashlib.blake2b(repr(key).encode(), digest_size=16).digest()
    return key if len(key) <= 32 else hashlib.blake2b(key, digest_size=16).digest()


class CycleDetector:
    """Detects a repeated list in bounded memory: a window of list digests, then Brent's algorithm.

    The first ``window`` lists after the outside world goes quiet are remembered by a 128-bit
    digest (a short list by its key), so a list that repeats one of them is found at its first
    repetition, with its exact first step and period, as an unbounded dictionary of lists would.
    Past the window, nothing more is stored: Brent's algorithm compares each list with one anchor,
    moved forward at doubling distances, so a cycle entered later is still found, with its exact
    (smallest) period: a cycle of period ``p`` entered ``e`` steps after the window filled is found
    by ``3 * max(e + 1, p)`` steps after the window filled; its reported ``cycle_start`` is then the
    anchor, a step on the cycle (the cycle began at or before it).
    Memory is ``O(window)`` whatever the run's length.

    Args:
        window: lists remembered exactly (default :data:`CYCLE_WINDOW`).

    Examples:
        >>> d = CycleDetector(window=2)
        >>> [d.observe(bytes([k]), t) for t, k in enumerate([1, 2, 3, 4, 5, 4])]
        [None, None, None, None, None, (3, 2)]
        >>> len(d)
        3
    """

    def __init__(self, window: int | None = None) -> None:
        self.window = CYCLE_WINDOW if window is None else window
        if self.window < 0:
            raise ConfigError(f"the cycle window must be >= 0, got {self.window}")
        self._seen: dict[bytes | tuple[int, ...], int] = {}
        self._anchor: bytes | tuple[int, ...] | None = None
        self._anchor_at = 0
        self._power = 1

    def __len__(self) -> int:
        """Lists held: the window's and Brent's anchor."""
        return len(self._seen) + (self._anchor is not None)

    def clear(self) -> None:
        """Forget every list (the outside world posted again)."""
        self._seen.clear()
        self._anchor, self._anchor_at, self._power = None, 0, 1

    def restart(self, key: bytes | tuple[int, ...], t: int) -> None:
        """Forget every list, then remember ``key`` at step ``t`` (a step that drew random numbers)."""
        self.clear()
        self._seen[_digest(key)] = t

    def observe(self, key: bytes | tuple[int, ...], t: int) -> tuple[int, int] | None:
        """See the list ``key`` of step ``t``; return ``(cycle start, period)`` when it repeats."""
        d = _digest(key)
        start = self._seen.get(d)
        if start is not None:
            return start, t - start
        if len(self._seen) < self.window:
            self._seen[d] = t
            return None
        if d == self._anchor:
            return self._anchor_at, t - self._anchor_at
        if self._anchor is None or t - self._anchor_at >= self._power:
            if self._anchor is not None:
                self._power *= 2
            self._anchor, self._anchor_at = d, t
        return None


_frozen_by_runs = False  # whether the heap's permanent generation is a run's doing


@contextmanager
def settled_heap() -> Iterator[None]:
    """Keep the cyclic garbage collector off the objects alive when a run starts (the compiled sets,
    the world, the robots: with a thousand robots, a full collection walking them cost a quarter of
    a step), and give them back to it when the run ends (:func:`gc.freeze`, :func:`gc.unfreeze`).

    Objects made during the run are collected as usual. Each run's start first gives back what an
    earlier run froze (one abandoned before its end, say), so nothing stays frozen past the next
    run; a run that ends gives everything back (a run inside a run ends the outer one's freeze,
    which costs speed, not correctness). A heap someone else froze is left as it is."""
    global _frozen_by_runs
    if _frozen_by_runs or gc.get_freeze_count() == 0:
        gc.unfreeze()
        gc.freeze()
        _frozen_by_runs = True
    try:
        yield
    finally:
        if _frozen_by_runs:
            gc.unfreeze()
            _frozen_by_runs = False


def _as_ints(ext: Any) -> list[int]:
    return rows_to_ints(ext) if isinstance(ext, np.ndarray) else list(ext)


class Run:
    """An iterator over a run's step records; ``end`` is set when it finishes.

    This is the one run loop: the core, the multi-robot system, the simulation, the supervisor
    and learning (an observer of the simulation's steps) all run through it.
    """

    def __init__(
        self,
        system: ProductionSystem,
        init: Posting,
        world: OutsideWorld,
        max_steps: int,
        *,
        step: Callable[[Posting], StepRecord] | None = None,
        resume: bool = False,
        cycle_window: int | None = None,
    ) -> None:
        self.system = system
        self.world = world
        self.max_steps = max_steps
        self.end: EndRecord | None = None
        self._init = init
        self._step = step or system.step
        self._resume = resume
        #: the cycle detector of this run (bounded memory, see :class:`CycleDetector`)
        self.detector = CycleDetector(cycle_window)
        self._iter = self._steps()

    def __iter__(self) -> Iterator[StepRecord]:
        return self._iter

    def __next__(self) -> StepRecord:
        return next(self._iter)

    def finish(self) -> EndRecord:
        """Run to the end, discarding records, and return how it ended."""
        for _ in self._iter:
            pass
        assert self.end is not None  # set by _steps before it returns
        return self.end

    def _first(self) -> tuple[StepRecord | None, int]:
        """The record of the first list (``None`` when resuming) and its step."""
        system, world = self.system, self.world
        if self._resume:
            return None, system.step_index
        first = world.post(0)
        init = self._init
        if len(first):
            init = _join(init, first, system.width)
        return system.reset(init), 0

    def _steps(self) -> Iterator[StepRecord]:
        with settled_heap():  # what is alive when the run starts is not traversed again by the collector
            yield from self._loop()

    def _loop(self) -> Iterator[StepRecord]:
        system, world = self.system, self.world
        record, t = self._first()
        seen = self.detector
        while True:
            if record is not None:
                world.read(record)
                yield record
                more = world.has_more(t)
                if record.empty and not more:
                    self.end = EndRecord("halt", t)
                    return
                if more:
                    seen.clear()
                elif record.drew_random:
                    seen.restart(system.state_key(), t)
                else:
                    found = seen.observe(system.state_key(), t)
                    if found is not None:
                        start, period = found
                        self.end = EndRecord("fixed_point" if period == 1 else "cycle", t, period, start)
                        return
            if t >= self.max_steps:
                self.end = EndRecord("max_steps", t)
                return
            t += 1
            record = self._step(world.post(t))


def _join(a: Posting, b: Posting, width: int) -> list[int]:
    return [*encode_messages(a, width), *encode_messages(b, width)]
