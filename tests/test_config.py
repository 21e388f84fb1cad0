"""Every option of every config group composes, and reward ablations inherit from `full`."""

import dataclasses
import re
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tactiskill.config import CONF_DIR, compose_config
from tactiskill.envs.config import EnvConfig
from tactiskill.envs.factory import env_config
from tactiskill.retarget.retarget import RetargetConfig
from tactiskill.rewards.composer import RewardComposer
from tactiskill.sim.scene import WristServo

GROUPS = {p.name: sorted(q.stem for q in p.glob("*.yaml")) for p in Path(CONF_DIR).iterdir() if p.is_dir()}


@pytest.mark.parametrize("group,option", [(g, o) for g, opts in sorted(GROUPS.items()) for o in opts])
def test_every_option_composes(group, option):
    cfg = compose_config([f"{group}={option}"])
    OmegaConf.to_container(cfg, resolve=True)  # every interpolation resolves
    env_config(cfg)
    RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True))


def test_ablations_change_only_what_they_remove():
    full = OmegaConf.to_container(compose_config(["reward=full"]).reward, resolve=True)
    for name, removed in (("no_bonus", ("guidance",)), ("no_align", ("alignment",)),
                          ("no_safety", ("safety", "safety_penalty"))):  # both safety forms
        r = OmegaConf.to_container(compose_config([f"reward={name}"]).reward, resolve=True)
        assert all(r["terms"][t] is None for t in removed)
        assert {k: v for k, v in r["terms"].items() if k not in removed} == \
               {k: v for k, v in full["terms"].items() if k not in removed}


def test_tactile_weights_are_top_level_overrides():
    cfg = compose_config(["reward.w_g=1.2", "reward.w_s=0.0"])
    terms = RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True)).terms
    assert terms["guidance"][1] == 1.2 and "safety" not in terms


def _defaults(cls) -> dict:
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            v = f.default
        elif f.default_factory is not dataclasses.MISSING:
            v = f.default_factory()
        else:
            raise AssertionError(f"{cls.__name__}.{f.name} has no default")
        out[f.name] = _defaults(type(v)) if dataclasses.is_dataclass(v) else list(v) if isinstance(v, tuple) else v
    return out


# every dataclass that mirrors a config node: (dataclass, node path, YAML keys that are not fields)
MIRRORS = [(EnvConfig, "env", {"num_envs", "num_threads"}), (RetargetConfig, "dataset.retarget", set()),
           (WristServo, "env.wrist", set())]


@pytest.mark.parametrize("cls,node,extra", MIRRORS, ids=lambda x: getattr(x, "__name__", None))
def test_dataclass_defaults_equal_the_yaml(cls, node, extra):
    """The YAML is the one source of defaults: a dataclass mirroring a config node has the same fields and
    the same defaults (TorchRL's config-store parity test is the model)."""
    yaml = OmegaConf.to_container(OmegaConf.select(compose_config(), node), resolve=True)
    problems = _parity_problems(cls, yaml, extra)
    assert not problems, f"{node}: " + "; ".join(problems)


def _parity_problems(cls, yaml: dict, extra: set) -> list[str]:
    want = _defaults(cls)
    out = [f"YAML-only {k}" for k in sorted(set(yaml) - extra - set(want))]
    out += [f"dataclass-only {k}" for k in sorted(set(want) - set(yaml))]
    for k, v in want.items():
        if k in yaml and not (yaml[k] == pytest.approx(v) if isinstance(v, float) else yaml[k] == v):
            out.append(f"{k}: YAML {yaml[k]!r}, {cls.__name__} {v!r}")
    return out


def test_the_parity_check_names_a_drifted_default_and_a_missing_field():
    @dataclasses.dataclass
    class Drifted:
        kp_pos: float = 1.0
        extra_gain: float = 2.0

    yaml = {"kp_pos": 2000.0}
    assert _parity_problems(Drifted, yaml, set()) == ["dataclass-only extra_gain", "kp_pos: YAML 2000.0, Drifted 1.0"]
    assert _parity_problems(Drifted, {"kp_pos": 1.0, "extra_gain": 2.0}, set()) == []


@pytest.mark.parametrize("override,message", [
    ("reward.w_s=-1", "reward.w_s=-1: must be a number >= 0.0"),
    ("reward.w_g=abc", "reward.w_g='abc': must be a number >= 0.0"),
    ("seed=-5", "seed=-5: must be an integer >= 0"),
    ("reward.sigma=0", "reward.sigma=0: must be a number > 0.0"),
    ("env.num_envs=0", "env.num_envs=0: must be an integer >= 1"),
    ("algo.gamma=1.5", "algo.gamma=1.5: must be a number > 0.0 and <= 1.0"),
    ("algo.residual.smoothing=1.0", "algo.residual.smoothing=1.0: must be a number >= 0.0 and < 1.0"),
    ("reward.terms.wrist_pos.weight=x", "reward.terms.wrist_pos.weight='x': must be a number"),
    ("base=imitator", "base=imitator needs base.checkpoint"),
    ("algo.minibatches=5000", "algo.minibatches=5000: must be at most the batch's frames"),
    ("+env.bogus=1", "env: unknown option"),
    ("dataset.retarget.depth_gain=-0.1", "dataset.retarget.depth_gain=-0.1: must be a number >= 0.0"),
    ("env.finger_force_limit=[13,7,7]", "env.finger_force_limit must be 5 forces"),
])
def test_config_values_are_checked_before_any_data_is_prepared(override, message):
    from tactiskill.checks import check_config

    check_config(compose_config([]))  # the default holds
    with pytest.raises((ValueError, KeyError), match=re.escape(message)):
        check_config(compose_config([override]))


def test_the_bimanual_robot_attracts_the_pressing_segments_and_an_override_restores_the_pads_alone():
    """robot=inspire_bimanual refines its references with the palm and proximal links where the glove
    presses (dataset.retarget.segment_weight / transfer_weight 1); single hands keep the paper's pads-only
    refinement; a dataset.retarget override wins over the robot's default."""
    r = lambda *o: OmegaConf.to_container(compose_config(list(o)).dataset.retarget, resolve=True)
    single, both = r(), r("robot=inspire_bimanual")
    assert (single["segment_weight"], single["transfer_weight"]) == (0.0, 0.0)
    assert (both["segment_weight"], both["transfer_weight"]) == (1.0, 1.0)
    assert {k: v for k, v in both.items() if k not in ("segment_weight", "transfer_weight")} == \
        {k: v for k, v in single.items() if k not in ("segment_weight", "transfer_weight")}
    paper = r("robot=inspire_bimanual", "dataset.retarget.segment_weight=0", "dataset.retarget.transfer_weight=0")
    assert paper == single
    assert r("robot=inspire_bimanual", "dataset=bench")["segment_weight"] == 1.0
