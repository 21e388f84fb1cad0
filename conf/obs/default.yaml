# Observation assembly (YAML key lists, concatenated in this order, per hand sizes in comments).
future_horizon: 1            # future reference frames in future_ref (197 per frame and hand)
actor: [proprio, future_ref, bps, tip_distance]            # 46 + 197 + 128 + 5 = 376 per hand
critic: [proprio, future_ref, bps, tip_distance, privileged]  # + 49 = 425 per hand
