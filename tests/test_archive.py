"""Archiving a sweep's evaluated runs (``python -m tactiskill.archive``): what is kept, what is skipped,
what is refused, and that an archived run is never overwritten by another launch."""

import json

import pytest

from tactiskill.archive import main
from tactiskill.evaluation.archive import archive_runs


def _run(root, name, reward, commit="a" * 40, strip=True):
    """A run directory as training leaves it: config, provenance, evaluation, CSV curves, a checkpoint."""
    run = root / name
    for f, text in (("config.yaml", "seed: 0\n"), ("provenance.json", json.dumps({"commit": commit})),
                    ("timing.json", "{}"), ("eval/metrics.json", json.dumps({"reward": reward})),
                    ("eval/episodes.csv", "method\n"), ("eval/summary.md", "# s\n"),
                    ("logs/csv/scalars/reward/total.csv", "2048,1.0\n"),
                    ("logs/csv/scalars/reward/alignment.csv", "2048,0.5\n"),  # a tactile term: kept
                    ("logs/csv/scalars/reward/object_pos.csv", "2048,0.5\n"),  # another term: not kept
                    ("logs/csv/scalars/episode/success_rate.csv", "2048,0.1\n"),
                    ("logs/csv/scalars/episode/fail_tip.csv", "2048,0.2\n"),
                    ("checkpoints/latest.pt", "x"), ("eval/video_train_s.mp4", "x"),
                    ("eval/plots/forces_train_s.png", "png"), ("eval/plots/forces_train_other.png", "png")):
        (run / f).parent.mkdir(parents=True, exist_ok=True)
        (run / f).write_text(text)
    if strip:
        (run / "eval" / "frames_train_s.png").write_text("png")
    return run


def _files(d):
    return sorted(str(p.relative_to(d)) for p in d.rglob("*") if p.is_file())


def test_archive_keeps_the_small_files_and_figures_of_full_and_the_baseline(tmp_path):
    sweep, dst = tmp_path / "sweep", tmp_path / "archive"
    _run(sweep, "reward=full,seed=0", "full")
    _run(sweep, "reward=no_align,seed=0", "no_align")
    (sweep / "multirun.yaml").write_text("x")  # not a run
    (sweep / "reward=full,seed=1").mkdir()  # not evaluated yet: left for later
    done = archive_runs(sweep, dst, log=lambda _: None)
    assert done.added == ["reward=full,seed=0", "reward=no_align,seed=0"] and not done.refreshed
    small = ["config.yaml", "eval/episodes.csv", "eval/metrics.json", "eval/summary.md",
             "logs/csv/scalars/episode/fail_tip.csv", "logs/csv/scalars/episode/success_rate.csv",
             "logs/csv/scalars/reward/alignment.csv", "logs/csv/scalars/reward/total.csv", "provenance.json", "timing.json"]
    assert _files(dst / "reward=no_align,seed=0") == small
    # Full: its frame strip and that sequence's force plot, not the other plot, the video or the checkpoint
    assert _files(dst / "reward=full,seed=0") == sorted(small + ["eval/frames_train_s.png", "eval/plots/forces_train_s.png"])
    assert sorted(p.name for p in dst.iterdir()) == ["reward=full,seed=0", "reward=no_align,seed=0"]
    again = archive_runs(sweep, dst, log=lambda _: None)  # the same launches: refreshed, nothing added
    assert again.refreshed == done.added and not again.added


def test_archive_skips_superseded_runs_and_refuses_to_overwrite_another_launch(tmp_path):
    sweep, dst, old = tmp_path / "sweep", tmp_path / "archive", tmp_path / "superseded"
    _run(sweep, "reward=full,seed=0", "full", commit="b" * 40)
    _run(old / "first_generation", "reward=full,seed=0", "full", commit="b" * 40)  # superseded, still in the sweep
    _run(sweep, "reward=kinematic,seed=0", "kinematic", commit="c" * 40)
    _run(dst, "reward=kinematic,seed=0", "kinematic", commit="d" * 40)  # another launch, archived earlier
    before = {f: (dst / "reward=kinematic,seed=0" / f).read_bytes() for f in _files(dst / "reward=kinematic,seed=0")}
    lines = []
    done = archive_runs(sweep, dst, skip=[old], log=lines.append)
    assert done.skipped == ["reward=full,seed=0"] and done.refused == ["reward=kinematic,seed=0"] and not done.added
    assert not (dst / "reward=full,seed=0").exists()
    assert {f: (dst / "reward=kinematic,seed=0" / f).read_bytes() for f in before} == before  # untouched
    assert any("reward=kinematic,seed=0: refused" in line and str(dst) in line for line in lines)
    # the command line: exit code 1 when a run was refused, 0 once the archived one is moved aside
    assert main([f"src={sweep}", f"dst={dst}", f"skip=[{old}]"]) == 1
    (dst / "reward=kinematic,seed=0").rename(old / "reward=kinematic,seed=0")
    assert main([f"src={sweep}", f"dst={dst}"]) == 0
    assert json.loads((dst / "reward=kinematic,seed=0" / "provenance.json").read_text())["commit"] == "c" * 40


def test_archive_names_what_is_missing(tmp_path):
    with pytest.raises(FileNotFoundError, match="no evaluated run"):
        archive_runs(tmp_path, tmp_path / "a")
    run = _run(tmp_path / "sweep", "r", "full")
    (run / "provenance.json").unlink()
    with pytest.raises(FileNotFoundError, match=r"r lacks provenance.json"):
        archive_runs(tmp_path / "sweep", tmp_path / "a")
    _run(tmp_path / "sweep2", "r", "full")
    with pytest.raises(FileNotFoundError, match="skip folder .*nowhere does not exist"):
        archive_runs(tmp_path / "sweep2", tmp_path / "a", skip=[tmp_path / "nowhere"])
    (tmp_path / "sweep2" / "r" / "eval" / "metrics.json").write_text("{")
    with pytest.raises(ValueError, match=r"metrics.json: no readable 'reward'"):
        archive_runs(tmp_path / "sweep2", tmp_path / "a")
