"""Deployment: protocol frames byte-exact, parser round trip and rejection, command mapping, 12 -> 6
retargeting, the safe player (dry run, clamping, interrupt, device error) and a whole exported
trajectory played to a simulated hand on a pseudo-terminal."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from tactiskill.deploy import inspire_protocol as P
from tactiskill.deploy.commands import CommandMap
from tactiskill.deploy.__main__ import main as deploy_main
from tactiskill.deploy.player import (KEEP, MAX_STEP_CEILING, check_commands, check_play, limit_stream, load_commands,
                                     play)
from tactiskill.deploy.retarget import CoupledHand, retarget_12_to_6
from tactiskill.deploy.sim_hand import SimulatedHand
from tactiskill.deploy.transport import DeviceError, SerialHand
from .conftest import CHEAP

ROOT = Path(__file__).resolve().parents[1]


def test_frames_are_byte_exact():
    # read 6 angles: EB 90 | id 01 | len 04 | cmd 11 | 1546 = 0x060A -> 0A 06 | 12 bytes | sum(01 04 11 0A 06 0C) = 0x32
    assert P.read_registers_frame(P.ANGLE_ACT, 6, hand_id=1) == bytes.fromhex("EB 90 01 04 11 0A 06 0C 32")
    # write 6 x 1000 at 1486 = 0x05CE: len 3 + 12 = 0x0F; checksum (1 + 15 + 18 + 206 + 5 + 6 * 235) & 0xFF = 0x77
    assert P.write_registers_frame(P.ANGLE_SET, [1000] * 6) == bytes.fromhex("EB 90 01 0F 12 CE 05" + "E8 03" * 6 + "77")
    assert P.write_registers_frame(P.ANGLE_SET, [-1] + [0] * 5, hand_id=2)[7:9] == b"\xff\xff"  # -1: don't move
    assert (P.ANGLE_SET, P.FORCE_SET, P.SPEED_SET, P.ANGLE_ACT, P.FORCE_ACT) == (1486, 1498, 1522, 1546, 1582)


def test_response_round_trip_and_rejection():
    data = b"".join(int(v).to_bytes(2, "little") for v in (10, 200, 300, 400, 500, 1000))
    frame = P.response_frame(1, P.CMD_READ, P.ANGLE_ACT, data)
    f = P.parse_frame(frame)
    assert (f.hand_id, f.cmd, f.address, f.values()) == (1, P.CMD_READ, 1546, [10, 200, 300, 400, 500, 1000])
    assert P.parse_frame(P.response_frame(1, P.CMD_READ, P.FORCE_ACT, (-5).to_bytes(2, "little", signed=True))).values(
        signed=True) == [-5]
    bad_cs = frame[:-1] + bytes([(frame[-1] + 1) & 0xFF])
    with pytest.raises(P.ProtocolError, match="checksum"):
        P.parse_frame(bad_cs)
    with pytest.raises(P.ProtocolError, match="header"):
        P.parse_frame(b"\xeb\x90" + frame[2:])
    with pytest.raises(P.ProtocolError, match="length"):
        P.parse_frame(frame[:-2] + frame[-1:])
    with pytest.raises(ValueError, match="16 bits"):
        P.write_registers_frame(P.ANGLE_SET, [70000])


def test_modbus_crc_and_frames():
    assert P.modbus_read_holding(1, 0, 1) == bytes.fromhex("01 03 00 00 00 01 84 0A")  # the textbook vector
    w = P.modbus_write_multiple(1, P.ANGLE_SET, [1000] * 6)
    assert w[:7] == bytes([1, 0x10, 0x05, 0xCE, 0, 6, 12]) and P.crc16(w[:-2]) == int.from_bytes(w[-2:], "little")
    with pytest.raises(P.ProtocolError, match="CRC"):
        P.modbus_parse(w[:-1] + b"\x00")


def test_command_mapping():
    cm = CommandMap()
    assert cm.to_commands(cm.q_max).tolist() == [0] * 6  # fully flexed = closed = 0 (thumb yaw max = opposed)
    assert cm.to_commands(cm.q_min).tolist() == [1000] * 6
    mid = cm.to_commands((cm.q_min + cm.q_max) / 2)
    assert mid.tolist() == [500] * 6
    assert cm.to_commands(cm.q_max + 1.0).tolist() == [0] * 6  # clipped
    inv = CommandMap(thumb_rotation_inverted=True).to_commands(cm.q_max)
    assert inv.tolist() == [0, 0, 0, 0, 0, 1000]
    off = CommandMap(offsets=(10, 0, 0, 0, 0, -10)).to_commands((cm.q_min + cm.q_max) / 2)
    assert off.tolist() == [510, 500, 500, 500, 500, 490]
    np.testing.assert_allclose(cm.to_angles(mid), (cm.q_min + cm.q_max) / 2, atol=2e-3)
    with pytest.raises(ValueError, match="finite"):
        cm.to_commands(np.full(6, np.nan))


def test_retargeting_recovers_a_coupled_trajectory_and_smooths_noise():
    hand = CoupledHand("right")
    t = torch.linspace(0, 1, 40)[:, None]
    q6 = torch.cat([1.2 * t, 1.0 * t, 0.9 * t, 0.8 * t, 0.45 * t, 0.3 + 0.6 * t], 1)
    exact, rep = retarget_12_to_6(hand.expand(q6).numpy(), "right")
    assert rep["tip_err_mm_after"] < 0.5 and np.abs(exact - q6.numpy()).max() < 0.02
    noisy = hand.expand(q6).numpy() + np.random.default_rng(0).normal(0, 0.03, (40, 12)).astype(np.float32)
    _, rep = retarget_12_to_6(noisy, "right")
    assert rep["tip_err_mm_after"] < rep["tip_err_mm_before"]
    assert rep["smooth_after"] < rep["smooth_before"]
    with pytest.raises(ValueError, match="T, 12"):
        retarget_12_to_6(np.zeros((5, 6)), "right")


def test_retargeting_takes_a_coupling_violating_trajectory_close_to_its_fingertips():
    """The paper's objective (sum over fingertips of unsquared distances, W = 50 / 20 / 10): on a 12-DoF
    trajectory whose coupled joints violate the couplings by 0.3 rad, the optimised commands reach at most
    40 % of the anchor initialisation's mean fingertip error (the squared, finger-averaged loss left it at
    99 %)."""
    hand = CoupledHand("right")
    t = torch.linspace(0, 1, 60)[:, None]
    q6 = torch.cat([0.2 + 0.9 * t, 0.2 + 0.8 * t, 0.2 + 0.7 * t, 0.2 + 0.6 * t, 0.1 + 0.3 * t, 0.4 + 0.4 * t], 1)
    mimic = torch.tensor([i not in hand.anchor_idx.tolist() for i in range(12)]).float()
    q12 = torch.minimum(torch.maximum(hand.expand(q6) + 0.3 * mimic, hand.kin.lower), hand.kin.upper)
    _, rep = retarget_12_to_6(q12.numpy(), "right")
    assert rep["tip_err_mm_before"] > 10.0
    assert rep["tip_err_mm_after"] <= 0.4 * rep["tip_err_mm_before"]
    for f in ("thumb", "index", "middle", "ring", "pinky"):
        b, a = rep["per_finger_before"][f], rep["per_finger_after"][f]
        assert a["mean"] < b["mean"] and a["max"] <= b["max"] + 1e-6, f


@pytest.mark.parametrize("value,message", [(np.nan, "not a finite number"), (np.inf, "not a finite number"),
                                           (1e20, "outside"), (1000.6, "outside"), (-5, "outside"), (-1.2, "outside")])
def test_bad_commands_are_refused_not_clamped(value, message):
    cmd = np.full((4, 6), 500.0)
    cmd[2, 3] = value
    with pytest.raises(ValueError, match=rf"commands\[2, 3\].*{message}"):
        check_commands(cmd, "file")
    with pytest.raises(ValueError, match="non-empty"):
        check_commands(np.zeros((0, 6)), "file")
    cmd[2, 3] = KEEP
    out = check_commands(cmd + np.array([0, 0, 0, 0, 0, 0.4]), "file")
    assert out.dtype == np.int64 and out[2, 3] == KEEP and out[0, 5] == 500


@pytest.mark.parametrize("args,message", [((np.nan, 50, 1), "rate=nan"), ((0.0, 50, 1), "rate=0.0"), ((500, 50, 1), "rate=500"),
                                          ((60, -5, 1), "max_step=-5"), ((60, 0, 1), "max_step=0"),
                                          ((60, MAX_STEP_CEILING + 1, 1), "max_step=251"), ((60, 2.5, 1), "max_step=2.5"),
                                          ((60, 50, 300), "hand_id=300"), ((60, 50, -1), "hand_id=-1")])
def test_bad_player_arguments_are_refused_by_name(args, message):
    with pytest.raises(ValueError, match=message):
        check_play(*args)


commands = st.lists(st.lists(st.one_of(st.integers(0, 1000), st.just(KEEP)), min_size=6, max_size=6), min_size=1,
                    max_size=40).map(lambda x: np.array(x, dtype=np.int64))


@settings(max_examples=300, deadline=None)
@given(cmd=commands, start=st.lists(st.integers(0, 1000), min_size=6, max_size=6), step=st.integers(1, MAX_STEP_CEILING))
def test_the_stream_stays_in_range_limited_and_moves_toward_the_command(cmd, start, step):
    out = limit_stream(cmd, np.array(start), step)
    assert out.shape == cmd.shape
    prev = np.array(start)
    for t in range(len(cmd)):
        keep = cmd[t] == KEEP
        assert (out[t][keep] == KEEP).all()
        sent = out[t][~keep]
        assert ((sent >= 0) & (sent <= 1000)).all()
        assert (np.abs(sent - prev[~keep]) <= step).all()
        # toward the file's command, never against it, and never past it
        assert (np.abs(cmd[t][~keep] - sent) <= np.abs(cmd[t][~keep] - prev[~keep])).all()
        assert (np.sign(sent - prev[~keep]) * np.sign(cmd[t][~keep] - prev[~keep]) >= 0).all()
        prev = np.where(keep, prev, out[t])


def test_dry_run_prints_frames_and_logs(tmp_path):
    lines = []
    res = play(np.full((5, 6), 500), 200.0, None, log_path=tmp_path / "log.csv", echo=lines.append)
    assert res["status"] == "completed" and res["steps"] == 5
    assert lines[0].endswith(P.write_registers_frame(P.ANGLE_SET, [500] * 6).hex(" "))
    assert (tmp_path / "log.csv").read_text().count("\n") == 6
    lines.clear()
    play(np.full((2, 6), 500), 200.0, None, echo=lines.append, hand_id=7)  # the dry run shows the id it would use
    assert lines[0].endswith(P.write_registers_frame(P.ANGLE_SET, [500] * 6, hand_id=7).hex(" "))


class _FlakyHand:
    hand_id = 1

    def __init__(self, fail_at, exc):
        self.n, self.fail_at, self.exc = 0, fail_at, exc

    def angles(self):
        self.n += 1
        if self.n > self.fail_at:
            raise self.exc
        return [1000] * 6

    def set_angles(self, c):
        pass

    def forces(self):
        return [0] * 6


def test_interrupt_and_device_error_stop_cleanly(tmp_path):
    res = play(np.full((10, 6), 900), 200.0, _FlakyHand(3, KeyboardInterrupt()), log_path=tmp_path / "a.csv")
    assert res["status"].startswith("interrupted") and res["steps"] == 2
    assert (tmp_path / "a.csv").read_text().count("\n") == 3  # header + the steps played
    with pytest.raises(DeviceError, match="step 2"):
        play(np.full((10, 6), 900), 200.0, _FlakyHand(3, DeviceError("no answer")), log_path=tmp_path / "b.csv")


def test_pty_hand_protocol_and_corrupt_response():
    sim = SimulatedHand()
    try:
        hand = SerialHand(sim.port, timeout=0.1)
        hand.set_angles([100, 200, 300, 400, 500, 600])
        assert sim.angles_set() == [100, 200, 300, 400, 500, 600]
        for _ in range(20):
            act = hand.angles()
        assert np.abs(np.array(act) - [100, 200, 300, 400, 500, 600]).max() <= 2
        assert hand.forces()[0] > 0  # the pinky closed past the contact point
        sim.corrupt_next = True
        with pytest.raises(DeviceError, match="checksum"):
            hand.angles()
        hand.close()
    finally:
        sim.close()


@pytest.mark.slow
def test_export_then_play_whole_trajectory_on_pty(tmp_path, synth_root):
    run = tmp_path / "run"
    env = {**os.environ, "WANDB_SILENT": "true"}
    proc = subprocess.run([sys.executable, "-m", "tactiskill", f"dataset.root={synth_root}", "logger=csv", "experiment=smoke",
                           "experiment.total_frames=128", "env.num_envs=8", "algo.horizon=16", "algo.minibatches=2",
                           "dataset.split=train", "dataset.max_sequences=1", "experiment.eval_splits=[eval]", *CHEAP,
                           f"hydra.run.dir={run}"], cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = tmp_path / "traj.npz"
    proc = subprocess.run([sys.executable, "-m", "tactiskill.deploy", "export", f"run={run}", "sequence=shake_00002",
                           f"out={out}"], cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(out) as z:
        cmd, rate = z["commands"], float(z["command_rate_hz"])
        assert cmd.dtype == np.int16 and cmd.shape[0] == 1 and cmd.shape[2] == 6
        assert cmd.min() >= 0 and cmd.max() <= 1000 and rate == pytest.approx(60.0)
        assert z["wrist_delta_pos"].shape[1] == pytest.approx(cmd.shape[1] * 100 / 60, abs=2)
        np.testing.assert_allclose(z["wrist_delta_pos"][0, 0], 0.0, atol=1e-6)
    assert out.with_suffix(".png").stat().st_size > 1000
    cmds, rate = load_commands(out)
    sim = SimulatedHand()
    try:
        hand = SerialHand(sim.port, timeout=0.1)
        res = play(cmds, 200.0, hand, max_step=MAX_STEP_CEILING, log_path=tmp_path / "play.csv")
        hand.close()
    finally:
        sim.close()
    assert res["status"] == "completed" and res["steps"] == len(cmds)
    assert sim.angles_set() == cmds[-1].tolist()  # the last command reached the hand
    rows = (tmp_path / "play.csv").read_text().strip().split("\n")
    assert len(rows) == len(cmds) + 1 and rows[-1].split(",")[8:14] != [""] * 6  # angles read back


def _npz(path, commands, rate=60.0):
    with open(path, "wb") as f:
        np.savez(f, commands=np.asarray(commands), command_rate_hz=np.float64(rate))
    return path


def test_play_execute_on_the_pty_refuses_every_bad_class_before_a_byte_goes_out(tmp_path, capsys):
    """``deploy play execute=true`` against the simulated hand: each bad class is refused with its own
    message and no write frame reaches the hand; a good file with a -1 channel plays, the -1 sent as
    "keep" (the hand holds that actuator) and a 1000-unit jump rate-limited from the measured angles."""
    ok = np.full((30, 6), 200)
    bad_files = {
        "rate_nan": (_npz(tmp_path / "a.npz", ok, rate=np.nan), [], "command_rate_hz=nan"),
        "rate_high": (_npz(tmp_path / "b.npz", ok, rate=500.0), [], "command_rate_hz=500.0"),
        "huge": (_npz(tmp_path / "c.npz", np.where(np.arange(6) == 2, 1e20, ok)), [], "commands[0, 2] = 1e+20 is outside"),
        "negative": (_npz(tmp_path / "d.npz", np.where(np.arange(6) == 1, -5, ok)), [], "commands[0, 1] = -5 is outside"),
        "empty": (_npz(tmp_path / "e.npz", np.zeros((0, 6))), [], "non-empty"),
        "not_npz": ((tmp_path / "f.npz"), [], "is not a tactiskill command file"),
        "rate_arg": (_npz(tmp_path / "g.npz", ok), ["rate=nan"], "rate=nan Hz"),
        "max_step": (tmp_path / "g.npz", ["max_step=-5"], "max_step=-5"),
        "max_step_big": (tmp_path / "g.npz", ["max_step=5000"], "max_step=5000"),
        "hand_id": (tmp_path / "g.npz", ["hand_id=300"], "hand_id=300"),
    }
    (tmp_path / "f.npz").write_text("not an archive")
    sim = SimulatedHand()
    try:
        for name, (path, extra, message) in bad_files.items():
            rc = deploy_main(["play", f"file={path}", "execute=true", f"port={sim.port}", *extra])
            err = capsys.readouterr().err
            assert rc == 2 and message in err and err.count("\n") == 1, (name, err)
        assert sim.writes == 0 and sim.requests == 0
        good = np.zeros((40, 6), dtype=int)  # closed, from the simulated hand's open (1000) start
        good[:, 4] = KEEP
        rc = deploy_main(["play", f"file={_npz(tmp_path / 'ok.npz', good)}", "execute=true", f"port={sim.port}",
                          "rate=200", "max_step=100", f"log={tmp_path / 'ok.csv'}"])
        assert rc == 0 and sim.writes == 40
        assert sim.angles_set()[4] == KEEP  # sent as -1: the hand keeps that actuator
        rows = [r.split(",") for r in (tmp_path / "ok.csv").read_text().strip().split("\n")[1:]]
        sent = np.array([[int(v) for v in r[2:8]] for r in rows])
        assert (sent[:, 4] == KEEP).all() and sent[0, 0] == 900 and np.abs(np.diff(sent[:, 0])).max() <= 100
        assert sent[-1, 0] == 0  # it got there
    finally:
        sim.close()
