"""TactiSkill's Optuna sweeper for Hydra (``hydra/sweeper=optuna``), on a current Optuna."""
