# The benchmark (the paper's evaluation protocol at its size): 73 synthetic sequences, a third each
# right hand, left hand and bimanual, every task but tilt_pour (it rarely holds), generated from a seed of its own, plus 8 held-out
# sequences for generalisation. The 73 form split `train`: each is trained on and evaluated from frame
# 0 by its configuration's policy; the held-out 8 are split `eval`.
#   python -m tactiskill -m sweep=ablation          (robot=inspire,inspire_left,inspire_bimanual)
defaults: [synthetic]
name: bench
num_sequences: 81
holdout: 8                   # sequences of the eval split (the rest, 73, are the benchmark)
seed: 1
balance: true                # 27 sequences from each of RH, LH and BiH
version: 3                   # the data version the ablation study runs on (version 4 changes the egg, 3 of 81 sequences)
