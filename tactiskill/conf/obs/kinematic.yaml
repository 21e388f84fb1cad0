# The kinematic baseline's observations: no human tactile signal anywhere. The actor's 5-dim tactile slot
# carries the human fingertip-object distance instead (kinematic, from the retargeting), so the network
# keeps the paper's 376 inputs per hand; the critic gets the same slot plus the privileged keys.
defaults: [default]
actor: [proprio, future_ref, bps, tip_distance]             # 46 + 197 + 128 + 5 = 376 per hand
critic: [proprio, future_ref, bps, tip_distance, privileged]  # + 49 = 425 per hand
