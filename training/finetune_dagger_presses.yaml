# finetune_dagger_mix_two with actor_refine_presses_colour's refiner of the presses beside its stage two
# (`stage_two_closed`: an empty closed gripper's moves), fine-tuned from its sim weights on the same
# mix: the real crops x 8 beside the replayed sim ones. Stage one and stage two are finetune_dagger_mix_two's
# exactly, so a copy of a finished finetune_dagger_mix_two folder fine-tunes only the new refiner:
#   cp -r runs/ft_s2mix runs/ft_presses
#   python -m racer_real.finetune --from-sim runs/dagger_colour_presses data/real15 --replay data/cv1320 \
#       --out runs/ft_presses --recipe training/finetune_dagger_presses.yaml --part actor
name: finetune_dagger_presses
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:                        # the architecture as trained in sim, so --scratch builds the same
  local_rotation_features: true
  language_film: true
  rotation_crop_px: 16
  train:
    optimizer: adamw
    lr: 0.0003
    steps: 4080                         # = finetune_dagger's 6 epochs of real15: its stage one is kept
    warmup_steps: 20
    checkpoint_every: 100
  stage_two:
    name: tiny_approach_yaw
    views: [top, front, left]
    image_size_px: 48
    bounds_lower: [-0.12, -0.12, -0.12]
    bounds_upper: [0.12, 0.12, 0.12]
    voxel_m: 0.005
    max_points: 8000
    rotation_bins_centred: true
    local_rotation_features: true
    language_film: true
    rotation_crop_px: 32
    refine_open_approaches_m: 0.08
    refine_max_tilt_deg: 30
    train:
      optimizer: adamw
      lr: 0.0003
      steps: 1500                       # ~5.6 passes over the 2148 crops (134 real x 8, 1076 sim)
      warmup_steps: 20
      checkpoint_every: 100
      augment_xyz_fraction: 0.1
      augment_yaw_deg: 45.0
  stage_two_closed:
    name: tiny_presses
    views: [top, front, left]
    image_size_px: 48
    bounds_lower: [-0.12, -0.12, -0.12]
    bounds_upper: [0.12, 0.12, 0.12]
    voxel_m: 0.005
    max_points: 8000
    rotation_bins_centred: true
    local_rotation_features: true
    language_film: true
    rotation_crop_px: 32
    refine_open_approaches_m: 0.08
    refine_max_tilt_deg: 30
    refine_closed_moves: true
    refine_closed_below_width_m: 0.005
    train:
      optimizer: adamw
      lr: 0.0003
      steps: 3000                       # ~3.6 passes over its 6746 crops (448 real x 8, 3162 sim)
      warmup_steps: 20
      checkpoint_every: 100
      augment_xyz_fraction: 0.1
      augment_yaw_deg: 45.0
scratch_overrides:                      # from random weights the sim recipe's learning rate
  actor:
    train: {lr: 0.001}
    stage_two: {train: {lr: 0.001}}
    stage_two_closed: {train: {lr: 0.001}}
actor_epochs: 0                         # the steps as set: stage one's is finished already
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
recovery_repeats: 3                     # as actor_dagger.yaml: each correction three times per epoch
balance_tasks: true
far_target_repeats: 3
far_target_m: 0.08
validation_fraction: 0.1
validate_every: 200
validation_samples: 48
torch_threads: 2
seed: 0
replay_transitions: [expert]
store_repeats: 8                        # each refiner's real crops x 8 beside the replayed sim ones
