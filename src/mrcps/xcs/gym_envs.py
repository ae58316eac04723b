"""Gymnasium environments (need Gymnasium): the simulated MRC world's robot (and PettingZoo), and
the multiplexers, registered by ``import mrcps`` as ``mrcps/Clyde-v0`` and ``mrcps/Mux{6,11,20,37}-v0``
(:func:`mrcps.register_envs`).

The robot's observation and action spaces are those of the PettingZoo environment
(:class:`mrcps.sim.env.MRCWorldEnv`) for the same robot: ``MultiBinary(8)`` camera messages and
``MultiBinary(k)``, one bit per codebook command (several may come together, as the program's
ALIGN and FAST do). XCS, which picks one action of ``Discrete(k)``, sees it through
:class:`OneCommandPerStep`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["MRCWorldGymEnv", "MultiplexerGymEnv", "OneCommandPerStep"]


class MRCWorldGymEnv(gym.Env[np.ndarray, np.ndarray]):
    """A single robot of a scenario as a multi-step environment.

    Observation: the presence vector of the 8 camera messages; action: one bit per command of the
    robot's codebook (the PettingZoo environment's space); reward: the scenario's payoff for the
    step; an episode is ``steps`` steps. ``render_mode="rgb_array"`` renders the world (the
    ``render`` extra).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012
    multi_step = True

    def __init__(self, scenario: str = "clyde", steps: int = 200, render_mode: str | None = None) -> None:
        from mrcps.sim.env import MRCWorldEnv

        self._env = MRCWorldEnv(scenario, max_steps=steps, render_mode=render_mode)
        self.render_mode = render_mode
        self.agent = self._env.possible_agents[0]
        self.commands = self._env.commands[self.agent]
        self.observation_space = self._env.observation_space(self.agent)
        self.action_space = self._env.action_space(self.agent)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new seeded world."""
        super().reset(seed=seed)
        obs, _ = self._env.reset(seed=int(self.np_random.integers(2**31)))
        return obs[self.agent], {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Issue the commands whose bits are set."""
        obs, rewards, _, trunc, _ = self._env.step({self.agent: np.asarray(action, dtype=np.int8)})
        done = bool(trunc.get(self.agent, True))
        return obs.get(self.agent, np.zeros(8, dtype=np.int8)), float(rewards.get(self.agent, 0.0)), False, done, {}

    def render(self) -> np.ndarray | None:
        """An RGB frame (height × width × 3, uint8) of the world with ``render_mode="rgb_array"``."""
        frame = self._env.render()
        return None if frame is None else np.asarray(frame, dtype=np.uint8)[..., :3]


class OneCommandPerStep(gym.ActionWrapper[np.ndarray, np.int64, np.ndarray]):
    """The robot with ``Discrete(k)`` actions, action ``i`` issuing command ``i`` alone (for XCS)."""

    multi_step = True

    def __init__(self, env: MRCWorldGymEnv) -> None:
        super().__init__(env)
        self.commands = env.commands
        self.action_space = spaces.Discrete(len(env.commands))

    def action(self, action: np.int64 | int) -> np.ndarray:
        """The one-hot command bits of ``action``."""
        bits = np.zeros(len(self.commands), dtype=np.int8)
        bits[int(action)] = 1
        return bits


class MultiplexerGymEnv(gym.Env[np.ndarray, np.int64]):
    """The boolean multiplexer (:class:`mrcps.xcs.envs.MultiplexerEnv`) as a Gymnasium environment:
    ``MultiBinary(bits)`` observations, ``Discrete(2)`` actions, one step per episode."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012
    multi_step = False

    def __init__(self, bits: int = 6, reward: float = 1000.0, render_mode: str | None = None) -> None:
        from mrcps.xcs.envs import MultiplexerEnv

        self._env = MultiplexerEnv(bits, reward)
        self.render_mode = render_mode
        self._last = np.zeros(bits, dtype=np.int8)
        self.observation_space = spaces.MultiBinary(bits)
        self.action_space = spaces.Discrete(2)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new random input, drawn from the environment's generator (seeded by ``seed``)."""
        super().reset(seed=seed)
        self._env.np_random = self.np_random
        obs, info = self._env.reset()
        self._last = np.asarray(obs, dtype=np.int8)
        return obs, info

    def step(self, action: np.int64 | int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Score the answer; the episode ends."""
        return self._env.step(int(action))

    def render(self) -> np.ndarray | None:
        """The current input as an RGB strip (16 × 16·bits × 3, uint8; white = 1) with ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        strip = np.repeat(np.repeat(self._last.astype(np.uint8) * 255, 16)[None, :], 16, axis=0)
        return np.repeat(strip[..., None], 3, axis=2)
