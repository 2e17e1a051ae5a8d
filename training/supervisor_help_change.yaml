# supervisor_help_ruin with a tower that reads the change from the step before (tiny.image_input: change,
# the current front image minus the one before): a wreck is a change (a can that stood now lies), which one
# image of a scene the tower never saw did not show it (docs/training.md). Same stores, stage and LM.
#   bash tools/supervisor_help.sh --recipe supervisor_help_change
# or, with the stores built:
#   python -m racer_real.train data/aug240help --out runs/supervisor_help_change \
#       --recipe training/supervisor_help_change.yaml --part supervisor
# Measured (docs/training.md): 53 min on the 2-core VM; the stage kept epoch 1 (12 of 20 held-out families'
# wrecks at 0.5% false alarms); held out (910) at the calibration-chosen bias 8: 82.4% agreement, 94.2%
# assessment, help on 12 of 16 at 1.1% false help (0 of 16 with shuffled images).
name: supervisor_help_change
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
