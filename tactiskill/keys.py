"""Every TensorDict key tactiskill reads or writes (one place; no string literals elsewhere).

Per-hand quantities are concatenated over hands in ("right", "left") order along the last dim.
"""

ACTION = "action"
REWARD = "reward"
DONE = "done"
TERMINATED = "terminated"
TRUNCATED = "truncated"
SUCCESS = "success"
FAILURE_CAUSE = "failure_cause"

# bookkeeping
DEMO_INDEX = "demo_index"
FRAME = "frame"
IS_INIT = "is_init"  # [1] True on a world's first step after a reset (TorchRL InitTracker)

# proprioception (raw leaves)
JOINT_POS = "joint_pos"  # [12 H] rad
JOINT_VEL = "joint_vel"  # [12 H] rad/s
WRIST_QUAT = "wrist_quat"  # [4 H] wxyz
WRIST_LINVEL = "wrist_linvel"  # [3 H] m/s
WRIST_ANGVEL = "wrist_angvel"  # [3 H] rad/s

# simulated state used by rewards and privileged observations
WRIST_POS = "wrist_pos"  # [3 H] m (world; never an actor input)
TIP_POS = "tip_pos"  # [H, 5, 3]
BODY_POS = "body_pos"  # [H, 17, 3] the HAND_BODIES (retarget/kinematics.py), the 15 tracked first
BODY_VEL = "body_vel"  # [H, 17, 3] m/s (finite difference over the last control step)
OBJ_POS = "obj_pos"  # [3 H]
OBJ_QUAT = "obj_quat"  # [4 H]
OBJ_LINVEL = "obj_linvel"  # [3 H]
OBJ_ANGVEL = "obj_angvel"  # [3 H]
OBJ_COM = "obj_com"  # [3 H]
OBJ_WEIGHT = "obj_weight"  # [1 H] N
F_SIM = "f_sim"  # [5 H] N, finger-wise normal force (touch pads)
TIP_FORCE = "tip_force"  # [H, 5, 3] N, fingertip-link contact force vectors (world)

# transform outputs
PROPRIO = "proprio"  # [46 H]
TACTILE_TARGET = "tactile_target"  # [5 H] F_human at t (N)
TIP_DISTANCE = "tip_distance"  # [5 H] human fingertip-to-object distance (m)
FUTURE_REF = "future_ref"  # [197 H] future reference deltas
BPS = "bps"  # [128 H]
PRIVILEGED = "privileged"  # [49 H]
OBSERVATION = "observation"
CRITIC_OBSERVATION = "critic_observation"

# policy outputs
BASE_ACTION = "base_action"  # [18 H] the frozen base's env command
RESIDUAL = "residual"  # [12 H or 18 H] the learned residual
RESIDUAL_GATE = "residual_gate"  # [as residual] per-dim residual weight (algo.residual.gate=contact)
STATE_VALUE = "state_value"

PRIVILEGED_KEYS = (WRIST_POS, OBJ_POS, OBJ_QUAT, OBJ_LINVEL, OBJ_ANGVEL, OBJ_COM, OBJ_WEIGHT, F_SIM, TIP_FORCE,
                   JOINT_VEL, PRIVILEGED, CRITIC_OBSERVATION)
"""Keys an actor (or a deployed policy) must never read."""


def reward_key(term: str) -> str:
    return f"reward_{term}"
