# Observation assembly (YAML key lists, concatenated in this order, per hand sizes in comments).
# The actor's 5-dim tactile slot is the human force target F_human (paper §4.2: "the Actor only receives
# the target tactile reference F_human"; appendix: 376 per hand). tip_distance (the human fingertip-object
# distance, 5 per hand) is the alternative reading of that slot: obs.actor=[proprio,future_ref,bps,tip_distance].
future_horizon: 1            # future reference frames in future_ref (197 per frame and hand)
actor: [proprio, future_ref, bps, tactile_target]             # 46 + 197 + 128 + 5 = 376 per hand
critic: [proprio, future_ref, bps, tactile_target, privileged]  # + 49 = 425 per hand
