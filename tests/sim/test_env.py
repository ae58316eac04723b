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
