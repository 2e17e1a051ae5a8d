# supervisor_help_change whose vision stage also names the next instruction's directions, with one head per
# training goal (which way to go depends on what the goal names), and keeps the epoch that ranks held-out
# families' wrecks best (AUC) rather than the one that calls them best at its own threshold: a stage-only
# probe ranked wrecks better beside the directions (docs/training.md). Same stores and language model.
#   bash tools/supervisor_help.sh --recipe supervisor_help_change_dirs
# or, with the stores built:
#   python -m racer_real.train data/aug240help --out runs/supervisor_help_change_dirs \
#       --recipe training/supervisor_help_change_dirs.yaml --part supervisor
# Measured (docs/training.md): 43 min on the 2-core VM; the stage kept epoch 1 (held-out families' wrecks at
# AUC 0.986); calibration 21 of 28 at the rule's bias 8 (supervisor_help_change: 17); held out (910) at 8: 80.8%
# agreement, 92.7% assessment, help on 12 of 16 at 1.7% false help (0 of 16 with shuffled images).
name: supervisor_help_change_dirs
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens: ~0.5 s per step of 8 on two threads
    image_input: change  # the tower reads the current front image minus the step before's
  vision_pretrain:
    epochs: 8            # ~35 s each (half of every batch a wreck)
    batch_size: 32
    lr: 1.0e-3
    validation_fraction: 0.1
    targets: [goal_directions, ruin]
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
