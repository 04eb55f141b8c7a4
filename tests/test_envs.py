"""The Gymnasium environment: Gymnasium's own checker for every configuration, seeded episodes
repeating bit for bit, the built-in controllers through the environment reproducing
``hybridsusp run``, the reward against its definition, vectorised use, divergence, rendering."""

import json
import subprocess
import sys
import warnings
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.signal import sosfilt

import hybridsusp_mj.envs  # noqa: F401  (registers the environment)
from hybridsusp_mj.envs import ENV_ID
from hybridsusp_mj.envs.baseline import ControllerPolicy, run_episode
from hybridsusp_mj.envs.reward import RewardWeights
from hybridsusp_mj.envs.suspension_env import HybridSuspensionEnv
from hybridsusp_mj.metrics import iso2631_wk_filter
from hybridsusp_mj.scenario import run_scenario
from hybridsusp_mj.suspension import CONFIGURATIONS

RECOMMENDATIONS = ("we recommend using a symmetric and normalized space",
                   "observation space minimum value is -infinity", "observation space maximum value is infinity")
"""check_env's advice for learning algorithms, declined by design: the action is in hardware units,
the measurements have no hard bounds. Any other warning fails the check."""


@pytest.mark.parametrize("configuration", sorted(CONFIGURATIONS))
def test_check_env_passes_for_every_configuration(configuration):
    env = HybridSuspensionEnv(configuration=configuration, episode_duration=0.05)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    other = [str(w.message) for w in caught if not any(r in str(w.message) for r in RECOMMENDATIONS)]
    assert not other, other
    assert env.action_space.shape == (len(env.action_names),)


def test_registered_id_makes_the_environment():
    env = gym.make(ENV_ID, configuration="semi_active", episode_duration=0.01)
    assert isinstance(env.unwrapped, HybridSuspensionEnv)
    assert env.action_space.shape == (2,) and env.observation_space.shape == (10,)
    assert np.array_equal(env.action_space.high, [1.6, 1.6])


def _episode(env, seed, steps=None):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out, rewards = [obs], []
    for _ in range(steps or env.unwrapped.ticks):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        out.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(out), np.array(rewards)


def test_seeded_episodes_repeat_bit_for_bit_and_seeds_draw_other_roads():
    env = HybridSuspensionEnv(configuration="hybrid", episode_duration=0.3,
                              sensor_noise={"body_acc": 0.05, "wheel_travel": 1e-4})
    first = _episode(env, seed=7)
    second = _episode(HybridSuspensionEnv(configuration="hybrid", episode_duration=0.3,
                                          sensor_noise={"body_acc": 0.05, "wheel_travel": 1e-4}), seed=7)
    assert np.array_equal(first[0], second[0]) and np.array_equal(first[1], second[1])
    road_7 = env.unwrapped.episode.road
    other = _episode(env, seed=8)
    assert env.unwrapped.episode.road != road_7
    assert not np.array_equal(first[0], other[0])


@pytest.mark.parametrize("configuration, controller", [
    ("passive", "passive"), ("semi_active", "skyhook"), ("slow_active", "actuator-skyhook"),
    ("hybrid", "hybrid-skyhook"), ("fully_active", "active-skyhook"), ("hybrid", "hybrid-lq"),
])
def test_a_builtin_controller_through_the_environment_reproduces_the_run(configuration, controller):
    """Same scenario, same computation: the recordings are equal to the bit."""
    env = HybridSuspensionEnv(configuration=configuration, episode_duration=2.5, sensor_noise={"body_acc": 0.02})
    _, info = run_episode(env, ControllerPolicy(env, controller), seed=1, options={"road_seed": 3})
    episode = env.episode
    assert "seed=3" in episode.road
    reference = run_scenario(replace(episode, controller=controller), out_root=None)
    rec, ref = env.recording, reference.recording
    assert np.array_equal(rec.time, ref.time)
    assert sorted(rec.signals) == sorted(ref.signals)
    for name in ref.signals:
        assert np.array_equal(rec[name], ref[name]), name
    assert info["metrics"] == reference.metrics


def test_the_environment_reproduces_the_command_line_run(tmp_path):
    env = HybridSuspensionEnv(configuration="hybrid", episode_duration=2.0)
    _, info = run_episode(env, ControllerPolicy(env, "hybrid-skyhook"), seed=0, options={"road_seed": 5})
    out = subprocess.run([sys.executable, "-m", "hybridsusp_mj.cli", "run", "hybrid", "--road", env.episode.road,
                          "--duration", "2", "--out", str(tmp_path), "--json", "--quiet"],
                         capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == info["metrics"]


def test_the_reward_is_its_definition():
    weights = RewardWeights(comfort=2.0, wheel_load=30.0, travel=5.0e3)
    env = HybridSuspensionEnv(configuration="semi_active", episode_duration=3.0, reward_weights=weights,
                              road="bump:height=0.08,length=0.4,speed=8,start=1")
    env.reset(seed=0)
    infos, rewards, done = [], [], False
    while not done:
        _, reward, terminated, truncated, info = env.step(np.array([0.3, 0.3]))
        infos.append(info)
        rewards.append(reward)
        done = terminated or truncated
    acc = np.array([i["body_acc"] for i in infos])
    a_w = np.array([i["a_w"] for i in infos])
    load = np.array([i["wheel_load_ratio"] for i in infos])
    excess = np.array([i["travel_excess"] for i in infos])
    # the streamed W_k filter is scipy's on the same samples
    np.testing.assert_allclose(a_w, sosfilt(iso2631_wk_filter(1000.0), acc), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rewards, -(2.0 * a_w**2 + 30.0 * load**2 + 5.0e3 * excess**2), rtol=1e-12)
    assert excess.max() > 0  # the bump reaches the stops: every term counts


def test_the_reward_signals_are_the_recorded_ones_a_physics_step_later():
    """On a road without impacts the one-step shift leaves their RMS within 1 %."""
    env = HybridSuspensionEnv(configuration="semi_active", episode_duration=3.0)
    env.reset(seed=4)
    infos, done = [], False
    while not done:
        _, _, terminated, truncated, info = env.step(np.array([0.3, 0.3]))
        infos.append(info)
        done = terminated or truncated
    acc = np.array([i["body_acc"] for i in infos])
    load = np.array([i["wheel_load_ratio"] for i in infos])
    rec = env.recording
    static = env.description.static_wheel_load
    rms = lambda x: np.sqrt(np.mean(np.square(x)))  # noqa: E731
    assert rms(load) == pytest.approx(rms(rec["tire_force"] - static) / static, rel=0.01)
    assert rms(acc) == pytest.approx(rms(rec["body_acc"]), rel=0.01)


def test_bad_arguments_are_one_line_errors():
    with pytest.raises(ValueError, match="reward weight travel"):
        RewardWeights(travel=-1.0)
    with pytest.raises(ValueError, match="at least two control periods"):
        HybridSuspensionEnv(episode_duration=0.001)
    with pytest.raises(ValueError, match="unknown configuration"):
        HybridSuspensionEnv(configuration="magic")
    env = HybridSuspensionEnv(configuration="semi_active", episode_duration=0.01, road="step:0.02")
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"speed": 3})
    with pytest.raises(ValueError, match="no seed"):
        env.reset(options={"road_seed": 3})
    env.reset()
    with pytest.raises(ValueError, match="not 2 finite numbers"):
        env.step(np.array([np.nan, 0.5]))


def test_a_diverging_episode_terminates():
    env = HybridSuspensionEnv(configuration="fully_active", episode_duration=1.5,
                              road="step:height=0.4,time=0.6,rise=0.005")
    env.reset(seed=0)
    for _ in range(env.ticks):
        _, reward, terminated, truncated, info = env.step(np.array([4000.0]))
        if terminated or truncated:
            break
    assert terminated and not truncated, info
    assert reward == -env.reward_weights.divergence
    assert "kinetic energy" in info["diverged"] and info["time"] < 1.5
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0]))


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_vectorised_environments_step_as_single_ones(vector):
    make = [lambda: gym.make(ENV_ID, configuration="semi_active", episode_duration=0.05)] * 2
    envs = gym.vector.SyncVectorEnv(make) if vector == "sync" else gym.vector.AsyncVectorEnv(make)
    try:
        obs, _ = envs.reset(seed=[11, 12])
        actions = np.tile([[0.2, 0.9]], (2, 1))
        steps = [envs.step(actions)[0] for _ in range(10)]
    finally:
        envs.close()
    single = HybridSuspensionEnv(configuration="semi_active", episode_duration=0.05)
    alone = [single.reset(seed=12)[0]] + [single.step(actions[0])[0] for _ in range(10)]
    assert np.array_equal(obs[1], alone[0])
    assert np.array_equal(np.array([s[1] for s in steps]), np.array(alone[1:]))


def test_rgb_array_render_shows_the_rig():
    env = HybridSuspensionEnv(configuration="hybrid", episode_duration=0.05, render_mode="rgb_array",
                              width=160, height=120)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    env.close()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # an image, not a blank buffer


def test_the_agents_time_between_steps_is_not_a_hung_controller(monkeypatch):
    """Between two steps the agent may think for longer than the controller timeout: the episode's
    update call is suspended meanwhile, and no guard alarm may fire into the agent's code."""
    import signal
    import time

    from hybridsusp_mj.controller_guard import TIMEOUT_VARIABLE

    monkeypatch.setenv(TIMEOUT_VARIABLE, "0.05")
    env = HybridSuspensionEnv(configuration="hybrid", episode_duration=0.05)
    env.reset(seed=3)
    action = 0.5 * (env.action_space.low + env.action_space.high)
    env.step(action)
    deadline = time.monotonic() + 0.5  # ten timeouts of Python work in the agent
    while time.monotonic() < deadline:
        sum(range(1000))
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    for _ in range(5):
        env.step(action)
    env.close()
