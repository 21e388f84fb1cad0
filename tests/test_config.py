"""Every option of every config group composes, and reward ablations inherit from `full`."""

from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tactiskill.envs.factory import CONF_DIR, compose_config, env_config
from tactiskill.rewards.composer import RewardComposer

GROUPS = {p.name: sorted(q.stem for q in p.glob("*.yaml")) for p in Path(CONF_DIR).iterdir() if p.is_dir()}


@pytest.mark.parametrize("group,option", [(g, o) for g, opts in sorted(GROUPS.items()) for o in opts])
def test_every_option_composes(group, option):
    cfg = compose_config([f"{'+' if group == 'sweep' else ''}{group}={option}"])  # sweeps are opt-in
    OmegaConf.to_container(cfg, resolve=True)  # every interpolation resolves
    env_config(cfg)
    RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True))


def test_ablations_change_only_what_they_remove():
    full = OmegaConf.to_container(compose_config(["reward=full"]).reward, resolve=True)
    for name, removed in (("no_bonus", "guidance"), ("no_align", "alignment"), ("no_safety", "safety")):
        r = OmegaConf.to_container(compose_config([f"reward={name}"]).reward, resolve=True)
        assert r["terms"][removed] is None
        assert {k: v for k, v in r["terms"].items() if k != removed} == \
               {k: v for k, v in full["terms"].items() if k != removed}


def test_tactile_weights_are_top_level_overrides():
    cfg = compose_config(["reward.w_g=1.2", "reward.w_s=0.0"])
    terms = RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True)).terms
    assert terms["guidance"][1] == 1.2 and "safety" not in terms
