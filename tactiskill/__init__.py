"""TactiSkill: tactile-guided human-to-robot dexterous manipulation on TorchRL and MuJoCo."""

__version__ = "0.1.0"


def make_env(overrides=None, num_envs=None, **kwargs):
    """Compose ``conf/`` with Hydra ``overrides`` and return the transformed tracking env."""
    from .envs.factory import make_env as _make_env

    return _make_env(overrides, num_envs, **kwargs)


__all__ = ["make_env"]
