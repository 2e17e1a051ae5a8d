# supervisor_help_first_look with the wrecks of `train --wrecks` told to the language model too, twice each per
# epoch (supervisor_wreck_repeats), not to the vision tower's ruin stage alone: the held-out help calls lost in
# every run so far are fruit wrecks, and the language model learnt to ask for help from the training split's 152
# wrecks only, 38 of them fruit (docs/training.md). For the 620 wrecks of data/wrecks_fruit:
#   bash tools/supervisor_help.sh --recipe supervisor_help_wreck_words --wrecks --fruit-wrecks --first-steps
# Measured (docs/training.md): 72 min on the 2-core VM; held out (910) 85.3% agreement, 93.3% assessment, help on
# 15 of 16 at 1.8% (bias 0, the rule's: every bias calls over 3% of calibration steps); calibration (other
# scenes) 80.3% / 93.0% / 24 of 28 at 4.5%; a second seed (stage and train seed 1) held out 84.7% / 91.4% / 13
# of 16 at 2.7%, calibration 80.6% / 90.7% / 20 of 28 at 4.9%.
name: supervisor_help_wreck_words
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
supervisor_wreck_repeats: 2  # each of --wrecks' 620 wrecks twice among the language model's samples
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
