"""Saved run configs of older schemas migrate, in one place, to the config the code reads today."""

import copy
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from tactiskill.config import compose_config
from tactiskill.migrate import CONFIG_VERSION, migrate_config


def _current() -> dict:
    return OmegaConf.to_container(compose_config(), resolve=True)


def _ran_on_v3(c: dict) -> dict:
    """``c`` as a run before config_version 7 is today: it trained on synthetic data version 3."""
    out = copy.deepcopy(c)
    out["dataset"]["version"] = 3
    return out


# the options each config_version added, which a config saved before it lacks
ADDED_IN = {12: [("dataset", "grasp_search", "base")],
            11: [("dataset", "grasp_search", k) for k in ("yaw_std", "yaw_max", "restarts")],
            10: [("dataset", "grasp_search")], 9: [("algo", "collector", "overlap")],
            8: [("dataset", "retarget", "opposition_weight")],
            7: [("dataset", "version")], 6: [("dataset", "retarget", "segment_regions")],
            5: [("dataset", "retarget", "segment_threshold")], 4: [("device",), ("env", "warp_nconmax"), ("env", "warp_njmax")],
            3: [("env", "backend"), ("env", "warp_device"), ("dataset", "holdout"), ("dataset", "balance")]}


def _as_version(c: dict, version: int) -> dict:
    """The current default config as a run at config_version ``version`` (>= 2) saved it."""
    old = copy.deepcopy(c)
    old["config_version"] = version
    for added in range(CONFIG_VERSION, version, -1):
        for path in ADDED_IN[added]:
            node = old
            for k in path[:-1]:
                node = node[k]
            del node[path[-1]]
    return old


def _as_version_1(c: dict) -> dict:
    """The current default config as a run before config_version 2 saved it."""
    old = _as_version(c, 2)
    del old["config_version"]
    r = old["algo"]["residual"]
    old["env"]["residual_smoothing"] = r.pop("smoothing")
    old["env"]["replay_grip"], old["base"]["grip"] = 0.0, 0.0
    r.update(grip_scale=0.0, noise_rho=0.0, gate_floor=0.0)
    a = old["algo"]
    a["frames_per_batch"] = old["env"]["num_envs"] * a.pop("horizon")
    a["minibatch"] = a["frames_per_batch"] // a.pop("minibatches")
    return old


def test_the_current_config_is_version_12_and_migrates_to_itself():
    c = _current()
    assert c["config_version"] == CONFIG_VERSION == 12
    assert migrate_config(c) == c


def test_a_version_10_grasp_search_did_not_turn_the_thumb_yaw_and_ran_once():
    c = _current()
    assert migrate_config(_as_version(c, 10)) == c
    on = _as_version(c, 10)
    on["dataset"]["grasp_search"]["iters"] = 6
    node = migrate_config(on)["dataset"]["grasp_search"]
    assert node["yaw_std"] == 0.0 and node["yaw_max"] == 0.4 and node["restarts"] == 1 and node["iters"] == 6


def test_a_version_11_grasp_search_rolled_out_the_replay():
    c = _current()
    assert c["dataset"]["grasp_search"]["base"] == "replay"
    old = _as_version(c, 11)
    assert "base" not in old["dataset"]["grasp_search"]
    assert migrate_config(old) == c


def test_a_version_8_config_collected_and_updated_in_turn():
    """Before algo.collector.overlap collection and update ran in turn: false, today's default."""
    c = _current()
    assert c["algo"]["collector"]["overlap"] is False
    assert migrate_config(_as_version(c, 8)) == c


def test_a_version_7_config_had_no_opposition_term():
    """Before dataset.retarget.opposition_weight the refinement had no opposition term: 0, today's default."""
    c = _current()
    assert c["dataset"]["retarget"]["opposition_weight"] == 0.0
    assert migrate_config(_as_version(c, 7)) == c


def test_a_version_6_config_trained_on_data_version_3():
    """Before dataset.version every run's data was the synthetic version 3 (today's default is 4)."""
    c = _current()
    assert c["dataset"]["version"] == 4 and compose_config(["dataset=bench"]).dataset.version == 3
    assert migrate_config(_as_version(c, 6)) == _ran_on_v3(c)


def test_a_version_5_config_becomes_todays():
    """Before segment_regions the segment terms attracted every region's links: None, today's default."""
    c = _current()
    assert migrate_config(_as_version(c, 5)) == _ran_on_v3(c)


def test_a_version_3_config_becomes_todays_and_a_warp_run_keeps_mujoco_warps_buffers():
    """Before the device and buffer options every run trained on the CPU; a CPU-backend run compares
    equal to today's default (a relaunched sweep continues it), a Warp run gets MuJoCo Warp's own sizes."""
    c = _current()
    assert migrate_config(_as_version(c, 3)) == _ran_on_v3(c)
    old = _as_version(c, 3)
    old["env"]["backend"] = "warp"
    new = migrate_config(old)
    assert new["device"] == "cpu" and new["env"]["warp_nconmax"] is None and new["env"]["warp_njmax"] is None


def test_a_version_2_config_becomes_todays():
    """A run from before the backend and data options compares equal to today's default (a relaunched
    sweep continues it) and rebuilds as it ran: the rollout backend, the ~10 % split, no balance."""
    c = _current()
    old = _as_version(c, 2)
    assert "backend" not in old["env"]
    assert migrate_config(old) == _ran_on_v3(c)


def test_a_version_1_config_becomes_todays():
    c = _current()
    old = _as_version_1(c)
    assert old["algo"]["frames_per_batch"] == 2048 and old["algo"]["minibatch"] == 512
    assert migrate_config(old) == _ran_on_v3(c)


def test_a_config_from_before_the_options_gets_what_the_code_then_assumed():
    old = _as_version_1(_current())
    del old["env"]["residual_smoothing"]
    for k in ("gate", "gate_distance"):
        del old["algo"]["residual"][k]
    del old["algo"]["kl_estimator"], old["algo"]["residual_l2_gate"]
    new = migrate_config(old)
    assert new["algo"]["residual"]["smoothing"] == 0.0 and new["algo"]["residual"]["gate"] == "none"
    assert new["algo"]["kl_estimator"] == "sample" and new["algo"]["residual_l2_gate"] == "all"


@pytest.mark.parametrize("path", [("env", "replay_grip"), ("base", "grip"), ("algo", "residual", "grip_scale"),
                                  ("algo", "residual", "noise_rho"), ("algo", "residual", "gate_floor")])
def test_a_run_that_used_a_removed_option_is_refused_by_name(path):
    old = _as_version_1(_current())
    node = old
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = 0.15
    with pytest.raises(ValueError, match=".".join(path) + "=0.15"):
        migrate_config(old)


def test_a_batch_that_is_not_whole_steps_and_a_newer_schema_are_refused():
    old = _as_version_1(_current())
    old["algo"]["frames_per_batch"] = 2000
    with pytest.raises(ValueError, match="algo.frames_per_batch=2000"):
        migrate_config(old)
    with pytest.raises(ValueError, match=f"config_version {CONFIG_VERSION + 1} is newer"):
        migrate_config({**_current(), "config_version": CONFIG_VERSION + 1})


ARCHIVE = Path(__file__).resolve().parents[1] / "docs" / "results" / "ablation" / "runs"


@pytest.mark.parametrize("run", sorted(p.name for p in ARCHIVE.iterdir()) if ARCHIVE.is_dir() else [])
def test_the_studys_archived_runs_are_todays_config_of_their_overrides(run):
    """A relaunched ablation sweep skips an archived run only if its saved config, migrated, equals today's
    composition of the same overrides: a new option without its migration would make the study start over."""
    import json

    from tactiskill.__main__ import same_run

    saved = OmegaConf.to_container(OmegaConf.load(ARCHIVE / run / "config.yaml"))
    overrides = json.loads((ARCHIVE / run / "provenance.json").read_text())["overrides"]
    assert same_run(saved, compose_config(overrides)), run
