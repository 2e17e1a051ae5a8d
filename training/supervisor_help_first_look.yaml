# supervisor_help_change_ranked with a tower that sees the scene on a first step (tiny.image_input
# scene_then_change: the change after, the image itself when nothing came before) and learns there, with a head
# per goal, which way the goal's object lies (first_directions), beside the wrecks; for `train --wrecks
# data/wrecks --first-steps data/layouts` (600 more scenes' first steps, shelf and fruit, seed 3).
#   bash tools/supervisor_help.sh --recipe supervisor_help_first_look --wrecks --first-steps
# Measured (docs/training.md): 52 min on the 2-core VM; held out (910) 81.1% agreement, 93.7% assessment, help on
# 13 of 16 at 1.6% (bias 8, the rule's); calibration 84.1% / 94.6% / 20 of 28 at 2.4%; first-step scenes right:
# 2 of 5 held out, 7 of 10 on calibration (supervisor_help_change_ranked: 3 and 4); a second seed (train and stage
# seed 1) held out 86.1% / 93.8% / 11 of 16 at 0.9% (bias 0: every bias calls over 3% of calibration steps).
name: supervisor_help_first_look
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens: ~0.5 s per step of 8 on two threads
    image_input: scene_then_change  # the current front image minus the step before's; a first step's own
  vision_pretrain:
    epochs: 8            # ~40 s each (half of every batch a wreck); first steps need ~5 of them, the
                         # wrecks are ranked best after 1-2: the epoch best at both together is kept
    batch_size: 32
    lr: 1.0e-3
    validation_fraction: 0.1
    targets: [ruin, first_directions]
    keep_by: ruin_ranking_and_directions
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
