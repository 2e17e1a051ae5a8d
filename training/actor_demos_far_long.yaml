# actor_demos_far_hour trained 9500 steps instead of 7000 (52 min on the 2-core VM, inside the hour):
# its keyframe errors on the training scenes say it underfits. Re-annotate data/demos800 first if it
# was labelled before push_buttons' presses were told apart from grasps:
#   python -m racer_real.annotate data/demos800 --overwrite
#   python -m racer_real.train data/demos800 --out runs/actor_demos800_long --recipe training/actor_demos_far_long.yaml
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
