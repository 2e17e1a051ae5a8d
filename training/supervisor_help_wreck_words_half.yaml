# supervisor_help_wreck_words with the training split's own catastrophic steps repeated three times per epoch, not
# six (supervisor_help_repeats): with the 620 wrecks of `train --wrecks` told to the language model twice each, the
# same 152 scenes shown 42 times over seven epochs might teach it to call for help wherever a scene looks like
# one of them (the guess tested here): its false calls (1.8-4.9%, different steps for each seed) are what kept
# issue 6's bars from holding over seeds (docs/training.md). For the stores of data/wrecks_fruit, data/layouts:
#   bash tools/supervisor_help.sh --recipe supervisor_help_wreck_words_half --wrecks --fruit-wrecks --first-steps
# Measured (docs/training.md, session 42), both seeds side by side at one thread each (117 min): worse than
# supervisor_help_wreck_words on both. Held out at the rule's bias: seed 0 83.6% / 92.6% / help on 13 of 16 at
# 2.9% (bias 2), seed 1 84.8% / 91.1% / 11 of 16 at 2.3% (bias 0); calibration seed 0 79.3% / 94.0% / 22 of 28
# at 2.6%, seed 1 83.2% / 91.7% / 19 of 28 at 4.4%. Kept to reproduce that negative; the command above runs it
# on two threads (torch_threads below), which gives seed 0 another tower stage than the one-thread run had.
name: supervisor_help_wreck_words_half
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
supervisor_help_repeats: 3  # the training split's 152 wrecks three times, not six: the 620 new ones carry the rest
supervisor_wreck_repeats: 2  # each of --wrecks' 620 wrecks twice among the language model's samples
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
