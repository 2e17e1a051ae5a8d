# finetune_dagger with `rewordings: 7`: each repeat of a step in an epoch (the corrections x3, the far
# approaches x3, the rarer tasks balanced) after the first is told its move in another wording. Stage
# one of finetune_dagger_reworded's chain: its stage two is replaced by that recipe's two refiners.
# Measured with them (runs/ft_reworded_all): 67.5% / 66.2% in wordings 0 / 1, no better than the
# refiners reworded alone (68.8% / 66.2%).
# Stage one's first answer moves 0.4-0.7 cm with the oracle's wording alone, the refined one 0.15-0.26
# cm (runs/ft_presses, 6 seeds x 4 wordings per task; `evaluation.first_approach --wordings 4`).
#   python -m racer_real.finetune --from-sim runs/dagger_colour_two data/real15 --replay data/dagger540 \
#       --out runs/ft_colour_rw --recipe training/finetune_dagger_reworded_base.yaml --part actor
name: finetune_dagger_reworded_base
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
rewordings: 7                           # each repeat after the first in other words (up to 8 wordings)
balance_tasks: true
far_target_repeats: 3
far_target_m: 0.08
validation_fraction: 0.1
validate_every: 200
validation_samples: 48
torch_threads: 2
seed: 0
