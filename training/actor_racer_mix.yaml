# actor_demos_far_long with RACER's recovery data: the 800 demos plus their failure-recovery
# augmentation (each perturbed step followed by the correction that undoes it), with the demos'
# expert steps imitated once. Build the store (the demos' ids stay, so each augmented episode's
# parent is there and lands on its side of the validation split):
#   cp -al data/demos800 data/mix800                   # hard links: annotate rewrites by rename
#   python -m racer_real.augment data/demos800 --out data/aug800 --candidates 4 --keep 2 --workers 2
#   python -m racer_real.annotate data/aug800
#   python -m racer_real.dataset merge data/aug800 --into data/mix800
#   python -m racer_real.train data/mix800 --out runs/actor_racer_mix --recipe training/actor_racer_mix.yaml
# The measured store augmented part of the demos: the first 94 drawer demos (an interrupted run of
# the command above) and the first 35 of each other task, through a store of symlinks to them
# (store.json copied, episode folders linked under their own names) augmented into its own --out.
# Measured (2-core AMD EPYC VM): 63.7 min,
# oracle-instructed with actor_augmentations: 16, 40 per task: 40/12/18/10 = 50.0% (docs/training.md).
name: actor_racer_mix
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true
  language_film: true
  rotation_crop_px: 16
  train:
    steps: 9500
    warmup_steps: 200
    checkpoint_every: 400
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
expert_steps_once: true
balance_tasks: true
far_target_repeats: 3
far_target_m: 0.08
validation_fraction: 0.1
validate_every: 1750
validation_samples: 48
torch_threads: 2
seed: 0
