"""The PettingZoo adapter passes PettingZoo's own API test; a program can drive it."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CLYDE

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test

from mrcps.mrc.program import load_program
from mrcps.sim.env import MRCWorldEnv, ProgramPolicy


@pytest.mark.parametrize("scenario", ["clyde", "fleet"])
def test_parallel_api(scenario: str) -> None:
    parallel_api_test(MRCWorldEnv(scenario, max_steps=60), num_cycles=150)


def test_spaces_and_observation() -> None:
    env = MRCWorldEnv("fleet", max_steps=3)
    obs, _infos = env.reset(seed=3)
    agent = env.possible_agents[0]
    assert env.observation_space(agent) is env.observation_space(agent)
    assert obs[agent].shape == (8,) and env.observation_space(agent).contains(obs[agent])
    assert env.action_space(agent).n == 5  # HALT, LEFT, TURN, FAST, ALIGN
    for _ in range(3):
        obs, _rewards, _term, trunc, _ = env.step({a: env.action_space(a).sample() for a in env.agents})
    assert all(trunc.values()) and env.agents == []
    assert env.state().shape == (32,)


def test_program_policy_beats_doing_nothing() -> None:
    def total(policy_kind: str) -> float:
        scores = []
        for seed in range(3):
            env = MRCWorldEnv("clyde", max_steps=600)
            obs, _ = env.reset(seed=seed)
            a = env.possible_agents[0]
            pol = ProgramPolicy(load_program(CLYDE), env.commands[a], env.sim.mrc.codebooks[0])
            score = 0.0
            while env.agents:
                act = pol(obs[a]) if policy_kind == "program" else np.zeros(5, dtype=np.int8)
                obs, r, *_ = env.step({a: act})
                score += r[a]
            scores.append(env.sim.metrics_json()["rats_caught"])
        return float(np.mean(scores))

    assert total("program") > total("idle")


def _world_of(env: MRCWorldEnv) -> tuple[list[float], list[float]]:
    return env.sim.occupants.x.tolist(), env.sim.occupants.y.tolist()


def test_reset_without_a_seed_continues_the_stream() -> None:
    env = MRCWorldEnv("clyde", max_steps=5)
    env.reset(seed=4)
    seeded = _world_of(env)
    env.reset()
    first = _world_of(env)
    env.reset()
    second = _world_of(env)
    assert len({repr(seeded), repr(first), repr(second)}) == 3  # each unseeded reset is a new world
    again = MRCWorldEnv("clyde", max_steps=5)
    again.reset(seed=4)
    assert _world_of(again) == seeded
    again.reset()
    assert _world_of(again) == first  # the same seed gives the same stream of worlds
    fresh = MRCWorldEnv("clyde", max_steps=5)
    fresh.reset()
    other = MRCWorldEnv("clyde", max_steps=5)
    other.reset()
    assert _world_of(fresh) == _world_of(other)  # never seeded: still reproducible


def test_reset_refuses_a_negative_seed() -> None:
    from mrcps.errors import ConfigError

    with pytest.raises(ConfigError, match="seed"):
        MRCWorldEnv("clyde", max_steps=5).reset(seed=-1)


@pytest.mark.parametrize("env_id", ["mrcps/Clyde-v0", "mrcps/Mux6-v0", "mrcps/Mux11-v0", "mrcps/Mux37-v0"])
def test_environments_are_registered_with_gymnasium(env_id: str) -> None:
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(env_id)
    obs, _ = env.reset(seed=2)
    assert env.observation_space.contains(obs)
    _obs, reward, _term, _trunc, _ = env.step(env.action_space.sample())
    assert np.isfinite(reward)
    check_env(env.unwrapped, skip_render_check=True)
    # by "module:id", without importing the module first
    assert gymnasium.make(f"mrcps.sim.env:{env_id}").spec.id == env_id  # type: ignore[union-attr]
