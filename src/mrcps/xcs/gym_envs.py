"""The simulated MRC world's robot as a Gymnasium environment (needs Gymnasium and PettingZoo)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["MRCWorldGymEnv"]


class MRCWorldGymEnv(gym.Env[np.ndarray, Any]):
    """A single robot of a scenario as a multi-step environment.

    Observation: the presence vector of the 8 camera messages; action: one command of the
    robot's codebook; reward: the scenario's payoff for the step; an episode is ``steps`` steps.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012
    multi_step = True

    def __init__(self, scenario: str = "clyde", steps: int = 200) -> None:
        from mrcps.sim.env import MRCWorldEnv

        self._env = MRCWorldEnv(scenario, max_steps=steps)
        self.agent = self._env.possible_agents[0]
        self.commands = self._env.commands[self.agent]
        self.observation_space = spaces.MultiBinary(8)
        self.action_space = spaces.Discrete(len(self.commands))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new seeded world."""
        super().reset(seed=seed)
        obs, _ = self._env.reset(seed=int(self.np_random.integers(2**31)))
        return obs[self.agent], {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Issue one command."""
        bits = np.zeros(len(self.commands), dtype=np.int8)
        bits[int(action)] = 1
        obs, rewards, _, trunc, _ = self._env.step({self.agent: bits})
        done = bool(trunc.get(self.agent, True))
        return obs.get(self.agent, np.zeros(8, dtype=np.int8)), float(rewards.get(self.agent, 0.0)), False, done, {}
