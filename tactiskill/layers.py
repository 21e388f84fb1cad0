"""The package's layers, bottom to top: a module may import from its own layer and the ones below, never
from a layer above (``tests/test_layers.py`` checks every import, and that no import cycle exists).
Each entry names a top-level module or subpackage of :mod:`tactiskill`; a subpackage's ``__main__`` (its
command line, e.g. ``python -m tactiskill.data``) belongs to the top layer."""

LAYERS = (
    # key names, atomic files, pools, configs, run provenance and directories, phase timing, the CPU-kernel pin
    ("keys", "io", "workers", "cli", "config", "migrate", "checkpoint", "provenance", "rundir", "timing", "layers", "simd"),
    ("sim",),  # Inspire models, scene, objects, the batched MuJoCo backend, quaternion geometry
    ("data",),  # the on-disk format, calibration, 60 Hz alignment, the synthetic generator
    ("retarget",),  # human hand -> Inspire joints, tactile-constrained refinement, the demo cache
    ("rewards",),  # unweighted reward kernels and the YAML-weighted composer (the env calls them)
    ("envs",),  # the batched TorchRL env, terminations, curricula, the demo bank, observation transforms
    ("policies",),  # bases, residual actor, critic, action composition, building them from a config
    ("objectives", "collect"),  # PPO loss, penalties, the update; collecting its batches (in turn or overlapping)
    ("evaluation",),  # rollouts from frame 0, the paper's metrics, evaluation runs, the report, plots
    ("deploy",),  # 12 -> 6 retargeting, Inspire commands, the serial protocol, the player, export
    # run logging, Optuna studies and their plots, the physics demo, config checks
    ("loggers", "study_plots", "search", "demo", "checks"),
    ("train", "evaluate", "report", "archive"),  # the training loop; the evaluation, report and archive command lines
    ("__main__", "__init__"),  # the Hydra entry point and the package facade (make_env)
)
