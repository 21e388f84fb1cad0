"""Phase timing: nested phases are exclusive, the summary adds make's install time and the start-up."""

import time

import pytest

from tactiskill import timing


@pytest.fixture(autouse=True)
def fresh():
    timing.reset()
    yield
    timing.reset()


def test_nested_phases_pause_the_outer_one():
    with timing.phase("training"):
        time.sleep(0.05)
        with timing.phase("evaluation"):
            time.sleep(0.1)
        time.sleep(0.05)
    with timing.phase("evaluation"):
        time.sleep(0.05)
    p = timing.phases()
    assert list(p) == ["training", "evaluation"]  # first entered first
    assert 0.095 <= p["training"] < 0.14  # the nested 0.1 s is not counted twice
    assert 0.145 <= p["evaluation"] < 0.19


def test_a_phase_that_raises_is_still_counted():
    with pytest.raises(RuntimeError):
        with timing.phase("retargeting"):
            time.sleep(0.02)
            raise RuntimeError("boom")
    assert timing.phases()["retargeting"] >= 0.02
    with timing.phase("training"):  # the stack was unwound: a new phase is not nested in the failed one
        pass
    assert timing.phases()["retargeting"] < 0.05


def test_summary_adds_the_install_and_the_rest(monkeypatch):
    monkeypatch.setenv("TACTISKILL_INSTALL_S", "95")
    with timing.phase("training"):
        with timing.phase("data generation"):  # entered inside training, printed before it
            time.sleep(0.02)
    line, s = timing.summary()
    assert list(s)[:3] == ["install", "data generation", "training"]
    assert s["install"] == 95.0
    assert s["total"] == pytest.approx(95.0 + s["data generation"] + s["training"] + s["start-up and the rest"])
    assert 0 < s["start-up and the rest"] < timing.process_seconds()
    assert line.startswith("wall time ") and "install 1 min 35 s" in line and "data generation 0 s" in line
    monkeypatch.delenv("TACTISKILL_INSTALL_S")
    assert "install" not in timing.summary()[1]


def test_a_sweeps_next_job_starts_from_zero(monkeypatch):
    monkeypatch.setenv("TACTISKILL_INSTALL_S", "95")
    timing.begin_job()  # the process's first job: its wall time is the process's age
    with timing.phase("training"):
        time.sleep(0.05)
    first = timing.summary()[1]
    assert first["training"] >= 0.05 and first["start-up and the rest"] > 0 and first["install"] == 95.0
    timing.begin_job()  # a sweep's second job in the same process
    with timing.phase("evaluation"):
        time.sleep(0.02)
    second = timing.summary()[1]
    assert "training" not in second and "install" not in second and 0.02 <= second["evaluation"] < 0.05
    assert second["start-up and the rest"] < 0.05  # not the process's age, nor the first job's time
