# finetune_dagger.yaml with stage two fine-tuned at a tenth of the learning rate. The shipped recipe's
# stage two trains 6 epochs of the ~140 real approach crops (103 steps) at 3e-4 and coarsens the sim
# stage two's grasp yaw: the first approach from home reaches its keyframe (2 cm / 6 deg) for 19 of 53
# juice boxes and 11 of 23 bananas (real domain, seeds 100-199, evaluation.first_approach), 26 and 13 at
# 3e-5 (lemons 15 -> 10 of 43, a count that moved that much between two probes). Closed loop (real
# domain, oracle, seed group 0, 20 per task): 19/8/11/9 = 58.8% against the shipped recipe's 57.5%,
# within what 20 per task can tell; measured on the colour chain (runs/ft_colour's stage one, stage two
# from runs/dagger_colour_two; docs/training.md, "Where the fine-tuned actor misses").
# On a finished finetune_dagger folder only stage two retrains (about a minute): copy it, remove
# its actor/stage_two/, and run
#   python -m racer_real.finetune --from-sim runs/dagger_two data/real15 --replay data/dagger540 \
#       --out runs/ft_gentle --recipe training/finetune_dagger_gentle_two.yaml --part actor
name: finetune_dagger_gentle_two
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:                        # the architecture as trained in sim, so --scratch builds the same
  local_rotation_features: true
  language_film: true
  rotation_crop_px: 16
  train:
    optimizer: adamw
    lr: 0.0003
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
      lr: 0.00003                       # a tenth: ~140 real crops 6 times over at 3e-4 coarsen the yaw
      warmup_steps: 20
      checkpoint_every: 100
      augment_xyz_fraction: 0.1
      augment_yaw_deg: 45.0
scratch_overrides:                      # from random weights the sim recipe's learning rate
  actor:
    train: {lr: 0.001}
    stage_two: {train: {lr: 0.001}}
actor_epochs: 6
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
