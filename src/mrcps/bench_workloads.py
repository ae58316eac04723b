"""The benchmark workloads (``mrcps bench``): production sets and the postings that drive them,
built deterministically from a seed; re-exported by :mod:`mrcps.bench`.

``paper``
    the Clyde program of section IV driven by a repeating feed of one seeded camera
    message per step.
``fleet``
    255 robots × 64 productions over 26-bit messages (8-bit robot tag, 2-bit segment,
    16-bit payload) with 16 distinct condition shapes (care masks); 4,096 external
    messages per step, half of them instances of some condition.
``scale``
    the Clyde program on 16, 64, 256 and 1,024 robots at constant density through the
    simulation (:mod:`mrcps.sim.scale`): robot-steps/s, set-up time, peak memory, and the
    world's and the production system's shares of a robot-step.

Each can be written to the files a user runs (:func:`write_workload`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mrcps.message_list import Rows
from mrcps.mrc.tags import KIND_CODES, KINDS, SECONDARY, TagLayout
from mrcps.production import Production, ProductionSet
from mrcps.resources import example_path
from mrcps.rulefile import format_rules, load_rules
from mrcps.trace import StepRecord

__all__ = [
    "FleetWorkload",
    "RowsFeed",
    "fleet_shaped_patterns",
    "fleet_workload",
    "paper_workload",
    "write_workload",
]


class RowsFeed:
    """A world that cycles through pre-built postings (ints or encoded rows) forever."""

    def __init__(self, postings: list[Any]) -> None:
        self.postings = postings

    def post(self, step: int) -> Any:
        """The posting for ``step``, cyclically."""
        return self.postings[step % len(self.postings)]

    def read(self, record: StepRecord) -> None:
        """Ignore the list."""

    def has_more(self, step: int) -> bool:
        """Always: the run ends at max steps."""
        return True


def paper_workload(seed: int = 0, steps: int = 1024) -> tuple[ProductionSet, RowsFeed]:
    """The Clyde program and a repeating feed of one random camera message (``00***``) per step."""
    ps = load_rules(example_path("clyde.prs"))
    rng = np.random.default_rng(seed)
    return ps, RowsFeed([[int(v)] for v in rng.integers(0, 8, size=steps)])


@dataclass
class FleetWorkload:
    """The fleet production set and its external postings."""

    productions: ProductionSet
    postings: list[Rows]

    @property
    def feed(self) -> RowsFeed:
        """A world replaying the postings."""
        return RowsFeed(self.postings)


def fleet_workload(
    seed: int = 0, robots: int = 255, per_robot: int = 64, external: int = 4096, distinct_steps: int = 32
) -> FleetWorkload:
    """Build the fleet workload (deterministic for a seed)."""
    rng = np.random.default_rng(seed)
    layout = TagLayout(robots, 16)
    payload, width = layout.payload, layout.width
    shapes = []
    for _ in range(16):
        care = rng.choice(payload, size=int(rng.integers(8, 13)), replace=False)
        shapes.append(sorted(int(c) for c in care))

    def pattern(robot: int, segment: int, shape: list[int]) -> str:
        bits = ["*"] * payload
        for c in shape:
            bits[c] = "01"[int(rng.integers(2))]
        return layout.tag(robot, KINDS[1 + segment]) + "".join(bits)

    prods: list[Production] = []
    first_conditions: list[str] = []
    for r in range(1, robots + 1):
        for k in range(per_robot):
            conds = [pattern(r, 0, shapes[k % 16])]
            first_conditions.append(conds[0])
            kind = k % 4
            if kind == 1:
                conds.append(pattern(r, 1, shapes[(k + 5) % 16]))
            elif kind == 2:
                conds.append("~" + pattern(r, 2, shapes[(k + 9) % 16]))
            segment = 1 + int(rng.integers(2))
            action = layout.encode(r, KINDS[1 + segment], format(int(rng.integers(1 << payload)), f"0{payload}b"))
            prods.append(Production.of(conds, action, label=f"r{r}_{k}"))
    ps = ProductionSet.of(prods, width)
    postings = []
    for _ in range(distinct_steps):
        msgs = np.empty(external, dtype=np.uint64)
        half = external // 2
        picks = rng.integers(len(first_conditions), size=half)
        for i, j in enumerate(picks):
            c = first_conditions[j]
            msgs[i] = int("".join(ch if ch != "*" else "01"[int(rng.integers(2))] for ch in c), 2)
        senders = rng.integers(1, robots + 1, size=external - half)
        contents = rng.integers(0, 1 << payload, size=external - half)
        msgs[half:] = layout.encode_many(senders, KIND_CODES["external"], contents).astype(np.uint64)
        postings.append(msgs.reshape(-1, 1))
    return FleetWorkload(ps, postings)


def fleet_shaped_patterns(count: int, n: int = 64, seed: int = 0) -> list[str]:
    """Tag-prefixed patterns with 16 care shapes, like the fleet workload's conditions, at width ``n``."""
    layout = TagLayout(255, n - 10)  # an 8-bit primary tag, like the fleet's 255 robots
    rng = np.random.default_rng(seed)
    free = np.arange(layout.tag_bits, n)  # the payload's bits
    shapes = [rng.choice(free, size=int(rng.integers(6, 14)), replace=False) for _ in range(16)]
    out = []
    for i in range(count):
        robot = int(rng.integers(layout.robots + 1))  # 0 is the global segment's primary tag
        tag = layout.primary(robot) + SECONDARY[("external", "internal")[int(rng.integers(2))]]
        chars = [*tag, *"*" * layout.payload]
        for c in shapes[i % 16]:
            chars[int(c)] = "01"[int(rng.integers(2))]
        out.append("".join(chars))
    return out


def write_workload(ps: ProductionSet, feed: RowsFeed, directory: str | Path) -> tuple[Path, Path]:
    """Write a workload as the files a user would run: ``workload.prs`` and ``workload.jsonl``.

    The feed holds one line per posting of ``feed``, so ``--repeat-feed`` replays them as the
    benchmark does.
    """
    directory = Path(directory)
    prs, jsonl = directory / "workload.prs", directory / "workload.jsonl"
    prs.write_text(format_rules(ps), encoding="utf-8")
    with jsonl.open("w", encoding="utf-8") as f:
        for t, posted in enumerate(feed.postings):
            values = np.asarray(posted, dtype=np.uint64).reshape(-1)
            f.write(json.dumps({"step": t, "messages": [format(int(v), f"0{ps.width}b") for v in values]}) + "\n")
    return prs, jsonl
