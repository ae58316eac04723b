"""Gymnasium environments for XCS: the boolean multiplexers and the simulated MRC world.

Any Gymnasium environment with a ``MultiBinary(n)`` observation space and a ``Discrete(k)``
action space works with :func:`mrcps.xcs.runner.run_xcs`, single-step (the episode ends after
one step) or multi-step (reward propagated with γ).

The multiplexer of ``k`` address bits has ``n = k + 2**k`` inputs (6, 11, 20, 37); the correct
action is the data bit the address selects; reward 1,000 when correct, 0 otherwise.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from mrcps.errors import ConfigError

__all__ = ["MRCWorldGymEnv", "MultiplexerEnv", "make_env"]

MUX = {6: 2, 11: 3, 20: 4, 37: 5}


class MultiplexerEnv(gym.Env[np.ndarray, Any]):
    """The boolean multiplexer as a single-step environment."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 - Gymnasium's class attribute

    def __init__(self, bits: int = 6, reward: float = 1000.0) -> None:
        if bits not in MUX:
            raise ConfigError(f"a multiplexer has 6, 11, 20 or 37 bits, not {bits}")
        self.bits, self.address_bits, self.reward = bits, MUX[bits], reward
        self.observation_space = spaces.MultiBinary(bits)
        self.action_space = spaces.Discrete(2)
        self._state = np.zeros(bits, dtype=np.int8)
        self._weights = 1 << np.arange(self.address_bits - 1, -1, -1, dtype=np.int64)

    def correct(self, state: np.ndarray) -> int:
        """The data bit selected by the address bits (the first bit is the most significant)."""
        address = int(state[: self.address_bits].astype(np.int64) @ self._weights)
        return int(state[self.address_bits + address])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new random input."""
        super().reset(seed=seed)
        self._state = self.np_random.integers(0, 2, size=self.bits).astype(np.int8)
        return self._state.copy(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Score the answer; the episode ends."""
        ok = int(action) == self.correct(self._state)
        return self._state.copy(), self.reward if ok else 0.0, True, False, {"correct": ok}


class MRCWorldGymEnv(gym.Env[np.ndarray, Any]):
    """A single robot of a scenario as a multi-step environment.

    Observation: the presence vector of the 8 camera messages; action: one command of the
    robot's codebook; reward: the scenario's payoff for the step; an episode is ``steps`` steps.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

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


def make_env(name: str) -> gym.Env[Any, Any]:
    """A shipped environment (``mux6``, ``mux11``, ``mux20``, ``mux37``, ``clyde``) or ``module:factory``.

    Raises:
        ConfigError: an unknown name, a factory that cannot be imported, or unsupported spaces.
    """
    if name.startswith("mux") and name[3:].isdigit():
        env: gym.Env[Any, Any] = MultiplexerEnv(int(name[3:]))
    elif name == "clyde":
        env = MRCWorldGymEnv("clyde")
    elif ":" in name:
        import importlib

        module, _, factory = name.partition(":")
        try:
            env = getattr(importlib.import_module(module), factory)()
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"cannot load environment {name!r}: {exc}") from None
    else:
        raise ConfigError(f"unknown environment {name!r}: expected mux6, mux11, mux20, mux37, clyde or module:factory")
    if not isinstance(env.observation_space, spaces.MultiBinary) or not isinstance(env.action_space, spaces.Discrete):
        raise ConfigError(f"{name}: XCS needs a MultiBinary observation space and a Discrete action space")
    return env
