# actor_demos_hour with the approaches to the next object three times per epoch (`far_target_repeats`:
# targets over 8 cm from the gripper across the table: 36% of the steps) and, through actor_tiny.yaml, rotation
# bins centred on 0 and +-180 degrees. On data/demos800 (actor_demos_hour.yaml says how to build it):
#   python -m racer_real.train data/demos800 --out runs/actor_demos800_far --recipe training/actor_demos_far_hour.yaml
#   python -m racer_real.evaluation.keyframes runs/actor_demos800_far data/unseen_s7   # the per-keyframe table
name: actor_demos_far_hour
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true
  language_film: true
  rotation_crop_px: 16
  train:
    steps: 7000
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
