# Two Inspire hands, name-prefixed rh_/lh_.
defaults:
  - inspire
  - _self_
name: inspire_bimanual
hands: [right, left]
retarget:                  # the refinement's defaults for bimanual sequences (dataset.retarget.* overrides them)
  segment_weight: 1.0      # palm and proximal links attracted where the glove says they press: big boxes and lids
  transfer_weight: 1.0     # are held between palms and phalanges, not by the distal pads alone
