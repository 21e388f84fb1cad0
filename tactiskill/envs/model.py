"""Compiling a tracking env's MuJoCo model and indexing it: the scene (hands, every demo's objects in
their garage), the sensors the env reads each step, and per-world tables (which object a world tracks,
every object's qpos per demo and frame)."""

from __future__ import annotations

import numpy as np
import torch

from ..retarget.depth import joint_layout
from ..retarget.kinematics import HAND_BODIES
from ..sim.inspire import FINGERS
from ..sim.objects import ObjectSpec
from ..sim.physics import add_actuator_force_sensor, add_frame_pos_sensor, add_net_contact_sensor, sensor_adr
from ..sim.scene import HAND_PREFIX, SceneConfig, build_scene
from .config import DISTAL


def object_friction(cfg, bank, name: str) -> float:
    """``env.object_friction`` where set, else the manifest's friction of the object, else 1.0."""
    if cfg.object_friction is not None:
        return float(cfg.object_friction)
    f = bank.obj_friction.get(name)
    return 1.0 if f is None else float(f)


def build_model(env):
    cfg, bank = env.cfg, env.bank
    objs = [ObjectSpec(n, bank.obj_mesh[n], mass=bank.obj_mass[n], pos=garage(env, k), friction=object_friction(cfg, bank, n))
            for k, n in enumerate(bank.all_objects)]
    spec = build_scene(SceneConfig(hands=env.sides, actuation="independent", objects=objs, wrist=cfg.wrist))
    # what the env reads each step besides qpos/qvel comes from sensors (see physics.py): tracked
    # frame and fingertip positions, finger and wrist actuator forces, net contact force per distal link
    for s in env.sides:
        p = HAND_PREFIX[s]
        for name in dict.fromkeys([*HAND_BODIES, *(f"{f}_tip" for f in FINGERS)]):
            add_frame_pos_sensor(spec, p + name)
        for a in spec.actuators:
            if a.name.startswith(p):
                add_actuator_force_sensor(spec, a.name)
        for finger in FINGERS:
            add_net_contact_sensor(spec, p + DISTAL[finger])
    m = env.mj_model = spec.compile()
    env.joint_names = [m.joint(i).name for i in range(m.njnt)]
    jn = [n for n in env.joint_names if n.startswith(HAND_PREFIX[env.sides[0]]) and "wrist" not in n]
    env.finger_joints = [n[len(HAND_PREFIX[env.sides[0]]):] for n in jn]
    H = env.num_hands
    env._free_q = np.zeros((H, 7), int)
    env._free_v = np.zeros((H, 6), int)
    env._finger_q = np.zeros((H, 12), int)
    env._finger_v = np.zeros((H, 12), int)
    env._finger_act = np.zeros((H, 12), int)
    env._wrist_act = np.zeros((H, 6), int)
    env._mocap = np.zeros(H, int)
    env._base = np.zeros(H, int)
    env._distal_force_adr = np.zeros((H, 5), int)
    env._pad_adr = np.zeros((H, 5, len(cfg.finger_segments)), int)
    for hi, s in enumerate(env.sides):
        p = HAND_PREFIX[s]
        fj = m.joint(f"{p}wrist_free")
        env._free_q[hi] = fj.qposadr[0] + np.arange(7)
        env._free_v[hi] = fj.dofadr[0] + np.arange(6)
        for j, name in enumerate(env.finger_joints):
            jj = m.joint(p + name)
            env._finger_q[hi, j], env._finger_v[hi, j] = jj.qposadr[0], jj.dofadr[0]
            env._finger_act[hi, j] = m.actuator(f"{p}act_{name}").id
        for k, ax in enumerate(("x", "y", "z", "rx", "ry", "rz")):
            env._wrist_act[hi, k] = m.actuator(f"{p}wrist_{ax}").id
        env._mocap[hi] = m.body(f"{p}wrist_target").mocapid[0]
        env._base[hi] = m.body(f"{p}base").id
        for f, finger in enumerate(FINGERS):
            env._distal_force_adr[hi, f] = m.sensor(f"netforce_{p}{DISTAL[finger]}").adr[0]
            for g, seg in enumerate(cfg.finger_segments):
                env._pad_adr[hi, f, g] = m.sensor(f"{p}touch_{finger}_{seg}").adr[0]
    # index tensors into the per-step arrays (hands along dim 0), on the env's device
    dev = env.device
    t = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.long, device=dev)
    pre = [HAND_PREFIX[s] for s in env.sides]
    xyz = np.arange(3)
    env._i_points = t(sensor_adr(m, [[f"pos_{p}{f}" for f in HAND_BODIES] for p in pre])[..., None] + xyz)
    env._i_tips = t(sensor_adr(m, [[f"pos_{p}{f}_tip" for f in FINGERS] for p in pre])[..., None] + xyz)
    env._i_tau = t(sensor_adr(m, [[f"frc_{m.actuator(a).name}" for a in row] for row in env._finger_act]))
    env._i_wrench = t(sensor_adr(m, [[f"frc_{m.actuator(a).name}" for a in row] for row in env._wrist_act]))
    env._i_wp, env._i_wq = t(env._free_q[:, :3]), t(env._free_q[:, 3:])  # [H, 3], [H, 4]
    env._i_wv, env._i_ww = t(env._free_v[:, :3]), t(env._free_v[:, 3:])
    env._i_fq, env._i_fv = t(env._finger_q.reshape(-1)), t(env._finger_v.reshape(-1))  # [12 H]
    env._i_pads = t(env._pad_adr)  # [H, 5, segments] touch-sensor addresses
    env._obj_q = {n: m.joint(f"{n}_free").qposadr[0] + np.arange(7) for n in env.bank.all_objects}
    env._obj_v = {n: m.joint(f"{n}_free").dofadr[0] + np.arange(6) for n in env.bank.all_objects}
    env._obj_body = {n: m.body(n).id for n in env.bank.all_objects}
    lo = np.array([m.joint(f"{HAND_PREFIX[env.sides[0]]}{n}").range[0] for n in env.finger_joints])
    hi_ = np.array([m.joint(f"{HAND_PREFIX[env.sides[0]]}{n}").range[1] for n in env.finger_joints])
    env.q_lower = torch.tensor(lo, dtype=torch.float32, device=dev)
    env.q_upper = torch.tensor(hi_, dtype=torch.float32, device=dev)
    env._tip_threshold = torch.tensor(cfg.tip_threshold, dtype=torch.float32, device=dev)
    env._lead = (cfg.wrist.kv_pos / cfg.wrist.kp_pos, cfg.wrist.kv_rot / cfg.wrist.kp_rot)
    # which finger each of the 12 joints belongs to, and which joints flex (all but the thumb yaw)
    finger, flex = joint_layout(env.finger_joints)
    env.joint_finger, env.flex_mask = torch.from_numpy(finger).to(dev), torch.from_numpy(flex).float().to(dev)


def garage(env, k):
    """Parking spot of object k: far from the hands and from each other, in the air. A parked object
    floats (an external force cancels its weight, see ``_assign_objects``), so it makes no contacts
    and costs the solver nothing."""
    g = env.cfg.garage
    return (g[0] + 0.6 * k, g[1], g[2] + 1.0)


def object_table(env) -> None:
    """Free-joint qpos of every scene object for every (demo, frame): the demo's own objects follow
    their trajectories, the others rest in the garage. Makes partial resets one gather."""
    b = env.bank
    env._obj_cols = np.concatenate([env._obj_q[n] for n in b.all_objects])
    table = np.zeros((b.num_demos, b.max_len, len(env._obj_cols)))
    for d in range(b.num_demos):
        for k, name in enumerate(b.all_objects):
            cols = slice(7 * k, 7 * k + 7)
            if name in b.demo_objects[d] and not env.cfg.hand_only:
                pos, quat = b.demo_objects[d][name]
                table[d, :, cols] = np.concatenate([pos, quat], 1)[: b.max_len]
            else:
                table[d, :, cols] = np.r_[garage(env, k), 1.0, 0.0, 0.0, 0.0]
    env._obj_qpos_table = table


def assign_objects(env) -> None:
    """Per world and hand: the body id and free-joint dof indices of the object it tracks."""
    names = [[env.bank.obj_names[d][hi] for hi in range(env.num_hands)] for d in env.demo_idx.tolist()]
    env._w_obj_body = np.array([[env._obj_body[n] for n in row] for row in names])  # [N, H]
    env._w_obj_v = np.array([[env._obj_v[n] for n in row] for row in names])  # [N, H, 6]
    dev = env.device
    env._w_obj_mass = torch.tensor(env.mj_model.body_mass[env._w_obj_body] * 9.81, dtype=torch.float32, device=dev)
    env._w_obj_ipos = torch.tensor(env.mj_model.body_ipos[env._w_obj_body], dtype=torch.float32, device=dev)
    env._last_frame = env.bank.length[env.demo_idx] - 1  # [N]: a world's episode ends there
    env._rows = torch.arange(env.num_envs, device=dev)[:, None]
    env._i_obj_q = torch.as_tensor(np.array([[env._obj_q[n] for n in row] for row in names]), device=dev)  # [N, H, 7]
    env._i_obj_v = torch.as_tensor(env._w_obj_v, device=dev)
    # objects outside a world's demo are parked; _apply_curricula floats them against gravity
    parked = np.zeros((env.num_envs, env.mj_model.nbody), dtype=bool)
    for w, d in enumerate(env.demo_idx.tolist()):
        for name in env.bank.all_objects:
            if env.cfg.hand_only or name not in env.bank.demo_objects[d]:
                parked[w, env._obj_body[name]] = True
    env._parked = parked  # [N, nbody]
