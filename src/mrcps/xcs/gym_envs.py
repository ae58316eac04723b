"""Gymnasium environments (need Gymnasium): the simulated MRC world's robot (and PettingZoo), and
the multiplexers, registered as ``mrcps/Clyde-v0`` and ``mrcps/Mux{6,11,20,37}-v0``
(:func:`mrcps.sim.env.register_envs`)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["MRCWorldGymEnv", "MultiplexerGymEnv"]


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


class MultiplexerGymEnv(gym.Env[np.ndarray, np.int64]):
    """The boolean multiplexer (:class:`mrcps.xcs.envs.MultiplexerEnv`) as a Gymnasium environment:
    ``MultiBinary(bits)`` observations, ``Discrete(2)`` actions, one step per episode."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012
    multi_step = False

    def __init__(self, bits: int = 6, reward: float = 1000.0) -> None:
        from mrcps.xcs.envs import MultiplexerEnv

        self._env = MultiplexerEnv(bits, reward)
        self.observation_space = spaces.MultiBinary(bits)
        self.action_space = spaces.Discrete(2)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new random input, drawn from the environment's generator (seeded by ``seed``)."""
        super().reset(seed=seed)
        self._env.np_random = self.np_random
        return self._env.reset()

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Score the answer; the episode ends."""
        return self._env.step(int(action))
