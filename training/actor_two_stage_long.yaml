# actor_demos_far_long with RVT-2's second stage: stage two sees a 30 cm cube around stage one's
# answer at 5 mm points and 4.7 mm pixels (stage one: 1 cm points, 1.4 cm pixels). Its stage one
# is actor_demos_far_long's exactly, so a copy of that checkpoint trains only stage two:
#   cp -r runs/actor_demos800_long runs/two_stage_exp
#   python -m racer_real.train data/demos800 --out runs/two_stage_exp --recipe training/actor_two_stage_long.yaml
# Measured (2-core AMD EPYC VM): stage two 35.0 min on top of stage one's 47.0. Its position beats
# stage one's on the top-down keyframes, its rotation is worse everywhere: serve it with
# `actor_stage_two_answers: position` in backend.yaml; oracle-instructed, TTA 16, 40 per task:
# 14/11/34/15 = 46.2% (buttons 34 of 40, the drawer's approach refused), and with
# `actor_stage_two_max_shift_m: 0.03` 20/14/34/14 = 51.2% (docs/training.md).
name: actor_two_stage_long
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
    name: tiny_stage_two
    views: [top, front, left]
    bounds_lower: [-0.15, -0.15, -0.15]   # relative to stage one's position: a 30 cm cube
    bounds_upper: [0.15, 0.15, 0.15]
    voxel_m: 0.005
    max_points: 16384
    rotation_bins_centred: true
    local_rotation_features: true
    language_film: true
    rotation_crop_px: 32                  # 15 cm of every view around the target
    train:
      steps: 3000
      warmup_steps: 200
      checkpoint_every: 400
      augment_xyz_fraction: 0.1           # +/- 3 cm around the label: stands in for stage one's error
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
