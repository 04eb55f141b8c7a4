"""Any controller plug-in as a policy of the environment: the built-ins as baselines.

:class:`ControllerPolicy` turns the controller's commands into the environment's action as the
run loop turns them into hardware inputs: a damper force through the damper's inverse map at the
measured strut velocity, an absent command as the loop's default (the damper's held currents, the
actuator's operating point, no parallel force). An episode of it reproduces ``hybridsusp run`` of
the same scenario (:meth:`HybridSuspensionEnv.episode_scenario`).
"""

from __future__ import annotations

import numpy as np

from hybridsusp_mj.control import load_controller, reset_controller, update_controller
from hybridsusp_mj.damper.law import inverse_currents
from hybridsusp_mj.envs.spaces import measurements_of

__all__ = ["ControllerPolicy", "run_episode"]


class ControllerPolicy:
    """``policy(obs, info) -> action`` of a controller (name, ``file.py:Class`` or object) on the
    environment ``env`` (call :meth:`reset` after each ``env.reset``)."""

    def __init__(self, env, controller, **params) -> None:
        self.env = env.unwrapped
        self.controller = load_controller(controller, **params) if isinstance(controller, str) else controller
        self.names = self.env.action_names

    def reset(self) -> None:
        env = self.env
        reset_controller(self.controller, env.description)
        law, table, _, state = env.sim.suspension.damper.kernel_arrays()
        self._law, self._table = law, table
        self._currents = (float(state[0]["command_c"]), float(state[0]["command_r"]))

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        y = measurements_of(obs)
        cmd = update_controller(self.controller, info["time"], y)
        d = self.env.description
        if "damper_current_c" in self.names:
            if cmd.damper_currents is not None:
                self._currents = cmd.damper_currents
            elif cmd.damper_force is not None:
                self._currents = inverse_currents(self._law, self._table, cmd.damper_force, y.strut_vel)
        values = {
            "damper_current_c": self._currents[0], "damper_current_r": self._currents[1],
            "actuator_reference": (cmd.actuator_reference if cmd.actuator_reference is not None
                                   else d.actuator_operating_point),
            "active_force": cmd.active_force if cmd.active_force is not None else 0.0,
        }
        return np.array([values[n] for n in self.names], dtype=np.float64)


def run_episode(env, policy, seed: int | None = None, options: dict | None = None) -> tuple[float, dict]:
    """One episode of ``policy(obs, info)``: its return and the last step's ``info`` (with the
    episode's ``metrics`` when it ran its length)."""
    obs, info = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += reward
        done = terminated or truncated
    return total, info
