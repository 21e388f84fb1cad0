# Two Inspire hands, name-prefixed rh_/lh_.
defaults:
  - inspire
  - _self_
name: inspire_bimanual
hands: [right, left]
