"""``make_env``: compose the Hydra config and build the transformed tracking env.

    env = tactiskill.make_env(["robot=inspire_bimanual", "reward=no_safety"], num_envs=64)
"""

from __future__ import annotations

import logging
from dataclasses import fields
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import Compose, InitTracker, TransformedEnv

from .. import keys as K
from ..config import compose_config
from ..data.dataset import TactiDexDataset
from ..data.default import ensure_default_dataset
from ..retarget.cache import cache_key, fingerprint
from ..retarget.depth import joint_layout
from ..retarget.process import default_workers, process_dataset, process_missing
from ..retarget.retarget import RetargetConfig
from ..rewards.composer import RewardComposer
from .demos import build_bank
from .force_seek import ForceSeek, force_settings
from .grasp_search import SearchConfig, apply_searched, search_env_config, search_key
from ..sim.inspire import joint_names
from ..sim.objects import cache_dir
from ..sim.scene import WristServo
from .config import EnvConfig
from .tracking_env import HandObjectTrackingEnv
from .transforms import observation_transforms

log = logging.getLogger(__name__)
SIDE_CODE = {("right",): "RH", ("left",): "LH", ("right", "left"): "BiH"}


def _known_options(raw: dict, cls, node: str, extra=frozenset()) -> set[str]:
    """The fields of dataclass ``cls``; raises naming ``node`` if ``raw`` has an option that is none of them
    (nor of ``extra``)."""
    allowed = {f.name for f in fields(cls)}
    unknown = set(raw) - allowed - set(extra)
    if unknown:
        raise KeyError(f"{node}: unknown option(s) {sorted(unknown)}; known: {sorted(allowed)}")
    return allowed


def env_config(cfg: DictConfig) -> EnvConfig:
    raw = OmegaConf.to_container(cfg.env, resolve=True)
    allowed = _known_options(raw, EnvConfig, "env", extra={"num_envs", "num_threads"})
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in raw.items() if k in allowed}
    if "wrist" in kw:
        kw["wrist"] = WristServo(**kw["wrist"])
    return EnvConfig(**kw)


def dataset_root(cfg: DictConfig) -> Path:
    d = cfg.dataset
    if d.root:
        return Path(d.root)
    holdout = d.get("holdout")
    return ensure_default_dataset(int(d.num_sequences), int(d.seed), holdout=None if holdout is None else int(holdout),
                                  balance=bool(d.get("balance", False)), version=d.get("version"))


def split_ids(cfg: DictConfig, split: str | None = None) -> tuple[TactiDexDataset, list[str]]:
    """The dataset (restricted to ``split``, default ``dataset.split``) and its sequences whose hands match
    the robot (RH/LH single, BiH bimanual), or ``dataset.sequences``."""
    d = cfg.dataset
    root = dataset_root(cfg)
    ds = TactiDexDataset(root, split=split or d.split)
    want = SIDE_CODE[tuple(cfg.robot.hands)]
    ids = list(d.sequences) if d.sequences else [e["id"] for e in ds.entries if e["side"] == want]
    if d.max_sequences:
        ids = ids[: int(d.max_sequences)]
    if not ids:
        raise ValueError(f"dataset: no {want} sequences in split {split or d.split!r} of {root}")
    return ds, ids


def _retarget(cfg: DictConfig) -> tuple[RetargetConfig, int]:
    d = cfg.dataset
    return RetargetConfig(**OmegaConf.to_container(d.retarget, resolve=True)), int(d.workers or default_workers())


def prepare_splits(cfg: DictConfig, splits) -> dict | None:
    """Retarget into the cache every uncached sequence the listed splits use (None: ``dataset.split``),
    all of them in one pool of ``dataset.workers`` processes, so a small split does not run alone; returns
    their references' :func:`~tactiskill.retarget.cache.fingerprint` (None: no sequences)."""
    ids, ds = [], None
    for split in splits:
        try:
            ds, some = split_ids(cfg, split)
        except ValueError:  # an empty split fails where it is used, with its own message
            continue
        ids += [i for i in some if i not in ids]
    if ds is None:
        return None
    rcfg, workers = _retarget(cfg)
    whole = TactiDexDataset(ds.root)  # the whole dataset: ids span splits
    process_missing(whole, ids, rcfg, workers)
    return fingerprint(whole, ids, rcfg)


def load_demos(cfg: DictConfig, split: str | None = None):
    """Processed demos of the split whose hands match the robot (see :func:`split_ids`)."""
    ds, ids = split_ids(cfg, split)
    rcfg, workers = _retarget(cfg)
    demos = [demo for demo, _, _ in process_dataset(ds, rcfg, ids, workers=workers)]
    return ds, demos


def manifest_objects(bank, ds) -> None:
    """Mesh (at its manifest scale), mass and friction of every object as the dataset's manifest says now
    (editing a mass or a friction needs no new retargeting; a new scale is a new mesh, hence a new cache key)."""
    for name in bank.all_objects:
        entry = ds.objects[name]
        bank.obj_mesh[name] = str(ds.object_mesh(name))
        bank.obj_mass[name] = ds.object_mass(name)
        bank.obj_friction[name] = None if entry.get("friction") is None else float(entry["friction"])


def searched_grasps(cfg: DictConfig, ds, demos, bank, ecfg: EnvConfig, reward) -> None:
    """With ``dataset.grasp_search.iters > 0``, every demo's reference in ``bank`` moved by its offset searched
    in the physics (:mod:`.grasp_search`; cached next to the processed demos)."""
    raw = OmegaConf.to_container(cfg.dataset.get("grasp_search") or {}, resolve=True)
    _known_options(raw, SearchConfig, "dataset.grasp_search")
    scfg = SearchConfig(**raw)
    if not scfg.iters:
        return
    rcfg, _ = _retarget(cfg)
    secfg = search_env_config(ecfg)
    law = search_force_law(cfg, scfg)
    keys = [[search_key(cache_key(ds, demo.sequence_id, rcfg), run, secfg, search_extra(bank, d, rcfg, law))
             for run in scfg.runs()] for d, demo in enumerate(demos)]

    def make_search_env(d: int, seed: int) -> HandObjectTrackingEnv:
        b = build_bank([demos[d]] * scfg.samples, bank.sides, joint_names(), mesh_root=ds.root)
        manifest_objects(b, ds)
        return HandObjectTrackingEnv(b, scfg.samples, reward, secfg, seed=seed, num_threads=cfg.env.num_threads)

    finger, flex = joint_layout(joint_names())
    apply_searched(bank, scfg, keys, make_search_env, torch.from_numpy(finger), torch.from_numpy(flex).float(),
                   float(demos[0].rate_hz), cache_dir() / "grasp_search", law)


def search_extra(bank, d: int, rcfg: RetargetConfig, law: ForceSeek | None) -> dict:
    """What demo ``d``'s search depends on beyond its processed demo and the settings: the retargeting, the mass
    and friction of its own objects (not the rest of the bank's, so that its key does not change with the
    sequences beside it) and the force base's law."""
    names = sorted(bank.demo_objects[d])
    extra = {"retarget": rcfg.to_dict(), "mass": {n: bank.obj_mass[n] for n in names},
             "friction": {n: bank.obj_friction[n] for n in names}}
    if law is not None:
        extra["force"] = law.to_dict()
    return extra


def search_force_law(cfg: DictConfig, scfg: SearchConfig) -> ForceSeek | None:
    """The force base's law the search rolls out with ``dataset.grasp_search.base=force``: the run's
    ``base=force`` settings (the rest of ``conf/base/force.yaml``), so that the references are searched for the
    base that replays them; None for the replay."""
    if scfg.base != "force":
        return None
    if cfg.base.kind != "force":
        raise ValueError(f"dataset.grasp_search.base=force searches the references for the force base; the run's base is "
                         f"{cfg.base.kind!r} (add base=force, or leave dataset.grasp_search.base=replay)")
    try:
        return ForceSeek(**force_settings(OmegaConf.to_container(cfg.base, resolve=True)))
    except TypeError as exc:
        raise ValueError(f"base: {exc}") from None


def make_env(overrides=None, num_envs: int | None = None, cfg: DictConfig | None = None, split: str | None = None,
             eval_mode: bool = False, seed: int | None = None, per_demo: bool = False) -> TransformedEnv:
    """Build the transformed env from the composed config (``overrides`` are Hydra override strings).

    ``eval_mode``: every episode starts at frame 0 (no RSI); ``per_demo``: one world per sequence."""
    cfg = cfg if cfg is not None else compose_config(overrides)
    ds, demos = load_demos(cfg, split)
    sides = tuple(cfg.robot.hands)
    bank = build_bank(demos, sides, joint_names(), mesh_root=ds.root)
    manifest_objects(bank, ds)
    reward = RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True))
    ecfg = env_config(cfg)
    searched_grasps(cfg, ds, demos, bank, ecfg, reward)
    if eval_mode:  # frame 0; missed contact is a training-shaping rule, not an evaluation failure
        ecfg.rsi = False
        ecfg.missed_contact = False
    n = bank.num_demos if per_demo else int(num_envs or cfg.env.num_envs)
    base = HandObjectTrackingEnv(bank, n, reward, ecfg, seed=int(cfg.seed if seed is None else seed),
                                 num_threads=cfg.env.num_threads)
    obs = cfg.obs
    # the transforms read the env's bank: on the env's device
    env = TransformedEnv(base, Compose(*observation_transforms(base.bank, obs.actor, obs.critic, int(obs.future_horizon)),
                                               InitTracker(init_key=K.IS_INIT)))
    env.mj_model = base.mj_model
    return env
