# Stage-1 env: objects parked away from the hands, only the hand thresholds end an episode.
defaults: [default]
hand_only: true
terminate_on_object: false
missed_contact: false
