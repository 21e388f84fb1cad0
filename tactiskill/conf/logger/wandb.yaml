# TorchRL's W&B logger (offline unless offline=false and you are logged in) plus CSV files.
backends: [wandb, csv]
project: tactiskill
offline: true
group: null
