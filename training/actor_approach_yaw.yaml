# actor_demos_far_long with a second stage that refines only the approaches to a top-down grasp
# (`refine_open_approaches_m`, `refine_max_tilt_deg`): the steps whose target lies more than 8 cm
# across the table from an open gripper and points down, where the object's shape sets the yaw.
# Stage one (1.4 cm pixels) sees a lemon as 5 x 4 pixels and a juice box as 3 x 3 and misses their
# yaw by 20-45 degrees even on its training scenes; stage two sees a 24 cm cube around stage one's
# answer at 5 mm points and pixels, trained on those approaches only (trained on every step, as
# two_stage_exp, its rotation stayed at chance on them).
# Its stage one is actor_demos_far_long's exactly, so a copy of that checkpoint trains only stage two:
#   cp -r runs/actor_demos800_long runs/approach_yaw2
#   python -m racer_real.train data/cv1320 --out runs/approach_yaw2 --recipe training/actor_approach_yaw.yaml
# Measured (2-core AMD EPYC VM): stage two 9.5 min on top of stage one's 47.0; served with
# `actor_augmentations: 16` and `actor_stage_two_augmentations: 8` in backend.yaml, oracle-instructed,
# 40 per task: 35/17/17/19 = 55.0% (docs/training.md).
name: actor_approach_yaw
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
  stage_two:
    name: tiny_approach_yaw
    views: [top, front, left]
    image_size_px: 48                     # 5 mm pixels over the 24 cm cube
    bounds_lower: [-0.12, -0.12, -0.12]   # relative to stage one's position
    bounds_upper: [0.12, 0.12, 0.12]
    voxel_m: 0.005
    max_points: 8000
    rotation_bins_centred: true
    local_rotation_features: true
    language_film: true
    rotation_crop_px: 32                  # 16 cm of every view around the target
    refine_open_approaches_m: 0.08        # = far_target_m: an open gripper's approaches only
    refine_max_tilt_deg: 30               # ... to a top-down grasp (not the drawer handle's side grasp)
    train:
      steps: 2400
      warmup_steps: 100
      checkpoint_every: 400
      augment_xyz_fraction: 0.1           # +/- 2.4 cm around the label: stands in for stage one's error
      augment_yaw_deg: 45.0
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
