"""A small multi-step Gymnasium environment for the tests: walk right along a corridor."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Corridor(gym.Env[np.ndarray, Any]):
    """Positions 0..5 one-hot coded in 6 bits; action 1 moves right, 0 left; reward 1000 at the end."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(self) -> None:
        self.observation_space = spaces.MultiBinary(6)
        self.action_space = spaces.Discrete(2)
        self.pos = 0
        self.t = 0

    def _obs(self) -> np.ndarray:
        o = np.zeros(6, dtype=np.int8)
        o[self.pos] = 1
        return o

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.pos, self.t = int(self.np_random.integers(0, 3)), 0
        return self._obs(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.t += 1
        self.pos = min(5, self.pos + 1) if action == 1 else max(0, self.pos - 1)
        done = self.pos == 5
        return self._obs(), 1000.0 if done else 0.0, done, self.t >= 30, {}


def make() -> Corridor:
    return Corridor()
