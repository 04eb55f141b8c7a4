"""The rig as a Gymnasium environment: one ``step`` is one control period of the simulator's loop.

``reset(seed=...)`` builds the episode's simulator as ``hybridsusp run`` does (scene, road faded
in, configuration, estimator, sensor noise) with a random road's seed and the sensor-noise seed
drawn from the environment's generator (``options={"road_seed": s}`` pins the road to
``seed=s`` of its spec), and runs it to its first control tick. ``step(action)`` gives the tick's
commands (the action clipped to the action space) and runs to the next tick
(:class:`~hybridsusp_mj.envs.ticks.TickDriver`): the observation is the controller's measurements
there (:data:`~hybridsusp_mj.envs.spaces.OBSERVATION`), the reward the ride cost of the period
(:mod:`~hybridsusp_mj.envs.reward`). A divergence terminates the episode; its end truncates it
(the last step's ``info`` carries the episode's ride metrics, as ``hybridsusp run`` reports them,
and its recording stays as :attr:`HybridSuspensionEnv.recording`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np

from hybridsusp_mj.envs import reward as ride_reward
from hybridsusp_mj.envs import spaces as env_spaces
from hybridsusp_mj.envs.ticks import EpisodeEnd, TickController, TickDriver
from hybridsusp_mj.scenario import Scenario, ride_metrics, scene_configuration

__all__ = ["HybridSuspensionEnv"]

SEED_RANGE = 2**31 - 1
"""Road and noise seeds are drawn from 0 .. this."""


class HybridSuspensionEnv(gym.Env):
    """The hybrid suspension rig on a road; see the module docstring.

    ``scene``, ``road``, ``configuration``, ``actuator_mode``, ``estimator``, ``sensor_noise`` and
    ``control_period`` are :class:`~hybridsusp_mj.scenario.Scenario`'s; ``episode_duration``:
    simulated seconds of an episode; ``reward_weights``: the cost terms' weights;
    ``render_mode="rgb_array"``: ``render()`` returns the ``camera``'s view (``width`` x
    ``height``) through MuJoCo's offscreen renderer.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scene: str = "hybrid", road: str = "iso:C:20", configuration: str | None = None,
                 episode_duration: float = 10.0, actuator_mode: str = "hydraulic", estimator: str = "kalman",
                 sensor_noise: dict[str, float] | None = None, control_period: float = 0.001,
                 reward_weights: ride_reward.RewardWeights = ride_reward.RewardWeights(),
                 render_mode: str | None = None, camera: str = "corner", width: int = 640, height: int = 480) -> None:
        if not (isinstance(episode_duration, (int, float)) and math.isfinite(episode_duration)
                and episode_duration >= 2 * control_period):
            raise ValueError(f"episode_duration must be a finite number of at least two control periods "
                             f"({2 * control_period:g} s: the metrics need two rows), got {episode_duration!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not isinstance(reward_weights, ride_reward.RewardWeights):
            raise ValueError(f"reward_weights must be a RewardWeights, got {type(reward_weights).__name__}")
        self.scenario = Scenario(scene=scene, road=road, configuration=configuration, actuator_mode=actuator_mode,
                                 estimator=estimator, sensor_noise=dict(sensor_noise or {}),
                                 control_period=control_period)
        self.rig = self.scenario.make_rig()
        self.configuration = configuration or scene_configuration(self.rig)
        self.scenario = dataclasses.replace(self.scenario, configuration=self.configuration)
        self._road = self.scenario.make_road()
        self._random_road = "seed" in {f.name for f in dataclasses.fields(self._road)}
        self.ticks = int(round(episode_duration / control_period))
        """Control periods (steps) of an episode."""
        self.reward_weights = reward_weights
        self.render_mode, self.camera, self.width, self.height = render_mode, camera, width, height
        self.metadata = {**self.metadata, "render_fps": round(1.0 / control_period)}  # a frame per step
        probe = self._simulator(self.scenario, TickController())
        self.description = probe.suspension.description
        self.observation_space = env_spaces.observation_space(self.description)
        self.action_space = env_spaces.action_space(self.configuration, self.description)
        self.action_names = env_spaces.action_names(self.configuration)
        self._low, self._high = self.action_space.low.tolist(), self.action_space.high.tolist()
        self.sim = None
        self.recording = None
        """The last finished episode's recording (the rows ``hybridsusp run`` records)."""
        self._driver: TickDriver | None = None
        self._renderer = None

    def _simulator(self, scenario: Scenario, controller: TickController):
        return scenario.make_simulator(rig=self.rig, controller=controller)

    def episode_scenario(self, road_seed: int | None, noise_seed: int) -> Scenario:
        """The scenario an episode runs (its ``hybridsusp run`` equivalent)."""
        road = self.scenario.road
        if road_seed is not None:
            if not self._random_road:
                raise ValueError(f"road {road!r} has no seed to set")
            road = dataclasses.replace(self._road, seed=int(road_seed)).spec()
        return dataclasses.replace(self.scenario, road=road, noise_seed=int(noise_seed),
                                   duration=self.ticks * self.scenario.control_period)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        road_seed = options.pop("road_seed", None)
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}; known: ['road_seed']")
        drawn = self.np_random.integers(0, SEED_RANGE, size=2).tolist()
        if road_seed is None and self._random_road:
            road_seed = drawn[0]
        self.close_episode()
        self.episode = self.episode_scenario(road_seed, drawn[1])
        controller = TickController()
        self.sim = self._simulator(self.episode, controller)
        sensors = self.sim.sensor
        self._body_vel, self._tire_force = sensors("body_vel"), sensors("tire_force")
        self._travel = sensors("wheel_rel_pos")
        self._design_height = self.rig.design_wheel_height
        low, high = self.description.travel_limits
        self._cost = ride_reward.RideCost(self.reward_weights, self.scenario.control_period,
                                          self.description.static_wheel_load, (low + 1e-3, high - 1e-3))
        # one physics step past the last period: the run pauses at the tick that ends the episode
        self._driver = TickDriver(self.sim, controller, (self.ticks * self.sim.control_every + 1) * self.sim.timestep)
        self._steps = 0
        self._v_body = float(self._body_vel[2])
        tick = self._driver.start()
        self._tick = tick
        return env_spaces.observation(tick.measurements), {"time": tick.time}

    def step(self, action):
        if self._driver is None or self._steps >= self.ticks:
            raise RuntimeError("call reset() before step() (the episode has ended)")
        result = self._driver.send(env_spaces.commands_of(self.configuration, self._clipped(action)))
        self._steps += 1
        if isinstance(result, EpisodeEnd):  # diverged (the run's duration outlasts the episode)
            self._driver = None
            self.recording = result.recording
            info = {"time": self.sim.time, "diverged": str(result.diverged)}
            obs = env_spaces.observation(self._tick.measurements)
            return obs, -self.reward_weights.divergence, True, False, info
        self._tick = result
        v = float(self._body_vel[2])
        body_acc = (v - self._v_body) / self.scenario.control_period
        a_w, load, excess = self._cost.terms(body_acc, float(self._tire_force[0]),
                                             float(self._travel[2]) - self._design_height)
        self._v_body = v
        info = {"time": result.time, "body_acc": body_acc, "a_w": a_w, "wheel_load_ratio": load,
                "travel_excess": excess}
        truncated = self._steps == self.ticks
        if truncated:
            info["metrics"] = self._finish()
        return (env_spaces.observation(result.measurements), -self._cost.cost(a_w, load, excess), False, truncated,
                info)

    def _clipped(self, action) -> list[float]:
        """The action within the action space (as ``np.clip``, in Python: a few entries)."""
        if type(action) is not np.ndarray or action.ndim != 1 or action.dtype != np.float64:
            action = np.asarray(action, dtype=np.float64).ravel()
        out = [lo if x < lo else hi if x > hi else x for x, lo, hi in zip(action.tolist(), self._low, self._high)]
        if len(out) != len(self._low) or not all(map(math.isfinite, out)):
            raise ValueError(f"action {action.tolist()} is not {len(self._low)} finite numbers "
                             f"({', '.join(self.action_names) or 'none'})")
        return out

    def _finish(self) -> dict[str, float]:
        """The episode's end: the run finished (its one step past the last period), its rows of
        the episode's periods kept, and their ride metrics."""
        end = self._driver.send(env_spaces.commands_of(self.configuration, self._clipped(self._hold())))
        self._driver = None
        rec = end.recording
        n = self.ticks
        self.recording = type(rec)(time=rec.time[:n], signals={k: v[:n] for k, v in rec.signals.items()})
        return ride_metrics(self.recording, self.rig, self.episode.metrics_discard(), self.description,
                            fully_active=self.configuration == "fully_active")

    def _hold(self) -> np.ndarray:
        """An action that changes nothing the last step's row does not already hold."""
        return np.clip(np.zeros(self.action_space.shape), self.action_space.low, self.action_space.high)

    def render(self):
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        if self._renderer is None or self._renderer[0] is not self.sim:
            import mujoco

            from hybridsusp_mj.render import VideoSettings, ensure_gl_backend, prepare_model

            ensure_gl_backend()
            prepare_model(self.sim.model, VideoSettings(camera=self.camera, width=self.width, height=self.height))
            self._close_renderer()
            self._renderer = (self.sim, mujoco.Renderer(self.sim.model, self.height, self.width))
        renderer = self._renderer[1]
        renderer.update_scene(self.sim.data, camera=self.camera)
        return renderer.render()

    def close_episode(self) -> None:
        """Abandon the running episode, if any."""
        if self._driver is not None:
            self._driver.close()
            self._driver = None

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer[1].close()
            self._renderer = None

    def close(self) -> None:
        self.close_episode()
        self._close_renderer()
