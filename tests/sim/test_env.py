"""The PettingZoo adapter passes PettingZoo's own API test; a program can drive it."""

from __future__ import annotations

import subprocess
import sys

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


GYM_IDS = ["mrcps/Clyde-v0", "mrcps/Mux6-v0", "mrcps/Mux11-v0", "mrcps/Mux20-v0", "mrcps/Mux37-v0"]


def test_import_mrcps_alone_registers_the_environments_as_ale_py_does() -> None:
    # a fresh interpreter: neither mrcps.sim.env nor mrcps.xcs imported, gymnasium imported after mrcps
    code = (
        "import sys, mrcps\n"
        "assert 'gymnasium' not in sys.modules  # import mrcps does not pay for Gymnasium\n"
        "import gymnasium\n"
        "env = gymnasium.make('mrcps/Clyde-v0', render_mode='rgb_array')\n"
        "env.reset(seed=0)\n"
        "frame = env.render()\n"
        "print(env.spec.max_episode_steps, frame.shape[2], frame.dtype, 'mrcps.sim.env' in sys.modules)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["200", "3", "uint8", "True"]


def test_import_mrcps_without_gymnasium_is_quiet_and_the_env_module_says_which_extra() -> None:
    code = (
        "import sys; sys.modules['pettingzoo'] = None; sys.modules['gymnasium'] = None\n"
        "import mrcps\n"
        "try:\n"
        "    import mrcps.sim.env\n"
        "except ImportError as exc:\n"
        "    print(exc)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert len(proc.stdout.splitlines()) == 1 and "pip install 'mrcps[pettingzoo]'" in proc.stdout


@pytest.mark.parametrize("env_id", GYM_IDS)
def test_registered_environments_declare_steps_and_render_rgb_frames(env_id: str) -> None:
    import gymnasium

    env = gymnasium.make(env_id, render_mode="rgb_array")
    assert env.spec is not None and env.spec.max_episode_steps == (200 if "Clyde" in env_id else 1)
    env.reset(seed=3)
    env.step(env.action_space.sample())
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.min() >= 0 and frame.max() > 0


def test_gymnasium_and_pettingzoo_share_the_robots_spaces() -> None:
    import gymnasium

    gym_env = gymnasium.make("mrcps/Clyde-v0").unwrapped
    zoo = MRCWorldEnv("clyde")
    agent = zoo.possible_agents[0]
    assert gym_env.action_space == zoo.action_space(agent)
    assert gym_env.observation_space == zoo.observation_space(agent)
    both = np.ones(gym_env.action_space.n, dtype=np.int8)  # several commands in one step, as in PettingZoo
    gym_env.reset(seed=1)
    obs, *_ = gym_env.step(both)
    assert gym_env.observation_space.contains(obs)
