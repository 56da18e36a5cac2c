"""A base for stand-in envs in tests: the leg's observation and action sizes, no MuJoCo model."""

from envs.mjx_env import MjxEnv


class StandInEnv(MjxEnv):
    """Subclasses give ``reset`` and ``step``; the sizes are the leg's (339, 22) unless set."""

    action_low, action_high = 0.0, 1.0
    _action_size, _observation_size = 22, 339

    @property
    def action_size(self):
        return self._action_size

    @property
    def observation_size(self):
        return self._observation_size

    @property
    def mj_model(self):
        raise NotImplementedError("a stand-in env has no MuJoCo model")

    @property
    def mjx_model(self):
        raise NotImplementedError("a stand-in env has no MuJoCo model")
