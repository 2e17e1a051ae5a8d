# Few-shot fine-tune of the two-stage DAgger actor (runs/dagger_two: actor_dagger.yaml's stage one,
# actor_approach_yaw.yaml's stage two) on 15 demos per task in the twin's real domain, each with 3
# perturbations; --scratch trains the same two-stage architecture from random weights for the same
# epochs of the real demos (no replay), the comparison. Actor only: evaluate with oracle instructions.
#   python -m racer_real.record_demo --sim --domain real --task all --demos 15 --perturbations 3 --out data/real15
#   python -m racer_real.annotate data/real15
#   python -m racer_real.finetune --from-sim runs/dagger_two data/real15 --replay data/dagger540 \
#       --out runs/ft_dagger3 --recipe training/finetune_dagger.yaml --part actor
#   python -m racer_real.finetune --scratch data/real15 --out runs/scratch_dagger \
#       --recipe training/finetune_dagger.yaml --part actor
# A gentler learning rate than finetune_hour's LAMB 1.5e-3: the sim actor already reaches its
# keyframes; the real domain moves its points by about a centimetre (the calibration error) and
# recolours the scene, which a few hundred steps at lr 3e-4 learn. `--replay data/dagger540` (the
# sim corrections actor_dagger trained on) keeps the recoveries the few real demos would unlearn.
# Measured (2-core AMD EPYC VM; real domain, oracle instructions, 20 per task, served as dg_pose):
# from sim 21.8 min, 19/7/15/10 = 63.8% (sim only 18.8%); --scratch 9.6 min, 6/1/1/0 = 10.0%
# (docs/training.md, "The sim-to-real experiment").
name: finetune_dagger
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
balance_tasks: true
far_target_repeats: 3
far_target_m: 0.08
validation_fraction: 0.1
validate_every: 200
validation_samples: 48
torch_threads: 2
seed: 0
