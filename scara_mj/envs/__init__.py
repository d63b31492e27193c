"""Gymnasium environments (``pip install 'scara-mj[rl]'``). Importing this package
registers ``scara_mj/ScaraReach-v0`` and ``scara_mj/ScaraPickPlace-v0``::

    import gymnasium
    import scara_mj.envs  # noqa: F401  (registers the environments)

    env = gymnasium.make("scara_mj/ScaraReach-v0", action_mode="residual")

See :mod:`scara_mj.envs.scara` for the action modes, observation, reward, termination.
"""

from .scara import ACTION_MODES, ScaraPickPlaceEnv, ScaraReachEnv, register_envs

__all__ = ["ScaraReachEnv", "ScaraPickPlaceEnv", "ACTION_MODES", "register_envs"]

register_envs()
