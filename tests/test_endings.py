"""The report's episode endings: causes per row and configuration, and each policy against its own base."""

import json

import pytest

from tactiskill.evaluation.endings import endings
from tactiskill.evaluation.report import find_runs

HEADER = "method,split,sequence,task,steps,cause,completed,max_err,return\n"


def _run(root, reward, seed, base, policy, robot="inspire", mtfe=None):
    """An evaluated run: metrics.json and episodes.csv with (sequence, cause, max_err) per method (an
    episode whose cause is "none" completed; its return 100 + max_err); ``mtfe``: (policy, base) on the frames
    both executed."""
    run = root / f"reward={reward},robot={robot},seed={seed}"
    (run / "eval").mkdir(parents=True)
    m = {"reward": reward, "seed": seed, "robot": robot, "base_kind": "replay",
         "provenance": {"overrides": [f"reward={reward}", f"robot={robot}", f"seed={seed}"]},
         "policy": {"train": {}}, "base": {"train": {}}}
    if mtfe is not None:
        m["matched"] = {"train": {"policy": {"mtfe": mtfe[0], "ote_t": 0.5}, "base": {"mtfe": mtfe[1], "ote_t": 0.75}}}
    (run / "eval" / "metrics.json").write_text(json.dumps(m))
    rows = [f"{method},train,{seq},{seq.split('_')[0]},10,{cause},{float(cause == 'none')},{err},{100 + err}\n"
            for method, eps in (("base", base), ("policy", policy)) for seq, cause, err in eps]
    (run / "eval" / "episodes.csv").write_text(HEADER + "".join(rows))
    return run


def _lines(md: str) -> dict[str, list[str]]:
    return {line.split(" | ")[0].lstrip("| "): line.strip(" |").split(" | ")[1:]
            for line in md.splitlines() if line.startswith("| ") and not line.startswith("| Method")}


def test_endings_count_causes_and_what_each_policy_keeps_loses_and_gains_of_its_base(tmp_path):
    base = [("a_1", "none", 2.0), ("b_2", "none", 4.0), ("c_3", "object_pos", 6.0)]
    _run(tmp_path, "full", 0, base, [("a_1", "tip", 10.0), ("b_2", "none", 20.0), ("c_3", "none", 30.0)], mtfe=(3.0, 2.0))
    _run(tmp_path, "full", 1, base, [("a_1", "object_pos", 10.0), ("b_2", "object_rot", 10.0), ("c_3", "none", 10.0)],
         mtfe=(2.0, 2.0))
    _run(tmp_path, "kinematic", 0, base, base)
    _run(tmp_path, "full", 0, [("d_4", "none", 1.0)], [("d_4", "object_pos", 3.0)], robot="inspire_left")
    md = endings(find_runs([tmp_path]), "train")
    ends_md, against_md = md.split("Against its base")
    ends, against = _lines(ends_md), _lines(against_md)
    assert "| Method | n | sequences | completed | object position | object rotation | fingertip | MaxErr (N) |" in ends_md
    # the base, deterministic, counts once per configuration although three RH runs evaluated it
    assert ends["PD replay (base) [robot=inspire]"] == ["1", "3", "66.7%", "33.3%", "0.0%", "0.0%", "4.00"]
    # Full RH: completed 2/3 and 1/3 (50.0 ± 23.6 %), MaxErr 20 and 10 (15.00 ± 7.07)
    assert ends["TactiSkill (Full) [robot=inspire]"] == ["2", "3", "50.0 ± 23.6%", "16.7 ± 23.6%", "16.7 ± 23.6%",
                                                          "16.7 ± 23.6%", "15.00 ± 7.07"]
    assert ends["TactiSkill (Full) [robot=inspire_left]"][2:4] == ["0.0%", "100.0%"]
    # of {a, b} the base completes, seed 0 keeps b, loses a, gains c; seed 1 loses both, gains c; on the shared
    # frames MTFE +1 and 0 N over the base (+0.50 ± 0.71), OTE-t -0.25 cm in both; returns 360 and 330 against
    # the base's 312: +15.38 % and +5.77 %
    assert against["TactiSkill (Full) [robot=inspire]"] == ["2", "2.0 ± 0.0", "0.5 ± 0.7", "1.5 ± 0.7", "1.0 ± 0.0",
                                                            "+0.50 ± 0.71", "-0.25 ± 0.00", "+10.58 ± 6.80 %", "a_1", "c_3"]
    assert against["Kinematic Base [robot=inspire]"] == ["1", "2.0", "2.0", "0.0", "0.0", "–", "–", "+0.00 %", "–", "–"]
    assert against["TactiSkill (Full) [robot=inspire_left]"][4:] == ["0.0", "–", "–", "+1.98 %", "d_4", "–"]
    assert "PD replay" not in against_md  # a base is not compared with itself
    assert endings(find_runs([tmp_path]), "eval") == ""  # no episodes of that split


def test_endings_name_the_file_of_a_row_without_max_err(tmp_path):
    run = _run(tmp_path, "full", 0, [("a_1", "none", 1.0)], [("a_1", "none", 1.0)])
    csv_path = run / "eval" / "episodes.csv"
    csv_path.write_text(csv_path.read_text().replace(",1.0,101.0\n", ",nan?,101.0\n", 1))
    with pytest.raises(ValueError, match=r"episodes\.csv.*'a_1'.*max_err"):
        endings(find_runs([tmp_path]), "train")
