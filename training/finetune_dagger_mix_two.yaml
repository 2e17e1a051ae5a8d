# finetune_dagger.yaml's stage two fine-tuned on the real approach crops against the sim ones it was
# trained on: `--replay data/cv1320` with `replay_transitions: [expert]` adds the 1076 sim expert
# approaches, and `store_repeats: 8` repeats each of the 134 real ones 8 times, half and half. The
# replay alone (real crops once) kept the sim yaw but drowned the real domain's centimetre (buttons
# 12 -> 3 of 20); half and half keeps both. Closed loop (real domain, oracle, seed group 0, 20 per
# task): 20/7/11/11 = 61.2% against the shipped recipe's 19/7/12/8 = 57.5% (docs/training.md,
# "Where the fine-tuned actor misses"); 1500 steps, 17 min beside other runs (4.9 min alone for ft_s2replay).
# For a finished finetune_dagger folder only (its stage one kept: the steps match it): copy it,
# remove its actor/stage_two/, and run
#   python -m racer_real.finetune --from-sim runs/dagger_colour_two data/real15 --replay data/cv1320 \
#       --out runs/ft_s2mix --recipe training/finetune_dagger_mix_two.yaml --part actor
name: finetune_dagger_mix_two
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
scratch_overrides:                      # from random weights the sim recipe's learning rate
  actor:
    train: {lr: 0.001}
    stage_two: {train: {lr: 0.001}}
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
store_repeats: 8                        # 134 real approach crops x 8 beside 1076 replayed sim ones
