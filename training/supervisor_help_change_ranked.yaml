# supervisor_help_change with its stage's epoch kept by how well it ranks the held-out families' wrecks (AUC,
# keep_by: ruin_ranking), for a stage that also learns another store's wrecks (train --wrecks): with three times
# the wrecks the calls at the head's own threshold say more about how many it sees than how well it tells them.
# Without --wrecks it keeps supervisor_help_change's epoch 1 with the same weights (docs/training.md).
#   bash tools/supervisor_help.sh --recipe supervisor_help_change_ranked --wrecks
# Measured (docs/training.md): 44 min on the 2-core VM; calibration 22 of 28 wrecks at 2.5% false help (bias 4,
# the rule's; supervisor_help_change 17 of 28); held out (910): 84.6% agreement, 93.7% assessment, help on 12
# of 16 at 1.1%; a second seed (train and stage seed 1) 79.9% / 91.1% / 13 of 16 at 2.3% (its rule's bias 8).
name: supervisor_help_change_ranked
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens: ~0.5 s per step of 8 on two threads
    image_input: change  # the tower reads the current front image minus the step before's
  vision_pretrain:
    epochs: 8            # ~35 s each (half of every batch a wreck); the epoch that tells held-out
                         # families' wrecks apart best is kept
    batch_size: 32
    lr: 1.0e-3
    validation_fraction: 0.1
    targets: [ruin]
    keep_by: ruin_ranking
    freeze: true
  train:
    epochs: 7
    batch_size: 8
    lr: 1.0e-3
    warmup_steps: 50
    checkpoint_every: 200
    torch_threads: 2
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
supervisor_help_repeats: 6
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
