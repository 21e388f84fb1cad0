"""Migrating the configs that runs saved (``config.yaml``, the config inside ``policy.pt``) to the current
schema: the one place where old option names and missing options are handled, so that library code reads
every option from the config as it is today (``conf/``) and never guesses a fallback.

A config records its schema as ``config_version`` (``conf/config.yaml``); a config without it is
version 1. Each step below moves a config one version up.
"""

from __future__ import annotations

import copy

CONFIG_VERSION = 12


# options removed in version 2 with the code behind them, and the value that meant "off"
REMOVED_V2 = {("env", "replay_grip"): 0.0, ("base", "grip"): 0.0, ("algo", "residual", "grip_scale"): 0.0,
              ("algo", "residual", "noise_rho"): 0.0, ("algo", "residual", "gate_floor"): 0.0}
# options added before version 2 without a version bump: what the code assumed when a config lacked them
ADDED_V2 = {("algo", "stage"): "residual", ("algo", "residual", "gate"): "none", ("algo", "residual", "gate_distance"): 0.005,
            ("algo", "kl_estimator"): "sample", ("algo", "critic_lr"): None, ("algo", "bounds_loss_coef"): 1.0,
            ("algo", "residual_l2_coef"): 0.0, ("algo", "residual_l2_gate"): "all", ("env", "num_threads"): None}


def _node(c: dict, path: tuple) -> dict:
    for k in path[:-1]:
        c = c.setdefault(k, {})
    return c


def _v1_to_v2(c: dict) -> None:
    """The residual low-pass moved from the env to the policy (``env.residual_smoothing`` ->
    ``algo.residual.smoothing``; configs from before either option ran without it); the options of
    rejected experiments went (a run that used one cannot be rebuilt by this version); options that older
    configs lack get the value the code then assumed."""
    env, residual = c.setdefault("env", {}), c.setdefault("algo", {}).setdefault("residual", {})
    residual.setdefault("smoothing", env.pop("residual_smoothing", 0.0))
    for path, off in REMOVED_V2.items():
        value = _node(c, path).pop(path[-1], off)
        if value not in (off, None):
            raise ValueError(f"{'.'.join(path)}={value}: this run used an option removed from tactiskill "
                             f"(config_version 2); rebuild it with a commit from before the removal")
    for path, value in ADDED_V2.items():
        _node(c, path).setdefault(path[-1], value)
    algo, n = c["algo"], int(env.get("num_envs", 64))
    if "frames_per_batch" in algo:  # the batch is derived: env.num_envs x algo.horizon, in algo.minibatches
        fpb, mb = int(algo.pop("frames_per_batch")), int(algo.pop("minibatch"))
        if fpb % n or fpb % mb:
            raise ValueError(f"algo.frames_per_batch={fpb} is not a whole number of env.num_envs={n} steps "
                             f"and algo.minibatch={mb} minibatches")
        algo["horizon"], algo["minibatches"] = fpb // n, fpb // mb
    c.setdefault("base", {}).setdefault("checkpoint", None)


# options added in version 3, with the behaviour the code had without them
ADDED_V3 = {("env", "backend"): "mujoco", ("env", "warp_device"): "cpu", ("dataset", "holdout"): None,
            ("dataset", "balance"): False}


def _v2_to_v3(c: dict) -> None:
    """The physics backend option (``env.backend``, ``env.warp_device``) and the synthetic data's split
    and balance options (``dataset.holdout``, ``dataset.balance``) came in; older runs used what they
    default to."""
    for path, value in ADDED_V3.items():
        _node(c, path).setdefault(path[-1], value)


def _v3_to_v4(c: dict) -> None:
    """The training device (``device``; every run before ran on the CPU) and MuJoCo Warp's per-world
    buffer sizes (``env.warp_nconmax``, ``env.warp_njmax``) came in. A ``backend=warp`` run had MuJoCo
    Warp's own defaults (None); on the CPU backend they do nothing and get today's defaults, so that a
    relaunched sweep still recognises its runs."""
    c.setdefault("device", "cpu")
    env = c.setdefault("env", {})
    warp = env.get("backend") == "warp"
    env.setdefault("warp_nconmax", None if warp else 128)
    env.setdefault("warp_njmax", None if warp else 512)


def _v4_to_v5(c: dict) -> None:
    """The segments' force threshold of the refinement (``dataset.retarget.segment_threshold``) came in;
    before it the segments shared the pads' threshold, which 0 means."""
    c.setdefault("dataset", {}).setdefault("retarget", {}).setdefault("segment_threshold", 0.0)


def _v5_to_v6(c: dict) -> None:
    """The choice of glove regions the segment terms attract (``dataset.retarget.segment_regions``) came in;
    before it they attracted every region's links, which None means."""
    c.setdefault("dataset", {}).setdefault("retarget", {}).setdefault("segment_regions", None)


def _v6_to_v7(c: dict) -> None:
    """The synthetic data's version became a dataset option (``dataset.version``); every run before it
    trained on version 3."""
    c.setdefault("dataset", {}).setdefault("version", 3)


def _v7_to_v8(c: dict) -> None:
    """The refinement's opposition term (``dataset.retarget.opposition_weight``) came in; before it there
    was none, which 0 means."""
    c.setdefault("dataset", {}).setdefault("retarget", {}).setdefault("opposition_weight", 0.0)


def _v8_to_v9(c: dict) -> None:
    """Collection overlapping the update (``algo.collector.overlap``) came in; before it collection and
    update ran in turn, which false means."""
    c.setdefault("algo", {}).setdefault("collector", {}).setdefault("overlap", False)


GRASP_SEARCH_V10 = {"iters": 0, "samples": 32, "elites": 6, "pos_std": 0.015, "rot_std": 0.15, "depth_std": 0.1,
                    "pos_max": 0.04, "rot_max": 0.35, "depth_min": -0.15, "depth_max": 0.3, "ramp_s": 0.25, "prior": 0.1,
                    "force_weight": 1.0, "seed": 0}


def _v9_to_v10(c: dict) -> None:
    """The grasp search in the physics (``dataset.grasp_search``) came in; before it the references were
    used as retargeted, which ``iters: 0`` means (the node as version 10 introduced it)."""
    node = c.setdefault("dataset", {}).setdefault("grasp_search", {})
    for k, v in GRASP_SEARCH_V10.items():
        node.setdefault(k, v)


def _v10_to_v11(c: dict) -> None:
    """The grasp search can turn the thumb's yaw (``yaw_std``, ``yaw_max``) and restart (``restarts``); a
    version-10 search did not turn it (``yaw_std: 0``) and ran once."""
    node = c.setdefault("dataset", {}).setdefault("grasp_search", {})
    node.setdefault("yaw_std", 0.0)
    node.setdefault("yaw_max", 0.4)
    node.setdefault("restarts", 1)


def _v11_to_v12(c: dict) -> None:
    """The grasp search can roll out the force base (``base: force``); a version-11 search rolled out the replay."""
    c.setdefault("dataset", {}).setdefault("grasp_search", {}).setdefault("base", "replay")


STEPS = {1: _v1_to_v2, 2: _v2_to_v3, 3: _v3_to_v4, 4: _v4_to_v5, 5: _v5_to_v6, 6: _v6_to_v7, 7: _v7_to_v8,
         8: _v8_to_v9, 9: _v9_to_v10, 10: _v10_to_v11, 11: _v11_to_v12}


def migrate_config(config: dict) -> dict:
    """A copy of a saved run config (a plain dict) migrated to :data:`CONFIG_VERSION`."""
    c = copy.deepcopy(dict(config))
    version = int(c.get("config_version", 1))
    if version > CONFIG_VERSION:
        raise ValueError(f"config_version {version} is newer than this tactiskill's ({CONFIG_VERSION}): upgrade tactiskill")
    while version < CONFIG_VERSION:
        STEPS[version](c)
        version += 1
    c["config_version"] = CONFIG_VERSION
    return c
