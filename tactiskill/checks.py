"""Config values checked when a job starts, before any data is prepared (and by the Optuna sweeper at
the extremes of its search space, before the first trial): every error names the key, the value and
what is allowed.

:func:`check_config` runs the range table :data:`RANGES`, then builds what is cheap to build from the
config alone (the env options, the reward terms, the tactile-purity rule of a ``tactile: false``
reward), so a misspelt option or an impossible value fails in a second instead of after the
retargeting.
"""

from __future__ import annotations

import math

from omegaconf import DictConfig, OmegaConf

# key -> (kind, low, high, low inclusive, high inclusive); kind int or float; None: unbounded
RANGES = {
    "seed": (int, 0, None, True, True),
    "env.num_envs": (int, 1, None, True, True),
    "env.substeps": (int, 1, None, True, True),
    "reward.w_g": (float, 0.0, None, True, True),
    "reward.w_a": (float, 0.0, None, True, True),
    "reward.w_s": (float, 0.0, None, True, True),
    "reward.w_p": (float, 0.0, None, True, True),
    "reward.tau": (float, 0.0, None, True, True),
    "reward.sigma": (float, 0.0, None, False, True),
    "reward.delta": (float, 0.0, None, True, True),
    "reward.lam": (float, 0.0, None, True, True),
    "reward.f_max": (float, 0.0, None, False, True),
    "algo.horizon": (int, 1, None, True, True),
    "algo.minibatches": (int, 1, None, True, True),
    "algo.epochs": (int, 1, None, True, True),
    "algo.lr": (float, 0.0, None, False, True),
    "algo.gamma": (float, 0.0, 1.0, False, True),
    "algo.lmbda": (float, 0.0, 1.0, True, True),
    "algo.clip_epsilon": (float, 0.0, None, False, True),
    "algo.residual.smoothing": (float, 0.0, 1.0, True, False),
    "dataset.retarget.depth_gain": (float, 0.0, None, True, True),
    "dataset.retarget.depth_max": (float, 0.0, None, True, True),
    "dataset.retarget.table_weight": (float, 0.0, None, True, True),
    "dataset.retarget.edge_weight": (float, 0.0, None, True, True),
    "dataset.retarget.edge_margin": (float, 0.0, None, True, True),
    "env.force_set_gain": (float, 0.0, None, False, True),
    "experiment.total_frames": (int, 1, None, True, True),
    "experiment.eval_every": (int, 0, None, True, True),
}


def _allowed(kind, lo, hi, lo_in, hi_in) -> str:
    name = "an integer" if kind is int else "a number"
    parts = []
    if lo is not None:
        parts.append(f"{'>=' if lo_in else '>'} {lo}")
    if hi is not None:
        parts.append(f"{'<=' if hi_in else '<'} {hi}")
    return name + (" " + " and ".join(parts) if parts else "")


def check_value(key: str, value, kind, lo=None, hi=None, lo_in=True, hi_in=True) -> None:
    """Raise ``ValueError("<key>=<value>: must be ...")`` unless ``value`` is of ``kind`` within the bounds."""
    allowed = _allowed(kind, lo, hi, lo_in, hi_in)
    ok_type = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is int:
        ok_type = ok_type and float(value).is_integer()
    if not ok_type or not math.isfinite(float(value)):
        raise ValueError(f"{key}={value!r}: must be {allowed}")
    v = float(value)
    if lo is not None and (v < lo or (v == lo and not lo_in)) or hi is not None and (v > hi or (v == hi and not hi_in)):
        raise ValueError(f"{key}={value!r}: must be {allowed}")


def check_config(cfg: DictConfig) -> None:
    """Every check of this module on a composed job config (see the module docstring)."""
    for key, spec in RANGES.items():
        try:
            value = OmegaConf.select(cfg, key, default="__missing__", throw_on_missing=True)
        except Exception as e:  # an interpolation that does not resolve, a ??? left unset
            raise ValueError(f"{key}: {e}") from e
        if value != "__missing__":
            check_value(key, value, *spec)
    terms = cfg.reward.get("terms") or {}
    for name, spec in terms.items():
        if spec is not None and "weight" in spec:
            check_value(f"reward.terms.{name}.weight", spec.weight, float)
    from .envs.factory import env_config
    from .policies.factory import check_tactile_free
    from .rewards.composer import RewardComposer

    env_config(cfg)
    RewardComposer(OmegaConf.to_container(terms, resolve=True))
    check_tactile_free(cfg)
    base = cfg.get("base") or {}
    if base.get("kind") == "imitator" and OmegaConf.is_missing(base, "checkpoint"):
        raise ValueError("base=imitator needs base.checkpoint=<a stage-1 run directory or its policy.pt>")
    batch = int(cfg.env.num_envs) * int(cfg.algo.horizon)
    if int(cfg.algo.minibatches) > batch:
        raise ValueError(f"algo.minibatches={cfg.algo.minibatches}: must be at most the batch's frames, env.num_envs x "
                         f"algo.horizon = {cfg.env.num_envs} x {cfg.algo.horizon} = {batch}")
