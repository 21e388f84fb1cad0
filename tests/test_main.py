"""`python -m tactiskill` as a user runs it (tiny budget, subprocess)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("robot", ["inspire", "inspire_bimanual"])
def test_main_demo_runs_and_writes_outputs(tmp_path, robot):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "tactiskill", "task=demo", f"robot={robot}", "demo.num_envs=2", "demo.seconds=0.5",
         f"hydra.run.dir={out}"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (out / "config.yaml").is_file()
    assert (out / "demo_forces.png").stat().st_size > 1000


def test_unknown_config_option_is_named(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "tactiskill", "robot=shadow", f"hydra.run.dir={tmp_path}"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "robot" in proc.stderr and "shadow" in proc.stderr
