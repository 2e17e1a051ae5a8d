# actor_demos_far_hour trained 9500 steps instead of 7000 (inside the hour on the 2-core VM):
# its keyframe errors on the training scenes say it underfits. Re-annotate data/demos800 first if it
# was labelled before push_buttons' presses were told apart from grasps:
#   python -m racer_real.annotate data/demos800 --overwrite
#   python -m racer_real.train data/demos800 --out runs/actor_demos800_long --recipe training/actor_demos_far_long.yaml
# Measured (2-core AMD EPYC VM): 47.0 min, held out 10.2 mm / 96% within 2 cm / 0.9 deg; with
# actor_augmentations: 16 in backend.yaml, oracle-instructed, 40 per task: 50.0% (docs/training.md).
name: actor_demos_far_long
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
transitions: [expert]
balance_tasks: true
far_target_repeats: 3
far_target_m: 0.08
validation_fraction: 0.1
validate_every: 1750
validation_samples: 48
torch_threads: 2
seed: 0
