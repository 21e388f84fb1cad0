"""Training end to end as a user runs it (tiny budgets, subprocesses): single and bimanual, every
reward term logged, kill -9 and resume, the exported policy."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from tactiskill import checkpoint as C
from tactiskill import keys as K
from tactiskill.config import compose_config
from tactiskill.policies.actor import actor_from_export
from tactiskill.rewards.composer import RewardComposer
from .conftest import CHEAP

pytestmark = pytest.mark.slow  # subprocess trainings
ROOT = Path(__file__).resolve().parents[1]
TINY = ["experiment=smoke", "env.num_envs=8", "algo.horizon=16", "algo.minibatches=2", "algo.epochs=2",
        "dataset.split=train", "dataset.max_sequences=2", "experiment.eval_splits=[eval]", *CHEAP]


def _run(args, timeout=600, **kw):
    return subprocess.run([sys.executable, "-m", "tactiskill", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "WANDB_SILENT": "true"}, **kw)


def metrics_rows(run: Path) -> list[dict]:
    with (run / "eval" / "episodes.csv").open() as f:
        return [{**r, "steps": int(r["steps"])} for r in csv.DictReader(f)]


def _csv(run: Path, name: str) -> list[tuple[int, float]]:
    path = run / "logs" / "csv" / "scalars" / f"{name}.csv"
    return [(int(a), float(b)) for a, b in (line.split(",") for line in path.read_text().split())]


@pytest.mark.parametrize("robot", ["inspire", "inspire_bimanual"])
def test_main_trains_evaluates_and_logs_every_term(tmp_path, synth_root, robot):
    run = tmp_path / "run"
    proc = _run([f"robot={robot}", f"dataset.root={synth_root}", "logger=csv", "experiment.total_frames=256",
                 *TINY, f"hydra.run.dir={run}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    cfg = compose_config([f"robot={robot}"])
    terms = RewardComposer(OmegaConf.to_container(cfg.reward.terms, resolve=True)).active_terms
    for t in terms:  # one reward/<name> curve per enabled term, with a finite value per iteration
        rows = _csv(run, f"reward/{t}")
        assert len(rows) == 2 and all(abs(v) < 1e6 for _, v in rows), t
    assert [s for s, _ in _csv(run, "reward/total")] == [128, 256]
    metrics = json.loads((run / "eval" / "metrics.json").read_text())
    for method in ("policy", "base"):
        m = metrics[method]["eval"]
        assert 0.0 <= m["success_kin"] <= 1.0 and m["ote_t"] >= 0.0 and 0.0 <= m["contact_f1"] <= 1.0
        matched = metrics["matched"]["eval"][method]  # the same metrics over the frames both executed
        assert set(matched) == {"ote_t", "ote_r", "mpjpe", "tip_err", "mpjpe_ref", "tip_err_ref", "mtfe", "contact_f1"}
        assert matched["ote_t"] >= 0.0
    rows = metrics_rows(run)
    mean_steps = [sum(r["steps"] for r in rows if r["method"] == m) / sum(r["method"] == m for r in rows)
                  for m in ("policy", "base")]
    assert 1 <= metrics["matched"]["eval"]["frames"] <= min(mean_steps)  # a mean of per-sequence minima
    assert (run / "eval" / "episodes.csv").read_text().count("\n") >= 3  # header + policy + base rows
    assert list((run / "eval" / "plots").glob("forces_eval_*.png"))
    ckpt = C.load(run / C.CHECKPOINT)
    assert ckpt["frames"] == 256 and ckpt["iteration"] == 2
    # provenance: commit, dirty flag, overrides, host and package versions in config.yaml and metrics.json
    saved = OmegaConf.load(run / "config.yaml")
    for prov in (saved.provenance, metrics["provenance"]):
        assert {"commit", "dirty", "overrides", "host", "python", "packages"} <= set(prov)
        assert prov["packages"]["torch"] and prov["packages"]["mujoco"]
        assert prov["cpu"]["machine"] and prov["cpu"]["torch"] in ("DEFAULT", "AVX2", "AVX512", "ZVECTOR", "VSX", None)
    assert f"robot={robot}" in saved.provenance.overrides and saved.seed == 0
    # the references the run rests on: its sequences' cache keys and contents, in the run dir and the metrics
    inputs = json.loads((run / "inputs.json").read_text())
    assert metrics["inputs"] == inputs and inputs["sequences"] >= 1
    assert all(len(inputs[k]) == 64 and int(inputs[k], 16) >= 0 for k in ("inputs", "references"))


def test_export_has_no_critic_and_runs_on_actor_keys_only(tmp_path, synth_root):
    run = tmp_path / "run"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "experiment.total_frames=128", *TINY, f"hydra.run.dir={run}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    export = C.load_export(run)
    assert "critic" not in export and not any(k in K.PRIVILEGED_KEYS for k in export["obs"]["actor"])
    actor = actor_from_export(export)
    from tensordict import TensorDict

    td = TensorDict({K.OBSERVATION: torch.zeros(3, export["obs_dim"]), K.BASE_ACTION: torch.zeros(3, 18)}, [3])
    out = actor(td)  # no critic_observation / privileged key needed
    assert out[K.RESIDUAL].shape == (3, 12)
    with pytest.raises(ValueError, match="not a readable tactiskill file"):
        bad = tmp_path / "bad.pt"
        bad.write_bytes(b"garbage")
        C.load_export(bad)


def test_sigkill_then_resume_continues_the_same_run(tmp_path, synth_root):
    run = tmp_path / "run"
    args = [f"dataset.root={synth_root}", "logger=wandb", "experiment.total_frames=5120", *TINY, "experiment.video=true",
            "experiment.checkpoint_every=1", f"hydra.run.dir={run}"]
    err = open(tmp_path / "stderr.log", "w")  # a file, not a pipe: a full pipe would block the run
    proc = subprocess.Popen([sys.executable, "-m", "tactiskill", *args], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=err, env={**os.environ, "WANDB_SILENT": "true"})
    ckpt_path = run / C.CHECKPOINT
    deadline = time.time() + 500
    it = 0
    while time.time() < deadline and proc.poll() is None:
        if ckpt_path.is_file():
            it = C.load(ckpt_path)["iteration"]
            if it >= 3:
                break
        time.sleep(0.2)
    assert proc.poll() is None, f"run ended before it could be killed: {(tmp_path / 'stderr.log').read_text()[-2000:]}"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed = C.load(ckpt_path)  # the checkpoint survived the kill intact
    logged = max(s for s, _ in _csv(run, "reward/total"))
    assert logged - killed["frames"] <= 128  # lost at most one checkpoint interval (one iteration)
    stale = run / "checkpoints" / ".latest.pt.abc.tmp"  # what a kill during a checkpoint write leaves
    stale.write_bytes(b"partial")
    new = _run([f"dataset.root={synth_root}", "logger=csv", *TINY, f"hydra.run.dir={run}"])  # a new run, same dir
    assert new.returncode != 0 and "already holds a run" in new.stderr, new.stderr[-2000:]
    group = _run([f"resume={run}", "reward=no_safety"])
    assert group.returncode != 0 and "chooses a config group" in group.stderr, group.stderr[-2000:]
    res = _run([f"resume={run}", "experiment.total_frames=5376"], timeout=900)  # resume, two iterations longer
    assert res.returncode == 0, res.stderr[-3000:]
    assert not stale.exists() and not (run / ".lock").exists()
    # Hydra logged the resume into the run itself, keeping the run's own .hydra/ record
    assert "logger=wandb" in (run / ".hydra" / "overrides.yaml").read_text()
    assert f"resume={run}" in (run / ".hydra_resume" / "overrides.yaml").read_text()
    final = C.load(ckpt_path)
    assert final["frames"] == 5376 and final["run_id"] == killed["run_id"]
    steps = [s for s, _ in _csv(run, "reward/total")]
    assert steps[-1] == 5376 and min(steps) == 128  # one log, both processes
    assert len(steps) == len(set(steps))  # the steps logged after the checkpoint were cut, not logged twice
    resumed = [s for s in steps if s > killed["frames"]]
    assert resumed[0] == killed["frames"] + 128
    offline = list((run / "logs" / "wandb").glob(f"offline-run-*-{killed['run_id']}"))
    assert len(offline) >= 1  # W&B continued the same run id
    assert list((run / "eval").glob("video_eval_*.mp4"))  # rendered headless, and logged to W&B without error
    strip = next((run / "eval").glob("frames_eval_*.png"))  # six frames of it, reference | robot
    from PIL import Image

    assert Image.open(strip).size[1] > 5 * 240 * 0.9
    assert list(run.glob("logs/wandb/offline-run-*/files/media/videos/eval/*.mp4"))


def test_a_relaunched_sweep_skips_its_evaluated_runs_and_continues_the_others(tmp_path, synth_root):
    """A study spans interruptions: the same sweep relaunched into its directory leaves an evaluated run
    alone (not retrained, not re-evaluated), continues one that lost its evaluation from its checkpoint,
    and still refuses a job of another config into a held directory."""
    sweep = tmp_path / "sweep"
    args = ["-m", "seed=0,1", f"dataset.root={synth_root}", "logger=csv", "experiment.total_frames=256", *TINY,
            f"hydra.sweep.dir={sweep}", "hydra.sweep.subdir=s${seed}"]
    first = _run(args)
    assert first.returncode == 0, first.stderr[-3000:]
    done, cut = sweep / "s0" / "eval" / "metrics.json", sweep / "s1"
    stamp, frames = done.stat().st_mtime_ns, C.load(cut / C.CHECKPOINT)["frames"]
    import shutil

    shutil.rmtree(cut / "eval")  # killed during its evaluation
    again = _run(args)
    assert again.returncode == 0, again.stderr[-3000:]
    assert done.stat().st_mtime_ns == stamp  # untouched
    assert "already finished and evaluated; skipped" in (sweep / "s0" / "tactiskill.log").read_text()
    assert "continues from its checkpoint" in (cut / "tactiskill.log").read_text()
    assert (cut / "eval" / "metrics.json").is_file() and C.load(cut / C.CHECKPOINT)["frames"] == frames
    for heavy in ("checkpoints", "policy.pt", "logs"):  # s0 archived: its config and evaluation alone
        path = sweep / "s0" / heavy
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    third = _run(args)
    assert third.returncode == 0, third.stderr[-3000:]
    assert done.stat().st_mtime_ns == stamp and not (sweep / "s0" / C.CHECKPOINT).exists()  # not retrained
    other = _run([*args, "reward.w_a=2.0"])  # another config into the same run directories
    assert other.returncode != 0 and "already holds a run" in other.stderr, other.stderr[-2000:]


def test_stage1_imitator_then_residual_over_it(tmp_path, synth_root):
    stage1 = tmp_path / "stage1"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "algo=imitator", "experiment.total_frames=128", *TINY,
                 f"hydra.run.dir={stage1}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    export = C.load_export(stage1)
    assert export["stage"] == "imitator" and export["residual"]["wrist"] is True
    assert not (stage1 / "logs" / "csv" / "scalars" / "reward" / "object_pos.csv").exists()  # hand-only reward
    stage2 = tmp_path / "stage2"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "base=imitator", f"base.checkpoint={stage1}",
                 "experiment.total_frames=128", *TINY, f"hydra.run.dir={stage2}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert C.load_export(stage2)["base"] == "imitator"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "base=imitator", "experiment.total_frames=128", *TINY,
                 f"hydra.run.dir={tmp_path / 'nockpt'}"])
    assert proc.returncode != 0 and "base.checkpoint" in proc.stderr


def test_multiprocess_collection(tmp_path, synth_root):
    run = tmp_path / "run"
    proc = _run([f"dataset.root={synth_root}", "logger=csv", "algo.collector.workers=2", "env.num_envs=8",
                 "experiment.total_frames=256", *TINY, f"hydra.run.dir={run}"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert C.load(run / C.CHECKPOINT)["frames"] == 256
    assert [s for s, _ in _csv(run, "reward/total")] == [128, 256]


# joint -> finger layout of one hand's 12 finger joints (names only carry the finger)


def test_wandb_runs_are_named_by_their_overrides_and_tagged():
    from tactiskill.loggers import run_name, run_tags

    cfg = compose_config(["reward=no_safety", "seed=2", "+optuna.trial=7"])
    ovs = ["reward=no_safety", "env.num_envs=32", "seed=2", "logger=csv", "hydra.run.dir=/x", "+optuna.trial=7",
           "experiment.video=false"]
    assert run_name(cfg, ovs) == "reward=no_safety,env.num_envs=32-s2"
    assert run_name(cfg, []) == "quickstart-no_safety-inspire-s2"
    assert run_tags(cfg, "ablation-2026") == ["robot=inspire", "reward=no_safety", "base=replay", "sweep=ablation-2026",
                                              "trial=7"]


def test_overlapping_collection_trains_the_same_run_twice_and_keeps_the_env_state(tmp_path, synth_root):
    """``algo.collector.overlap=true``: two launches of one seed end with the same weights (the collection
    process gets the weights at fixed points), and the checkpoint holds the collecting env's step count
    (the normaliser's batch and two iterations of 16 steps), not the idle training-side env's 0."""
    ckpts = []
    for name in ("a", "b"):
        run = tmp_path / name
        proc = _run([f"dataset.root={synth_root}", "logger=csv", "experiment.total_frames=256", *TINY,
                     "algo.collector.overlap=true", f"hydra.run.dir={run}"])
        assert proc.returncode == 0, proc.stderr[-3000:]
        ckpts.append(C.load(run / C.CHECKPOINT))
    a, b = ckpts
    assert a["frames"] == 256 and a["env_steps"] == b["env_steps"] == 3 * 16
    assert a["actor"].keys() == b["actor"].keys()
    assert all(torch.equal(a["actor"][k], b["actor"][k]) for k in a["actor"])
    assert [s for s, _ in _csv(tmp_path / "a", "train/curriculum")] == [128, 256]
