"""Training RACER end to end: recipes, sim pretraining, few-shot fine-tuning and the checkpoint folder.

    from racer_real.training import load_recipe, pretrain, finetune
    recipe = load_recipe("training/racer_tiny.yaml")
    report = pretrain(recipe, "data/sim_aug", "runs/racer_sim")
    report = finetune(load_recipe("training/finetune_tiny.yaml"), "data/real", "runs/racer_ft",
                      from_sim="runs/racer_sim")
"""

from racer_real.training.checkpoint import RacerCheckpoint
from racer_real.training.pipeline import TrainingReport, finetune, pretrain
from racer_real.training.recipe import Recipe, load_recipe
from racer_real.training.threads import torch_threads

__all__ = ["RacerCheckpoint", "Recipe", "TrainingReport", "finetune", "load_recipe", "pretrain", "torch_threads"]
