# The actor alone at CPU size in under an hour on the whole 2-core VM, as actor_only_hour but
# coarse-to-fine (RVT-2): stage one finds the place in the whole scene, stage two sees a 30 cm
# cube around stage one's answer at 5 mm points and 4.7 mm pixels (stage one: 1 cm points and
# 1.4 cm pixels) and predicts the position again and the rotation.
#   python -m racer_real.train data/aug60v2 --out runs/actor_two_stage --recipe training/actor_two_stage_hour.yaml
#   python -m racer_real.evaluate --checkpoint runs/actor_two_stage --instructions oracle --episodes 20
name: actor_two_stage_hour
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true   # RVT-2's rotation features at the gripper's pixels
  language_film: true             # the goal's object reaches the per-view layers (actor/config.py)
  train:
    steps: 3700          # two threads: 0.42 s/step (measured on a 30-step run)
    warmup_steps: 200
    checkpoint_every: 400
  stage_two:
    name: tiny_stage_two
    views: [top, front, left]
    bounds_lower: [-0.15, -0.15, -0.15]   # relative to stage one's position: a 30 cm cube
    bounds_upper: [0.15, 0.15, 0.15]
    voxel_m: 0.005
    max_points: 16384      # the crop's points, seldom subsampled (density as at inference)
    local_rotation_features: true
    language_film: true
    train:
      steps: 3500          # 0.41 s/step: with data and crops ~53 min in all
      warmup_steps: 200
      checkpoint_every: 400
      augment_xyz_fraction: 0.15   # +/- 4.5 cm around the label: stands in for stage one's error
      augment_yaw_deg: 45.0
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 1800
validation_samples: 48
torch_threads: 2
seed: 0
