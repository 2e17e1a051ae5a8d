# finetune_dagger_presses with `rewordings: 7`: each real crop's 8 repeats are told their move in 8
# wordings (the stored one and 7 more template phrasings) instead of 8 times the same. The same weights
# told other words in the closed loop scored 61.2% and 52.5% (docs/evaluation.md): the hypothesis was that
# the refiners learnt the 60 demos' words along with their moves. Stage one is finetune_dagger's (kept),
# both refiners are fine-tuned from their sim weights. Measured (real domain, oracle, 20 per task, wordings 0 / 1):
# 68.8% / 66.2% against finetune_dagger_presses' 66.2% / 65.0%, within the noise (docs/training.md,
# "Other words"); 16 min alone. On a copy of a finished finetune_dagger folder without its stage two:
#   cp -r runs/ft_colour runs/ft_reworded && rm -rf runs/ft_reworded/actor/stage_two
#   python -m racer_real.finetune --from-sim runs/dagger_colour_presses data/real15 --replay data/cv1320 \
#       --out runs/ft_reworded --recipe training/finetune_dagger_reworded.yaml --part actor
name: finetune_dagger_reworded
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
rewordings: 7                           # ... each of the 8 told its move in its own words
