"""A PettingZoo ``ParallelEnv`` over the simulated MRC world (the ``pettingzoo`` extra).

Agents are the scenario's robots (by name). Each step every agent observes a fixed-size
presence vector over the eight camera messages its image processor can post (index =
the three feature bits size, legs, range read as a binary number), and acts with a
``MultiBinary`` vector over its codebook's commands, so that several commands (ALIGN and
FAST, say) can come together; contradictory ones are resolved as in the production system.
Rewards are the scenario's payoff function (:class:`mrcps.sim.metrics.PayoffFunction`, the
simulation's one reward definition): by default +10 per rat caught or grasped, -0.1 per step
near Clyde, -5 per contact with Clyde or robot collision, -0.01 per refused command.
Episodes are truncated after ``max_steps``.

:class:`ProgramPolicy` turns a robot-relative program into a policy for this environment,
so a learned controller and a production-system controller can be compared on the same world.

Seeding follows Gymnasium and PettingZoo: ``reset(seed=s)`` builds the world of seed ``s`` and
reseeds the environment's generator with ``s``; ``reset()`` without a seed draws the next
world's seed from that generator, so the stream of episodes continues (the constructor seeds
it with the scenario's seed: an environment never seeded is still reproducible).

:func:`mrcps.register_envs` (run by ``import mrcps`` once Gymnasium is imported; re-exported
here) registers the single-robot Gymnasium environments: ``gymnasium.make("mrcps/Clyde-v0")``
(this environment's robot, with the same observation and action spaces) and the multiplexers
``"mrcps/Mux6-v0"``, ``"mrcps/Mux11-v0"``, ``"mrcps/Mux20-v0"``, ``"mrcps/Mux37-v0"``.

Examples:
    >>> env = MRCWorldEnv("clyde", max_steps=5)
    >>> obs, infos = env.reset(seed=1)
    >>> sorted(obs) == env.possible_agents
    True
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as exc:  # one clear line instead of a traceback from deep inside
    raise ImportError(
        f"mrcps.sim.env needs PettingZoo and Gymnasium ({exc}): pip install 'mrcps[pettingzoo]'"
    ) from None

from mrcps import GYM_ENVS, register_envs
from mrcps.mrc.commands import RobotCommand
from mrcps.mrc.program import RobotProgram
from mrcps.sim.camera import camera_payload
from mrcps.sim.scenario import Scenario, load_scenario
from mrcps.sim.simulation import Simulation
from mrcps.system import ProductionSystem

__all__ = ["GYM_ENVS", "MRCWorldEnv", "ProgramPolicy", "register_envs"]


class MRCWorldEnv(ParallelEnv):  # type: ignore[misc]
    """The world of a scenario as a parallel multi-agent environment.

    Args:
        scenario: a built-in scenario name, a scenario file, or a :class:`Scenario`.
        max_steps: steps before truncation.
        render_mode: ``None`` or ``"rgb_array"`` (needs the ``render`` extra).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "mrcps_world_v0",
        "render_modes": ["rgb_array"],
        "is_parallelizable": True,
    }

    def __init__(
        self, scenario: str | Scenario = "clyde", max_steps: int = 500, render_mode: str | None = None
    ) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.sim = Simulation(self.scenario, trails=render_mode == "rgb_array")  # render() draws the paths
        self._stream = np.random.default_rng(self.sim.seed)
        self.possible_agents = [spec.name for spec in self.sim.mrc.specs]
        self.agents: list[str] = []
        self._index = {name: j for j, name in enumerate(self.possible_agents, 1)}
        self.commands = {
            name: [c for _, c in book.items()]
            for name, book in zip(self.possible_agents, self.sim.mrc.codebooks, strict=True)
        }
        self._t = 0
        # the same space object for an agent every time, as PettingZoo expects
        self._obs_spaces = {a: spaces.MultiBinary(8) for a in self.possible_agents}
        self._act_spaces = {a: spaces.MultiBinary(len(self.commands[a])) for a in self.possible_agents}

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """Presence of each of the 8 camera messages."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """One bit per codebook command."""
        return self._act_spaces[agent]

    def _observe(self, j: int) -> np.ndarray:
        obs = np.zeros(8, dtype=np.int8)
        for s in self.sim.sightings(j)[: self.sim.cfg.max_camera_messages]:
            obs[int(camera_payload(s, self.sim.cfg), 2)] = 1
        return obs

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """A new world, every agent alive: of seed ``seed``, or the next of the environment's stream.

        Raises:
            ConfigError: a seed that is not an integer >= 0.
        """
        given = seed is not None
        seed = seed if given else int(self._stream.integers(2**63))
        world = Simulation(self.scenario, seed=seed, trails=self.render_mode == "rgb_array")
        if given:
            self._stream = np.random.default_rng(seed)
        self.sim = world
        self.agents = list(self.possible_agents)
        self._t = 0
        return {a: self._observe(self._index[a]) for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict[str, Any], ...]:
        """Apply every agent's commands, move the world, and score."""
        chosen: dict[int, list[RobotCommand]] = {}
        for agent, bits in actions.items():
            if agent in self._index:
                cmds = self.commands[agent]
                chosen[self._index[agent]] = [c for c, b in zip(cmds, np.asarray(bits).reshape(-1), strict=False) if b]
        self.sim.drive(chosen)
        self._t += 1
        pay = self.sim.last_payoff
        rewards = {a: float(pay[self._index[a] - 1]) for a in self.agents}
        done = self._t >= self.max_steps
        obs = {a: self._observe(self._index[a]) for a in self.agents}
        terminations = dict.fromkeys(self.agents, False)
        truncations = dict.fromkeys(self.agents, done)
        infos: dict[str, Any] = {a: {} for a in self.agents}
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def render(self) -> Any:
        """An RGB array of the world (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array":
            return None
        from mrcps.sim.render import draw_world

        return np.asarray(draw_world(self.sim))

    def close(self) -> None:
        """Nothing to release."""

    def state(self) -> np.ndarray:
        """The concatenated observations of all robots."""
        return np.concatenate([self._observe(j) for j in range(1, len(self.possible_agents) + 1)])


class ProgramPolicy:
    """A robot-relative program acting as a policy of :class:`MRCWorldEnv` for one agent.

    Each call posts the observed camera messages (``00`` + features) into its own production
    system, takes one step, and turns the control messages (``10`` + code) into the action bits.
    """

    def __init__(self, program: RobotProgram, commands: list[RobotCommand], codebook: Any) -> None:
        relative = program.relative_set()
        if relative is None:
            raise ValueError("ProgramPolicy needs a program without absolute references")
        self.system = ProductionSystem(relative)
        self.commands = commands
        self.codebook = codebook
        self.system.reset()

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """Action bits for one observation."""
        posted = [f"00{i:03b}" for i in np.flatnonzero(observation)]
        record = self.system.step(posted)
        bits = np.zeros(len(self.commands), dtype=np.int8)
        for m in record.messages:
            if m.startswith("10"):
                cmd = self.codebook.command(m[2:].ljust(self.codebook.payload, "0"))
                if cmd in self.commands:
                    bits[self.commands.index(cmd)] = 1
        return bits


register_envs()
