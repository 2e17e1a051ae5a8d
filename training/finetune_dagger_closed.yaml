# finetune_dagger with the second stage that also refines the closed gripper's moves (carries,
# presses; `refine_closed_moves`, training/actor_refine_closed_colour.yaml), from its sim
# checkpoint. Stage one is finetune_dagger's exactly, so a copy of a finished finetune_dagger run
# without its stage two fine-tunes only stage two on top (about a minute plus the data):
#   cp -r runs/ft_colour runs/ft_closed && rm -rf runs/ft_closed/actor/stage_two
#   python -m racer_real.finetune --from-sim runs/dgc_closed data/real15 --replay data/dagger540 \
#       --out runs/ft_closed --recipe training/finetune_dagger_closed.yaml --part actor
name: finetune_dagger_closed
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
    refine_closed_moves: true
    train:
      optimizer: adamw
      lr: 0.0003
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
