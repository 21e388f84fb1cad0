"""The wheel ships the Hydra configs and the grasp table, and the configs compose from an installed copy."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_carries_the_configs_and_they_compose_from_it(tmp_path):
    src = tmp_path / "src"  # a copy: pip builds in the source tree
    shutil.copytree(ROOT, src, symlinks=True, ignore=shutil.ignore_patterns(
        ".venv", ".git", "outputs", "build", "*.egg-info", "__pycache__", ".pytest_cache", "multirun", "wandb"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path / "dist"), str(src)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    (wheel,) = (tmp_path / "dist").glob("tactiskill-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for group in ("algo", "base", "dataset", "env", "experiment", "logger", "obs", "reward", "robot", "sweep"):
        assert any(n.startswith(f"tactiskill/conf/{group}/") and n.endswith(".yaml") for n in names), group
    assert "tactiskill/conf/config.yaml" in names and "tactiskill/data/synthetic/grasp_table.json" in names
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    code = ("import tactiskill, tactiskill.config as c; from omegaconf import OmegaConf; "
            "cfg = c.compose_config(['reward=no_safety', 'sweep=ablation']); OmegaConf.to_container(cfg, resolve=True); "
            "print(tactiskill.__file__, c.CONF_DIR, cfg.reward.name)")
    out = subprocess.run([sys.executable, "-c", code], cwd=site, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    file, conf, reward = out.stdout.split()
    assert Path(file).is_relative_to(site) and Path(conf).is_relative_to(site) and reward == "no_safety"
