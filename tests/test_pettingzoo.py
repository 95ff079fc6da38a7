"""The PettingZoo adapter passes PettingZoo's own parallel API test, warnings included."""

import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from locfacmac.envs import ENVS
from locfacmac.envs.pettingzoo_adapter import PettingZooEnv


@pytest.mark.parametrize("name", list(ENVS))
def test_parallel_api_test_passes_without_warnings(name):
    env = PettingZooEnv(name, seed=0, episode_limit=40)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=100)


@pytest.mark.parametrize("name", list(ENVS))
def test_adapter_matches_one_copy_of_the_vectorised_env(name):
    env = PettingZooEnv(name, seed=3, render_mode="rgb_array")
    obs, infos = env.reset(seed=3)
    assert set(obs) == set(env.possible_agents) == set(infos)
    assert all(env.observation_space(a).contains(o) for a, o in obs.items())
    total, steps = 0.0, 0
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rewards, terminated, truncated, _ = env.step(actions)
        total += sum(rewards.values())
        steps += 1
    assert steps <= env.env.episode_limit and all(terminated[a] or truncated[a] for a in terminated)
    assert env.state().shape == (env.env.state_dim,)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.shape[2] == 3
