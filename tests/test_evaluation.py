"""tactiskill.evaluation: the paper's metrics on hand-computed cases (edge cases included) and the rollout
that records them."""

import numpy as np
import pytest

from tactiskill.config import compose_config
from tactiskill.envs.factory import make_env
from tactiskill.evaluation import metrics as M
from .conftest import CHEAP


def test_ote_t_in_cm():
    ref = np.zeros((4, 3))
    pos = np.array([[0.01, 0, 0], [0, 0.02, 0], [0, 0, 0.03], [0, 0, 0]])  # 1, 2, 3, 0 cm
    assert M.ote_t(pos, ref) == pytest.approx(1.5)


def test_ote_r_angle_and_double_cover():
    ident = np.tile([1.0, 0, 0, 0], (3, 1))
    half = np.sin(np.radians(45)), np.cos(np.radians(45))  # 90 deg about z
    q = np.array([[1.0, 0, 0, 0], [half[1], 0, 0, half[0]], [-1.0, 0, 0, 0]])  # 0, 90, 0 (-q == q)
    assert M.ote_r(q, ident) == pytest.approx(30.0, abs=1e-6)


def test_mpjpe_and_tip_err():
    ref = np.zeros((2, 5, 3))
    x = ref.copy()
    x[0, 0] = [0.05, 0, 0]  # one 5 cm error out of 10 joint-frames
    assert M.mpjpe(x, ref) == pytest.approx(0.5)
    assert M.tip_err(x, ref) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="5 fingertips"):
        M.tip_err(np.zeros((2, 4, 3)), np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match="joint_pos"):
        M.mpjpe(np.zeros((2, 3)), np.zeros((2, 3)))


def test_mpjpe_and_tip_err_are_against_the_human_hand_and_the_reference_errors_are_extra_columns():
    t = 4
    sim = np.zeros((t, 17, 3))
    human = sim.copy()
    human[:, 0, 2] = 0.034  # one body 3.4 cm from its human keypoint: MPJPE 3.4 / 17 = 0.2 cm
    human_tips = np.zeros((t, 5, 3))
    human_tips[:2, :, 0] = 0.02  # every fingertip 2 cm off in half the frames: TipErr 1 cm
    ref_tips = np.zeros((t, 5, 3))
    ref_tips[0, 4, 1] = 0.01  # the robot reference: one pinky-frame 1 cm off -> 1 / 20 cm
    q = np.tile([1.0, 0, 0, 0], (t, 1))
    tr = M.HandTrace(obj_pos=np.zeros((t, 3)), obj_pos_ref=np.zeros((t, 3)), obj_quat=q, obj_quat_ref=q,
                     joint_pos=sim, joint_pos_ref=sim.copy(), tip_pos=np.zeros((t, 5, 3)), tip_pos_ref=ref_tips,
                     f_sim=np.zeros((t, 5)), f_gt=np.zeros((t, 5)), joint_pos_human=human, tip_pos_human=human_tips)
    m = M.hand_metrics(tr)
    assert m["mpjpe"] == pytest.approx(0.2) and m["tip_err"] == pytest.approx(1.0)
    assert m["mpjpe_ref"] == 0.0 and m["tip_err_ref"] == pytest.approx(0.05)
    # SR_kin's 8 cm / 6 cm limits bind on the human errors: a robot exactly on its reference can fail
    human_tips[:] = 0.07
    assert M.hand_metrics(tr)["tip_err"] > 6.0
    assert not M.episode_criteria([M.hand_metrics(tr)], True)["success_kin"]


def test_force_errors():
    gt = np.array([[1.0, 0, 0, 0, 0], [2.0, 0, 0, 0, 0]])
    sim = np.array([[0.0, 0, 0, 0, 0], [2.0, 0, 0, 0, 5.0]])
    assert M.mtfe(sim, gt) == pytest.approx((1.0 + 5.0) / 10)
    assert M.max_err(sim, gt) == pytest.approx(5.0)


def test_contact_f1_cases():
    gt = np.array([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    sim = np.array([[1.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # TP 2, FP 1, FN 1
    assert M.contact_f1(sim, gt, 0.3) == pytest.approx(2 * 2 / (2 * 2 + 1 + 1))
    none = np.zeros((2, 3))
    assert M.contact_f1(none, none) == 1.0  # neither has contact
    assert M.contact_f1(none, gt) == 0.0  # exactly one has none
    assert M.contact_f1(gt, none) == 0.0
    assert M.contact_f1(np.full((2, 3), 0.3), np.full((2, 3), 0.3)) == 1.0  # at tau is not contact


def _row(**kw):
    base = {"ote_r": 10.0, "ote_t": 1.0, "mpjpe": 2.0, "tip_err": 3.0, "mtfe": 1.0, "contact_f1": 0.5, "max_err": 2.0}
    base.update(kw)
    return base


@pytest.mark.parametrize("key,bad", [("ote_r", 30.1), ("ote_t", 3.1), ("mpjpe", 8.1), ("tip_err", 6.1)])
def test_kinematic_thresholds(key, bad):
    assert M.episode_criteria([_row()], True)["success_kin"]
    assert M.episode_criteria([_row(**{key: 30.0 if key == "ote_r" else {"ote_t": 3.0, "mpjpe": 8.0, "tip_err": 6.0}[key]})],
                              True)["success_kin"]  # thresholds are inclusive
    c = M.episode_criteria([_row(**{key: bad})], True)
    assert not c["success_kin"] and not c["success_tac"] and not c["safe_tac"]


def test_tactile_and_safety_criteria():
    c = M.episode_criteria([_row()], True)
    assert c == {"success_kin": True, "success_tac": True, "peak_safe": True, "safe_tac": True}
    c = M.episode_criteria([_row(mtfe=3.5)], True)
    assert c["success_kin"] and not c["success_tac"]
    c = M.episode_criteria([_row(contact_f1=0.2)], True)
    assert not c["success_tac"]
    c = M.episode_criteria([_row(max_err=3.0)], True)  # PeakSafe@3N is strict
    assert c["success_tac"] and not c["peak_safe"] and not c["safe_tac"]


def test_bimanual_needs_both_hands_and_failed_episode_fails():
    assert not M.episode_criteria([_row(), _row(ote_t=4.0)], True)["success_kin"]
    assert M.episode_criteria([_row(), _row()], True)["success_kin"]
    c = M.episode_criteria([_row()], False)  # terminated: fails the success rates and SafeTac
    assert c == {"success_kin": False, "success_tac": False, "peak_safe": True, "safe_tac": False}
    assert not M.episode_criteria([_row(max_err=3.5)], False)["peak_safe"]  # PeakSafe: MaxErr alone


def test_episode_metrics_and_aggregate():
    t = 3
    tr = M.HandTrace(obj_pos=np.zeros((t, 3)), obj_pos_ref=np.zeros((t, 3)), obj_quat=np.tile([1.0, 0, 0, 0], (t, 1)),
                     obj_quat_ref=np.tile([1.0, 0, 0, 0], (t, 1)), joint_pos=np.zeros((t, 15, 3)),
                     joint_pos_ref=np.zeros((t, 15, 3)), tip_pos=np.zeros((t, 5, 3)), tip_pos_ref=np.zeros((t, 5, 3)),
                     f_sim=np.ones((t, 5)), f_gt=np.ones((t, 5)), joint_pos_human=np.zeros((t, 15, 3)),
                     tip_pos_human=np.zeros((t, 5, 3)))
    ok = M.episode_metrics([tr], True)
    bad = M.episode_metrics([tr], False)
    agg = M.aggregate([ok, bad])
    assert ok["success_kin"] == 1.0 and ok["contact_f1"] == 1.0 and ok["mtfe"] == 0.0
    assert agg["success_kin"] == 0.5 and agg["completed"] == 0.5 and agg["ote_t"] == 0.0
    with pytest.raises(ValueError, match="no episodes"):
        M.aggregate([])


def _trace(obj_err_cm: list[float]) -> M.HandTrace:
    t = len(obj_err_cm)
    pos = np.zeros((t, 3))
    pos[:, 0] = np.asarray(obj_err_cm) / 100.0
    q = np.tile([1.0, 0, 0, 0], (t, 1))
    return M.HandTrace(obj_pos=pos, obj_pos_ref=np.zeros((t, 3)), obj_quat=q, obj_quat_ref=q,
                       joint_pos=np.zeros((t, 15, 3)), joint_pos_ref=np.zeros((t, 15, 3)), tip_pos=np.zeros((t, 5, 3)),
                       tip_pos_ref=np.zeros((t, 5, 3)), f_sim=np.ones((t, 5)), f_gt=np.ones((t, 5)),
                       joint_pos_human=np.zeros((t, 15, 3)), tip_pos_human=np.zeros((t, 5, 3)))


def test_matched_metrics_compare_two_rollouts_on_the_frames_both_executed():
    # the long rollout tracks better on the shared frames but drifts late; its own mean hides that
    long, short = _trace([0.1, 0.1, 0.1, 2.0, 2.0, 2.0]), _trace([0.3, 0.3, 0.3])
    assert M.episode_metrics([long], True)["ote_t"] > M.episode_metrics([short], False)["ote_t"]
    a, b, t = M.matched_metrics([long], [short])
    assert t == 3 and a["ote_t"] == pytest.approx(0.1) and b["ote_t"] == pytest.approx(0.3)
    assert set(a) == set(M.MATCHED) and M.truncated(long, 2).obj_pos.shape == (2, 3)
    with pytest.raises(ValueError, match="hand traces"):
        M.matched_metrics([long], [short, short])


def test_evaluation_rollout_records_each_reward_term(synth_root):
    from tactiskill.evaluation.rollout import rollout
    from tactiskill.policies.factory import build_policy

    cfg = compose_config([f"dataset.root={synth_root}", "dataset.split=null", "dataset.max_sequences=2", *CHEAP])
    e = make_env(cfg=cfg, split=None, eval_mode=True, per_demo=True)
    policy, _, _ = build_policy(cfg, e)
    episodes = rollout(e, policy, max_steps=12)
    terms = e.base_env.reward.active_terms
    for ep in episodes:
        assert set(ep.terms) == set(terms)
        # the weighted terms are the env reward: their per-step means times the steps give the summed return
        assert sum(ep.terms.values()) * ep.steps == pytest.approx(ep.reward, rel=1e-4, abs=1e-4)
        assert ep.terms["object_pos"] > 0.0
    # the human keypoints the metrics compare with: each body's keypoint (HAND_BODIES -> HUMAN_KEYPOINT)
    from tactiskill.retarget.kinematics import HAND_BODIES, HUMAN_KEYPOINT
    bank = e.base_env.bank
    for w, ep in enumerate(episodes):
        d = int(e.base_env.demo_idx[w])
        tr = ep.hands[0]
        assert tr.joint_pos.shape == tr.joint_pos_human.shape == (ep.steps, len(HAND_BODIES), 3)
        kp = bank.human_bodies[d, 1:ep.steps + 1, 0].numpy()  # the frames after each step
        np.testing.assert_allclose(tr.joint_pos_human, kp, atol=1e-6)
        thumb_cmc = [HAND_BODIES.index(b) for b in ("thumb_proximal_base", "thumb_proximal")]
        np.testing.assert_allclose(tr.joint_pos_human[:, thumb_cmc[0]], tr.joint_pos_human[:, thumb_cmc[1]])
        assert HUMAN_KEYPOINT["thumb_proximal"] == HUMAN_KEYPOINT["thumb_proximal_base"] == 1
        # the human hand is a different hand: its keypoints are centimetres from the robot's bodies
        assert 0.2 < M.mpjpe(tr.joint_pos, tr.joint_pos_human) < 8.0
        assert M.mpjpe(tr.joint_pos, tr.joint_pos_ref) < M.mpjpe(tr.joint_pos, tr.joint_pos_human)


def _metrics(values: dict, split="eval") -> dict:
    from tactiskill.evaluation.report import COLUMNS

    return {split: {c: float(values.get(c, 0.5)) for c, *_ in COLUMNS}}


def _fake_run(root, name, reward, seed, policy, base, overrides, provenance=True, robot=None, episodes=None):
    """An evaluated run directory as the training job leaves it (metrics.json + the launch overrides)."""
    import json

    run = root / name
    (run / "eval").mkdir(parents=True)
    m = {"policy": _metrics(policy), "base": _metrics(base), "reward": reward, "seed": seed, "base_kind": "replay"}
    if robot is not None:
        m["robot"] = robot
    if episodes is not None:
        for method in ("policy", "base"):
            m[method]["eval"]["episodes"] = episodes
    if provenance:
        m["provenance"] = {"commit": "abc", "dirty": False, "overrides": overrides}
    else:  # an older run: the overrides only in Hydra's .hydra/overrides.yaml
        (run / ".hydra").mkdir()
        (run / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    (run / "eval" / "metrics.json").write_text(json.dumps(m))
    return run


def test_report_rows_are_the_launch_overrides_minus_the_seed(tmp_path):
    """Runs differing only in the seed (and bookkeeping: logger, video, Hydra dirs) share a row; any other
    override makes its own; the base row counts distinct results; mean ± sample std (ddof 1); LaTeX
    escapes; MPJPE with three decimals."""
    from tactiskill.evaluation.report import collect, find_runs, latest_sweep, render

    sweep = tmp_path / "outputs" / "multirun" / "2026-12-17" / "10-00-00"
    base = {"success_kin": 0.125, "mpjpe": 0.2901, "return": 5.0}
    for s, sr in enumerate((0.2, 0.3, 0.4)):
        _fake_run(sweep, f"full{s}", "full", s, {"success_kin": sr, "mpjpe": 0.3 + 0.001 * s}, base,
                  ["reward=full", f"seed={s}", "logger=csv", f"hydra.run.dir=/x/{s}", "experiment.video=false"])
    for s in (0, 1):
        _fake_run(sweep, f"smooth{s}", "full", s, {"success_kin": 0.9}, base,
                  ["reward=full", "env.residual_smoothing=0.5", f"seed={s}"], provenance=False)
    _fake_run(sweep, "kin0", "kinematic", 0, {"success_kin": 0.3}, {**base, "return": 7.0},  # another reward's sum
              ["reward=kinematic", "seed=0"])
    _fake_run(sweep, "nosafe0", "no_safety", 0, {"success_kin": 0.1}, {"success_kin": 0.5},
              ["reward=no_safety", "seed=0", "env.object_friction=2"])
    groups = collect(find_runs([sweep]), "eval")
    assert sorted((k, len(v)) for k, v in groups.items()) == [
        (("full", ()), 3), (("full", ("env.residual_smoothing=0.5",)), 2), (("kinematic", ()), 1),
        (("no_safety", ("env.object_friction=2",)), 1),
        (("replay", ()), 1),  # four runs under two rewards (two returns), one deterministic base result
        (("replay", ("env.object_friction=2",)), 1),
        (("replay", ("env.residual_smoothing=0.5",)), 1)]  # env overrides may change the base: their own row
    md, tex = render(groups, "eval")
    main, ci = md.split("95 % confidence interval")
    rows = {line.split(" | ")[0].lstrip("| "): line for line in main.splitlines() if line.startswith("| ")}
    ci_rows = {line.split(" | ")[0].lstrip("| "): line for line in ci.splitlines() if line.startswith("| ")}
    # Student t: 30 % ± t(0.975, 2) · 10 % / √3 = 30 ± 24.84 %; one-run rows get no interval
    assert ci_rows["TactiSkill (Full)"].split(" | ")[2] == "[5.2, 54.8]%"
    assert ci_rows["TactiSkill (Full) [env.residual_smoothing=0.5]"].split(" | ")[2] == "[90.0, 90.0]%"
    assert "w/o safety [env.object_friction=2]" not in ci_rows
    assert "unequal numbers of runs (1, 2, 3)" in main
    full = rows["TactiSkill (Full)"].split(" | ")
    assert full[1] == "3" and full[2] == "30.0 ± 10.0%"  # std of (20, 30, 40) with ddof 1 is 10
    assert full[6] == "0.301 ± 0.001"  # MPJPE, three decimals
    assert "TactiSkill (Full) [env.residual_smoothing=0.5]" in rows and "w/o safety [env.object_friction=2]" in rows
    assert rows["PD replay (base)"].split(" | ")[1] == "1"
    assert r"SR\_kin" in tex and r"env.residual\_smoothing=0.5" in tex and r"$\pm$" in tex
    assert "SR_kin" not in tex.replace(r"SR\_kin", "")
    assert latest_sweep(tmp_path / "outputs") == sweep


def test_report_pools_a_seeds_configurations_weighted_by_their_sequences(tmp_path):
    """The benchmark's sweep trains one policy per configuration (robot=...): a row's run is one seed's
    configurations pooled, each metric weighted by the configuration's sequences; unpooled, each
    configuration is its own row; a seed missing a configuration is warned about."""
    from tactiskill.evaluation.report import breakdown, by_task, collect, find_runs, render

    sweep = tmp_path / "sweep"
    sizes = {"inspire": 3, "inspire_left": 1}  # sequences per configuration
    for s in (0, 1):
        for robot, n in sizes.items():
            for reward, sr in (("full", {"inspire": 1.0, "inspire_left": 0.2}),
                               ("kinematic", {"inspire": 0.5, "inspire_left": 0.5})):
                _fake_run(sweep, f"{reward}_{robot}_{s}", reward, s, {"success_kin": sr[robot] - 0.1 * s}, {"success_kin": 0.25},
                          [f"reward={reward}", f"robot={robot}", f"seed={s}"], robot=robot, episodes=n)
    groups = collect(find_runs([sweep]), "eval")
    assert sorted((k, len(v)) for k, v in groups.items()) == [(("full", ()), 2), (("kinematic", ()), 2), (("replay", ()), 1)]
    # seed 0: (3 x 1.0 + 1 x 0.2) / 4 = 0.8; seed 1: every value 0.1 lower
    assert sorted(r["success_kin"] for r in groups[("full", ())]) == pytest.approx([0.7, 0.8])
    assert groups[("full", ())][0]["configs"] == sizes and groups[("full", ())][0]["episodes"] == 4
    md, _ = render(groups, "eval")
    rows = {line.split(" | ")[0].lstrip("| "): line for line in md.split("95 % confidence")[0].splitlines()
            if line.startswith("| ")}
    assert rows["TactiSkill (Full)"].split(" | ")[1:3] == ["2", "**75.0 ± 7.1%**"]  # the best SR_kin
    assert "inspire (3), inspire_left (1)" in md and "do not all cover" not in md
    per = collect(find_runs([sweep]), "eval", pool=False)
    assert sorted(per) == [(m, (f"robot={r}",)) for m in ("full", "kinematic", "replay") for r in sizes]
    table = breakdown(per)
    assert "| TactiSkill (Full) [robot=inspire_left] | 1 | 2 | 15.0 ± 7.1% | 50.0 ± 0.0% |" in table
    import shutil

    # per task: a seed's episodes of the task over its configurations, then over the seeds
    for s, sr in ((0, (1, 0, 1)), (1, (0, 0, 1))):
        for robot, (seq, task, ok) in (("inspire", ("press_00001", "press", sr[0])),
                                       ("inspire_left", ("press_00002", "", sr[1]))):  # no task column: from the id
            (sweep / f"full_{robot}_{s}" / "eval" / "episodes.csv").write_text(
                f"method,split,sequence,task,success_kin,success_tac\npolicy,eval,{seq},{task},{ok},0\n"
                f"policy,eval,slide_00003,slide,{sr[2]},1\nbase,eval,{seq},{task},0,0\n")
    tasks = by_task(find_runs([sweep]), "eval")
    # press: seed 0 (1 + 0) / 2 = 50 %, seed 1 0 %: 25 ± 35.4 %; slide: 100 % in both; the kinematic runs have no csv
    assert "| TactiSkill (Full) | 25.0 ± 35.4% | 100.0 ± 0.0% |" in tasks.split("SR_tac")[0]
    assert "| TactiSkill (Full) | 0.0 ± 0.0% | 100.0 ± 0.0% |" in tasks.split("SR_tac")[1]
    assert "| Method | press | slide |" in tasks and "Kinematic" not in tasks
    shutil.rmtree(sweep / "full_inspire_left_1")  # seed 1 of Full lacks the left hand
    md, _ = render(collect(find_runs([sweep]), "eval"), "eval")
    assert "do not all cover the same configurations" in md


def test_a_deterministic_base_pools_to_one_result_whatever_the_order_of_its_runs(tmp_path):
    """The same base in every seed's three configurations, found in another order for each seed (runs from
    two folders): one distinct result, not one per summation order (0.1 + 0.2 + 0.3 != 0.3 + 0.2 + 0.1)."""
    from tactiskill.evaluation.report import collect

    files = []
    for s in (0, 1):
        runs = [_fake_run(tmp_path, f"{robot}_{s}", "full", s, {"mpjpe": 0.5}, {"mpjpe": value},
                          ["reward=full", f"robot={robot}", f"seed={s}"], robot=robot, episodes=1)
                for robot, value in (("inspire", 0.1), ("inspire_bimanual", 0.2), ("inspire_left", 0.3))]
        files += [r / "eval" / "metrics.json" for r in (runs if s == 0 else runs[::-1])]
    base = collect(files, "eval")[("replay", ())]
    assert len(base) == 1 and base[0]["mpjpe"] == pytest.approx(0.2)


def test_learning_curves_tell_a_row_that_still_learns_from_a_flat_one(tmp_path):
    """The late rise (fourth quarter of the frames minus the second) of the logged training curves: a
    rising row's interval lies above 0 over its seeds, a flat row's holds 0; runs without CSV curves
    are left out; the figure is written."""
    from tactiskill.evaluation.curves import figure, late_rise, quarters
    from tactiskill.evaluation.report import find_runs

    frames = np.arange(1, 401) * 1000.0
    assert quarters(np.stack([frames, np.repeat([1.0, 2.0, 3.0, 4.0], 100)], 1)) == pytest.approx([1, 2, 3, 4])
    sweep = tmp_path / "sweep"
    for s in (0, 1, 2):
        for reward, slope in (("full", 1e-5), ("kinematic", 0.0)):
            run = _fake_run(sweep, f"{reward}{s}", reward, s, {}, {}, [f"reward={reward}", f"seed={s}"])
            wiggle = 0.01 * np.sin(frames / 7e3 + s)
            for name, v in (("reward/total", 10.0 + slope * frames + wiggle), ("episode/success_rate", 0.1 + wiggle)):
                path = run / "logs" / "csv" / "scalars" / f"{name}.csv"
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text("".join(f"{int(f)},{x}\n" for f, x in zip(frames, v)))
    _fake_run(sweep, "nocsv", "no_align", 0, {}, {}, ["reward=no_align", "seed=0"])  # logged elsewhere
    files = find_runs([sweep])
    table = late_rise(files)
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in table.splitlines() if line.startswith("| ")}
    assert "w/o align" not in rows and rows["TactiSkill (Full)"][1] == "3"
    # Full rises by 1e-5 / frame x 200k frames between the quarters' centres: +2.0
    rise = rows["TactiSkill (Full)"][3]
    lo, hi = (float(x) for x in rise.split("[")[1].rstrip("]").split(", "))
    assert rise.startswith("+2.00") and 1.9 < lo < hi < 2.1
    lo, hi = (float(x) for x in rows["Kinematic Base"][3].split("[")[1].rstrip("]").split(", "))
    assert lo < 0 < hi
    png = figure(files, tmp_path / "out" / "learning_curves.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and not list(png.parent.glob(".*.tmp"))


def test_the_terms_table_gives_each_logged_term_first_and_last_quarter(tmp_path):
    """The tactile terms and the residual's size, first quarter -> last, mean over a row's runs; a term a
    row did not log is '–', a row that logged none is left out."""
    from tactiskill.evaluation.curves import TERMS, terms
    from tactiskill.evaluation.report import find_runs

    frames = np.arange(1, 401) * 1000.0
    for s in (0, 1):
        run = _fake_run(tmp_path, f"full{s}", "full", s, {}, {}, ["reward=full", f"seed={s}"])
        for name, v in (("reward/alignment", np.repeat([1.0, 2.0, 3.0, 4.0 + s], 100)),
                        ("train/loss_residual_l2", np.full(400, 0.01 * (s + 1)))):
            path = run / "logs" / "csv" / "scalars" / f"{name}.csv"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text("".join(f"{int(f)},{x}\n" for f, x in zip(frames, v)))
    _fake_run(tmp_path, "kin0", "kinematic", 0, {}, {}, ["reward=kinematic", "seed=0"])  # no terms logged
    _fake_run(tmp_path, "full2", "full", 2, {}, {}, ["reward=full", "seed=2"])  # logged elsewhere: not counted
    rows = [line.split(" | ") for line in terms(find_runs([tmp_path])).splitlines() if line.startswith("| TactiSkill")]
    assert len(rows) == 1 and rows[0][1] == "2"
    cells = dict(zip((t for _, t in TERMS), rows[0][2:]))
    assert cells["alignment"] == "1.0000 → 4.5000" and cells["residual Σμ²"] == "0.0150 → 0.0150"
    assert cells["guidance"] == "–" and "Kinematic" not in terms(find_runs([tmp_path]))


def test_verdicts_decide_each_paper_claim_over_paired_seeds(tmp_path):
    """Table 2's bold cells give 40 orderings; each is decided by the 95 % Student-t interval of the claimed
    row's per-seed advantage: above 0 holds, below reversed, across 0 no measurable difference, and no
    verdict under three seeds; the pooled scope uses only the seeds that ran every configuration."""
    from tactiskill.evaluation.report import find_runs
    from tactiskill.evaluation.verdicts import decide, paper_claims, render, verdicts

    claims = paper_claims()
    assert len(claims) == 40 and ("success_kin", "full", "kinematic") in claims and ("mtfe", "no_safety", "full") in claims
    assert ("mpjpe", "full", "kinematic") not in claims  # the paper's best MPJPE is w/o Safety's
    sweep = tmp_path / "sweep"
    full_sr, kin_sr = (0.50, 0.55, 0.60), (0.40, 0.46, 0.49)  # Full ahead by 10, 9, 11 points
    for s in range(3):
        for reward, sr, tac in (("full", full_sr[s], 0.1), ("kinematic", kin_sr[s], 0.3)):
            _fake_run(sweep, f"{reward}_rh_{s}", reward, s, {"success_kin": sr, "success_tac": tac}, {},
                      [f"reward={reward}", "robot=inspire", f"seed={s}"], robot="inspire", episodes=3)
            if s < 2:  # the left hand has two seeds
                _fake_run(sweep, f"{reward}_lh_{s}", reward, s, {"success_kin": 1.0 if reward == "full" else 0.0}, {},
                          [f"reward={reward}", "robot=inspire_left", f"seed={s}"], robot="inspire_left", episodes=1)
    entries = {(e["column"], e["better"], e["other"], e["scope"]): e for e in verdicts(find_runs([sweep]), "eval")}
    rh = entries[("success_kin", "full", "kinematic", "inspire")]
    assert rh["verdict"] == "holds" and rh["seeds"] == [(0, 0), (1, 0), (2, 0)]
    assert rh["mean"] == pytest.approx(0.10) and 0 < rh["low"] < 0.10 < rh["high"]
    assert entries[("success_tac", "full", "kinematic", "inspire")]["verdict"] == "reversed"  # 0.1 against 0.3
    mtfe = entries[("mtfe", "no_safety", "full", "inspire")]
    assert mtfe["verdict"] == "no seeds in common"  # no w/o Safety run
    ote = entries[("ote_t", "full", "kinematic", "inspire")]  # 0.5 in every run: a zero advantage
    assert ote["verdict"] == "no measurable difference" and ote["low"] == ote["high"] == 0.0
    assert entries[("success_kin", "full", "kinematic", "inspire_left")]["verdict"] == "no verdict (n = 2)"
    pooled = entries[("success_kin", "full", "kinematic", "all")]
    # seeds 0 and 1 ran both hands: (3 x 0.50 + 1 x 1.0) / 4 - (3 x 0.40 + 0) / 4 = 0.325; seed 1: 0.3175
    assert pooled["seeds"] == [(0, 0), (1, 0)] and pooled["advantage"] == pytest.approx([0.325, 0.3175])
    a = np.array([0.3, -0.2, 0.25])
    assert decide(a)[0] == "no measurable difference" and decide(a[:1])[0] == "no verdict (n = 1)"
    assert decide(np.array([-0.1, -0.12, -0.11]))[0] == "reversed"
    md = render(list(entries.values()))
    line = next(ln for ln in md.splitlines() if ln.startswith("| SR_kin: TactiSkill (Full) > Kinematic Base"))
    cells = line.rstrip(" |").split(" | ")
    assert cells[1] == "+9.0 pp" and cells[3].startswith("**holds**: +10.0 [") and cells[3].endswith("pp, n 3")
    assert cells[4] == "(+100.0 [+100.0, +100.0] pp, n 2)" and cells[2].startswith("(+32")
    # the tally per configuration, and how many decided orderings chance alone would give
    assert "RH: no seeds in common 32, no measurable difference 6, holds 1, reversed 1;" in md
    assert "about 2 of 40 per configuration by chance alone (decided here: all configurations 0, RH 2, LH 0)" in md


def test_report_names_the_options_a_rows_runs_differ_in(tmp_path):
    """Two launches of Full under different settings with the same launch overrides (a default that changed
    between them) share a row: the report names the option and how many runs had each value; runs that
    differ only in the seed and the bookkeeping (logger, threads, provenance) are not named."""
    import yaml

    from tactiskill.evaluation.configs import mismatches
    from tactiskill.evaluation.report import find_runs
    from tactiskill.migrate import CONFIG_VERSION

    sweep = tmp_path / "sweep"
    for s, gate, threads in ((0, "free", 1), (1, "all", 2), (2, "all", None)):
        for reward in ("full", "kinematic"):
            run = _fake_run(sweep, f"{reward}{s}", reward, s, {}, {}, [f"reward={reward}", f"seed={s}"], robot="inspire")
            cfg = {"config_version": CONFIG_VERSION, "seed": s, "logger": {"name": "csv" if s else "wandb"},
                   "env": {"num_threads": threads, "num_envs": 128}, "provenance": {"commit": f"{s}" * 40},
                   "algo": {"residual_l2_gate": gate if reward == "full" else "all", "lr": 3e-4}}
            (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    text = mismatches(find_runs([sweep]))
    assert 'TactiSkill (Full) [robot=inspire], 3 runs: `algo.residual_l2_gate` ("all": 2, "free": 1)' in text
    assert "Kinematic" not in text and "num_threads" not in text and "logger" not in text and "`seed`" not in text
    import shutil

    for s in (0, 1, 2):
        shutil.rmtree(sweep / f"full{s}")
    assert mismatches(find_runs([sweep])) == ""
