# Single left Inspire hand (the mirror of the right one; the left-hand sequences of a dataset).
defaults:
  - inspire
  - _self_
name: inspire_left
hands: [left]
