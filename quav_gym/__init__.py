"""QuavWind: a wind-disturbed quadrotor simulator and Gymnasium environment.

Importing the package registers ``QuavWind-v0``::

    import gymnasium as gym
    import quav_gym  # noqa: F401

    env = gym.make("QuavWind-v0")                      # the default helix-in-wind task
    env = gym.make("QuavWind-v0", scenario="ch6-s5")   # any simulation of the book
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"
ENV_ID = "QuavWind-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="quav_gym.env:make_env",
             vector_entry_point="quav_gym.vector:QuavWindVectorEnv")

__all__ = ["ENV_ID", "__version__"]
