"""The experiment loggers behind one log() call: every backend gets the same keys and values."""

from tactiskill.config import compose_config
from tactiskill.loggers import RunLogger


def test_tensorboard_and_csv_hold_the_same_curves(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    cfg = compose_config(["logger=tensorboard"])
    assert list(cfg.logger.backends) == ["tensorboard", "csv"]
    lg = RunLogger(cfg, tmp_path)
    values = {"reward/total": [1.5, 2.25], "train/kl": [0.01, 0.02], "final/policy/eval/success_kin": [0.0, 0.5]}
    for i, step in enumerate((128, 256)):
        lg.log({k: v[i] for k, v in values.items()}, step)
    lg.close()
    events = list((tmp_path / "logs" / "tensorboard").glob("events.out.tfevents.*"))
    assert len(events) == 1
    acc = EventAccumulator(str(events[0].parent))
    acc.Reload()
    assert set(acc.Tags()["scalars"]) == set(values)
    for key, want in values.items():
        tb = [(e.step, round(e.value, 6)) for e in acc.Scalars(key)]
        csv_rows = (tmp_path / "logs" / "csv" / "scalars" / f"{key}.csv").read_text().split()
        assert tb == [(s, round(v, 6)) for s, v in zip((128, 256), want)]
        assert [(int(a), round(float(b), 6)) for a, b in (r.split(",") for r in csv_rows)] == tb


def test_an_unknown_backend_is_named(tmp_path):
    import pytest

    cfg = compose_config(["logger=csv", "logger.backends=[csv,mlflow]"])
    with pytest.raises(KeyError, match=r"logger.backends: unknown \['mlflow'\]"):
        RunLogger(cfg, tmp_path)
