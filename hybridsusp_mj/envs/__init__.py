"""Gymnasium environments of the rig (needs the ``rl`` extra: gymnasium, greenlet).

Importing this package registers ``hybridsusp/HybridSuspension-v0`` (its class is imported only
when an environment is made)::

    import gymnasium as gym
    import hybridsusp_mj.envs  # noqa: F401  (or gym.make("hybridsusp_mj.envs:hybridsusp/HybridSuspension-v0"))
    env = gym.make("hybridsusp/HybridSuspension-v0", configuration="semi_active", episode_duration=5.0)

Gymnasium 1.x has no plugin entry points any more: a package registers its environments when it
is imported, and ``gym.make("module:id")`` imports the module first.
"""

from gymnasium.envs.registration import register, registry

ENV_ID = "hybridsusp/HybridSuspension-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="hybridsusp_mj.envs.suspension_env:HybridSuspensionEnv")

__all__ = ["ENV_ID"]
