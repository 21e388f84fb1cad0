# TactiSkill (Full): kinematic + object tracking terms of the kinematic baseline, plus the tri-component
# tactile reward R_tactile = w_g·guidance + w_a·alignment + w_s·safety (paper Eq. 1, appendix table).
name: full
w_g: 0.6        # tactile guidance weight
w_a: 1.4        # human-like alignment weight
w_s: 0.01       # contact safety weight (the paper's bounded form, r_safe in (0, 1])
w_p: 0.0        # 1/N², weight of the squared-excess safety penalty -Σ max(0, F_sim - F_limit)² (0: off)
tau: 0.3        # N, contact threshold
f_max: 40.0     # N, safety force ceiling
sigma: 5.0      # N, alignment scale (the paper gives none): |ΔF| = 2 N gives 1 - tanh(0.4) = 0.62, 8 N
                # gives 0.08 with slope sech²(1.6)/σ = 0.03/N (docs/paper_fidelity.md)
delta: 1.0      # N, safety margin above the human force
lam: 0.5        # 1/N², safety sharpness: 3 N over the limit gives exp(-4.5) = 0.011
terms:
  wrist_pos: {weight: 0.1, k: 40.0}
  wrist_rot: {weight: 0.6, k: 1.0}
  tip_thumb: {kernel: fingertip, weight: 0.9, k: 100.0, finger: thumb}
  tip_index: {kernel: fingertip, weight: 0.8, k: 90.0, finger: index}
  tip_middle: {kernel: fingertip, weight: 0.75, k: 80.0, finger: middle}
  tip_ring: {kernel: fingertip, weight: 0.6, k: 60.0, finger: ring}
  tip_pinky: {kernel: fingertip, weight: 0.6, k: 60.0, finger: pinky}
  joints_level1: {weight: 0.5, k: 50.0}
  joints_level2: {weight: 0.3, k: 40.0}
  wrist_linvel: {weight: 0.1, k: 1.0}
  wrist_angvel: {weight: 0.05, k: 1.0}
  joints_vel: {weight: 0.1, k: 1.0}
  finger_power: {weight: 0.5, k: 10.0}
  wrist_power: {weight: 0.5, k: 2.0}
  object_pos: {weight: 5.0, k: 80.0}
  object_rot: {weight: 3.0, k: 3.0}
  object_linvel: {weight: 0.1, k: 1.0}
  object_angvel: {weight: 0.1, k: 1.0}
  contact: null
  guidance: {weight: "${reward.w_g}", tau: "${reward.tau}"}
  alignment: {weight: "${reward.w_a}", sigma: "${reward.sigma}"}
  safety: {weight: "${reward.w_s}", delta: "${reward.delta}", lam: "${reward.lam}", f_max: "${reward.f_max}"}
  safety_penalty: {weight: "${reward.w_p}", delta: "${reward.delta}", f_max: "${reward.f_max}"}
