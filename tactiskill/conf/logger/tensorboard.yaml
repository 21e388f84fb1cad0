# TorchRL's TensorBoard logger plus CSV files: `tensorboard --logdir <run>/logs/tensorboard` (or a sweep dir).
backends: [tensorboard, csv]
project: tactiskill
offline: true
group: null
