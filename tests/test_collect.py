"""Collection overlapping the update (``algo.collector.overlap``): the batches a TorchRL collector gives
in turn with the update, one update late, deterministically; a collection process that dies is an error."""

from pathlib import Path

import pytest
import torch

from tactiskill.collect import OverlapCollector, make_collector
from tactiskill.config import compose_config
from tactiskill.envs.factory import make_env
from tactiskill.policies.factory import build_policy
from .conftest import CHEAP

pytestmark = pytest.mark.slow  # a collection process per test


def _setup(synth_root, overlap: bool):
    cfg = compose_config([f"dataset.root={synth_root}", "dataset.split=null", "env.num_envs=4", "algo.horizon=8",
                          f"algo.collector.overlap={str(overlap).lower()}", *CHEAP])
    env = make_env(cfg=cfg, seed=0)
    torch.manual_seed(0)  # the same initial weights in every mode
    policy, actor, _ = build_policy(cfg, env)
    return cfg, env, policy, actor


def _weights(actor, k: int) -> None:
    """A stand-in for the k-th update: moves the residual mean's bias so that actions and log-probs change."""
    with torch.no_grad():
        bias = [p for n, p in actor.named_parameters() if n.endswith("net.6.bias")][0]
        bias.copy_(torch.full_like(bias, 0.5 * k))


def test_overlap_gives_the_in_turn_batches_one_update_late(synth_root):
    """In turn: b0 with W0, b1 with W1, b2 with W2. Overlapping: b0 with W0, b1 with W1 (the overlap starts
    after the first update_policy_weights_), b2 with W1 although the weights are W2 by the time it is read.
    So the overlapping b2 equals the in-turn b2 collected with W1, and not the one collected with W2."""
    out = {}
    for mode, lag in (("turn_w2", False), ("turn_w1", True), ("overlap", None)):
        cfg, env, policy, actor = _setup(synth_root, mode == "overlap")
        _weights(actor, 0)
        torch.manual_seed(7)
        col = make_collector(cfg, env, policy, 32, actor)
        assert isinstance(col, OverlapCollector) == (mode == "overlap")
        it, batches = iter(col), []
        batches.append(next(it).clone())
        _weights(actor, 1)
        col.update_policy_weights_()
        batches.append(next(it).clone())
        if mode == "overlap" or not lag:  # the update between b1 and b2 (in turn_w1 it comes too late)
            _weights(actor, 2)
        col.update_policy_weights_()
        batches.append(next(it).clone())
        col.shutdown()
        env.close()
        out[mode] = batches
    keys = ("action", "residual_log_prob", ("next", "reward"), ("next", "observation"))
    for i in range(3):
        for k in keys:
            assert torch.equal(out["overlap"][i][k], out["turn_w1"][i][k]), (i, k)
    assert not torch.equal(out["overlap"][2]["action"], out["turn_w2"][2]["action"])
    assert torch.equal(out["overlap"][1]["action"], out["turn_w2"][1]["action"])


def test_a_collection_process_that_dies_is_an_error_not_a_hang(synth_root):
    cfg, env, policy, actor = _setup(synth_root, True)
    col = make_collector(cfg, env, policy, 32, actor)
    it = iter(col)
    next(it)
    col._proc.kill()
    col._proc.join()
    with pytest.raises(RuntimeError, match="collection process .*died with exit code"):
        next(it)
    col.shutdown()
    env.close()


def test_overlap_needs_one_cpu_collection_process(synth_root):
    cfg, env, policy, actor = _setup(synth_root, True)
    cfg.algo.collector.workers = 2
    with pytest.raises(ValueError, match="overlap=true runs one collection process"):
        make_collector(cfg, env, policy, 32, actor)
    env.close()


def test_the_collection_process_ends_when_the_training_process_is_killed(synth_root, tmp_path):
    """A SIGKILLed training process cannot stop its collection process; that one notices and ends itself."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "train_side.py"
    script.write_text(f"""
import sys, time, torch
sys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})
from tests.test_collect import _setup
from tactiskill.collect import make_collector
if __name__ == "__main__":  # the collection process is spawned: it imports this file
    cfg, env, policy, actor = _setup({str(synth_root)!r}, True)
    col = make_collector(cfg, env, policy, 32, actor)
    next(iter(col))
    print("collector pid", col._proc.pid, flush=True)
    time.sleep(600)
""")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])})
    line = ""
    while not line.startswith("collector pid"):  # (retargeting progress may come first)
        line = proc.stdout.readline()
        assert line, "the training side ended before starting its collector"
    child = int(line.split()[-1])
    assert os.path.exists(f"/proc/{child}")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 20
    while time.time() < deadline and _running(child):
        time.sleep(0.5)
    assert not _running(child), "the collection process outlived the killed training process"


def _running(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
