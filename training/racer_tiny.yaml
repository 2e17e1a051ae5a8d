# RACER at CPU size: pretrain actor + supervisor on a sim store on this 2-core machine.
#   python -m racer_real.train data/sim_aug --out runs/racer_sim
# Measured here (2 cores): the tiny actor (actor_tiny.yaml, 64 px x 3 views, width 128) takes
# 0.65-0.9 s per batch-8 step with 1 torch thread (7.9 s with 2 on a loaded machine), so threads
# are 1 and 1500 steps take ~18 min; the supervisor epoch ~9 min. This recipe made the shipped
# checkpoints/racer_sim_tiny (see its model_card.md). docs/training.md.
name: racer_tiny
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
actor_overrides:
  train:
    steps: 1500
    checkpoint_every: 250
supervisor_overrides:
  train:
    epochs: 1  # 185 steps, 8.6 min at 2.6 s/step (224 px); the shipped racer_sim_tiny used this
    batch_size: 8
    torch_threads: 1
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich                       # rich | simple | rich_no_failure_analysis | heuristic | none
transitions: [expert, intermediate, recovery] # what the actor imitates (never perturbation/catastrophic)
validation_fraction: 0.1                      # of episode families (an expert demo and its augmentations)
validate_every: 250
validation_samples: 48
supervisor_validation_samples: 16
supervisor_image_px: 224
torch_threads: 1
seed: 0
