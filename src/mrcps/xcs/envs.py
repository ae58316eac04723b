"""Environments for XCS: the boolean multiplexers, Woods2, and the simulated MRC world.

An environment has ``observation_space.n`` (the number of input bits), ``action_space.n``
(the number of actions), ``reset(seed=None) -> (observation, info)`` and
``step(action) -> (observation, reward, terminated, truncated, info)``: the Gymnasium API.
Any Gymnasium environment with a ``MultiBinary(n)`` observation space and a ``Discrete(k)``
action space works with :func:`mrcps.xcs.runner.run_xcs`; the shipped multiplexers and Woods2
do not need Gymnasium (``clyde`` does). An environment may say whether it is multi-step with a
``multi_step`` attribute; otherwise the runner decides from its first explore problem.

The multiplexer of ``k`` address bits has ``n = k + 2**k`` inputs (6, 11, 20, 37); the correct
action is the data bit the address selects; reward 1,000 when correct, 0 otherwise.

Woods2 (Wilson 1995, "Classifier fitness based on accuracy", figure 6) is a 30 × 15 grid that
wraps around at its edges, of blank cells, rocks of two kinds (``O``, ``Q``) and food of two kinds
(``F``, ``G``); the animat senses its 8 neighbours (north first, then clockwise), each in 3 bits
(blank 000, O 010, Q 011, F 110, G 111: 24 input bits), and moves to one of them (8 actions);
a move into a rock leaves it where it is; reaching food gives 1,000 and ends the problem, which
starts on a random blank cell. A problem is cut off after 100 steps (Lanzi's
"teletransportation"; the optimum is far below).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from mrcps.errors import ConfigError

__all__ = ["WOODS2", "Binary", "Discrete", "MultiplexerEnv", "Woods2Env", "make_env"]  # and MRCWorldGymEnv, lazily

MUX = {6: 2, 11: 3, 20: 4, 37: 5}


class Binary:
    """A space of ``n`` bits (as Gymnasium's ``MultiBinary``, for the shipped environments)."""

    def __init__(self, n: int) -> None:
        self.n = n

    def contains(self, x: Any) -> bool:
        """Whether ``x`` is an array of ``n`` bits."""
        a = np.asarray(x)
        return a.shape == (self.n,) and bool(np.isin(a, (0, 1)).all())


class Discrete:
    """A space of ``n`` actions 0..n-1 (as Gymnasium's ``Discrete``)."""

    def __init__(self, n: int) -> None:
        self.n = n

    def contains(self, x: Any) -> bool:
        """Whether ``x`` is one of the actions."""
        return isinstance(x, (int, np.integer)) and 0 <= int(x) < self.n


class MultiplexerEnv:
    """The boolean multiplexer as a single-step environment."""

    multi_step = False

    def __init__(self, bits: int = 6, reward: float = 1000.0) -> None:
        if bits not in MUX:
            raise ConfigError(f"a multiplexer has 6, 11, 20 or 37 bits, not {bits}")
        self.bits, self.address_bits, self.reward = bits, MUX[bits], reward
        self.observation_space = Binary(bits)
        self.action_space = Discrete(2)
        self._state = np.zeros(bits, dtype=np.int8)
        self._weights = 1 << np.arange(self.address_bits - 1, -1, -1, dtype=np.int64)
        self.np_random = np.random.default_rng()

    def correct(self, state: np.ndarray) -> int:
        """The data bit selected by the address bits (the first bit is the most significant)."""
        address = int(state[: self.address_bits].astype(np.int64) @ self._weights)
        return int(state[self.address_bits + address])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new random input (a seed restarts the generator, as Gymnasium does)."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self._state = self.np_random.integers(0, 2, size=self.bits).astype(np.int8)
        return self._state.copy(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Score the answer; the episode ends."""
        ok = int(action) == self.correct(self._state)
        return self._state.copy(), self.reward if ok else 0.0, True, False, {"correct": ok}


# Wilson (1995), figure 6: "." blank, O and Q rocks, F and G food; the grid wraps around.
WOODS2 = (
    "..............................",
    ".QQF..QQF..OQF..QQG..OQG..OQF.",
    ".OOO..QOO..OQO..OOQ..QQO..QQQ.",
    ".OOQ..OQQ..OQQ..QQO..OOO..QQO.",
    "..............................",
    "..............................",
    ".QOF..QOG..QOF..OOF..OOG..QOG.",
    ".QQO..QOO..OOO..OQO..QQO..QOO.",
    ".QQQ..OOO..OQO..QOQ..QOQ..OQO.",
    "..............................",
    "..............................",
    ".QOG..QOF..OOG..OQF..OOG..OOF.",
    ".OOQ..OQQ..QQO..OQQ..QQO..OQO.",
    ".QQO..OOO..OQO..OOQ..OQQ..QQQ.",
    "..............................",
)
_CODE = {".": (0, 0, 0), "O": (0, 1, 0), "Q": (0, 1, 1), "F": (1, 1, 0), "G": (1, 1, 1)}
# north, north-east, east, south-east, south, south-west, west, north-west (row, column)
_MOVES = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))


class Woods2Env:
    """Wilson's Woods2 as a multi-step environment (see the module docstring)."""

    multi_step = True

    def __init__(self, grid: tuple[str, ...] = WOODS2, reward: float = 1000.0, max_steps: int = 100) -> None:
        self.grid = grid
        self.rows, self.cols = len(grid), len(grid[0])
        self.reward, self.max_steps = reward, max_steps
        self.observation_space = Binary(24)
        self.action_space = Discrete(8)
        self.blank = [(r, c) for r in range(self.rows) for c in range(self.cols) if grid[r][c] == "."]
        self._senses = {
            (r, c): np.array(
                [b for dr, dc in _MOVES for b in _CODE[grid[(r + dr) % self.rows][(c + dc) % self.cols]]],
                dtype=np.int8,
            )
            for r, c in self.blank
        }
        self.np_random = np.random.default_rng()
        self.pos = self.blank[0]
        self.steps = 0

    def _cell(self, r: int, c: int) -> str:
        return self.grid[r % self.rows][c % self.cols]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start on a random blank cell."""
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.pos = self.blank[int(self.np_random.integers(len(self.blank)))]
        self.steps = 0
        return self._senses[self.pos].copy(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move (or bump into a rock and stay); food ends the problem with the reward."""
        dr, dc = _MOVES[int(action)]
        r, c = (self.pos[0] + dr) % self.rows, (self.pos[1] + dc) % self.cols
        self.steps += 1
        cell = self.grid[r][c]
        if cell in "FG":
            return np.zeros(24, dtype=np.int8), self.reward, True, False, {}
        if cell == ".":
            self.pos = (r, c)
        return self._senses[self.pos].copy(), 0.0, False, self.steps >= self.max_steps, {}

    def shortest_paths(self) -> dict[tuple[int, int], int]:
        """Steps to the nearest food from every blank cell (breadth-first search over moves)."""
        dist: dict[tuple[int, int], int] = {}
        queue: deque[tuple[int, int]] = deque()
        for r, c in self.blank:  # one step away: a food cell among the neighbours
            if any(self._cell(r + dr, c + dc) in "FG" for dr, dc in _MOVES):
                dist[(r, c)] = 1
                queue.append((r, c))
        while queue:
            r, c = queue.popleft()
            for dr, dc in _MOVES:
                q = ((r - dr) % self.rows, (c - dc) % self.cols)  # a blank cell that moves onto (r, c)
                if q not in dist and self.grid[q[0]][q[1]] == ".":
                    dist[q] = dist[(r, c)] + 1
                    queue.append(q)
        return dist

    def optimum(self) -> float:
        """The mean shortest path to food over the starting cells (what a perfect animat takes)."""
        d = self.shortest_paths()
        return float(np.mean([d[p] for p in self.blank]))


def __getattr__(name: str) -> Any:
    if name == "MRCWorldGymEnv":  # needs Gymnasium and PettingZoo: loaded only when asked for
        from mrcps.xcs.gym_envs import MRCWorldGymEnv

        return MRCWorldGymEnv
    raise AttributeError(name)


_NAMES = "mux6, mux11, mux20, mux37, woods2, clyde or module:factory"


def _check_spaces(name: str, env: Any) -> None:
    obs, act = getattr(env, "observation_space", None), getattr(env, "action_space", None)
    if not callable(getattr(env, "reset", None)) or not callable(getattr(env, "step", None)):
        raise ConfigError(f"{name} is not an environment (no reset/step): {type(env).__name__}")
    if isinstance(obs, Binary) and isinstance(act, Discrete):
        return
    try:
        from gymnasium import spaces
    except ImportError:
        raise ConfigError(
            f"{name}: XCS needs MultiBinary observations and Discrete actions (pip install 'mrcps[xcs]' for Gymnasium)"
        ) from None
    if not isinstance(obs, spaces.MultiBinary) or not isinstance(act, spaces.Discrete):
        raise ConfigError(f"{name}: XCS needs a MultiBinary observation space and a Discrete action space")


def make_env(name: str) -> Any:
    """A shipped environment (``mux6``, ``mux11``, ``mux20``, ``mux37``, ``woods2``, ``clyde``) or
    ``module:factory`` (a callable returning a Gymnasium environment).

    Raises:
        ConfigError: an unknown name, a factory that cannot be imported or called, something that
            is not an environment, unsupported spaces, or a missing optional dependency.
    """
    env: Any
    if name.startswith("mux") and name[3:].isdigit():
        env = MultiplexerEnv(int(name[3:]))
    elif name == "woods2":
        env = Woods2Env()
    elif name == "clyde":
        try:
            from mrcps.xcs.gym_envs import MRCWorldGymEnv, OneCommandPerStep

            env = OneCommandPerStep(MRCWorldGymEnv("clyde"))  # imports mrcps.sim.env (PettingZoo)
        except ImportError as exc:
            raise ConfigError(f"clyde needs Gymnasium and PettingZoo ({exc}): pip install 'mrcps[xcs]'") from None
    elif ":" in name:
        import importlib

        module, _, factory = name.partition(":")
        try:
            target = getattr(importlib.import_module(module), factory)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"cannot load environment {name!r}: {exc}") from None
        if not callable(target):
            raise ConfigError(f"{name} is not an environment factory: {type(target).__name__} is not callable")
        try:
            env = target()
        except Exception as exc:  # a factory that needs arguments, or fails
            raise ConfigError(f"{name}: calling the factory failed: {type(exc).__name__}: {exc}") from None
    else:
        raise ConfigError(f"unknown environment {name!r}: expected {_NAMES}")
    _check_spaces(name, env)
    return env
