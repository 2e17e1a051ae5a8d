# The control of finetune_rvt_dagger.yaml: the same store, steps and schedule, expert steps only.
#   python -m racer_real.finetune --from-sim runs/rvt_hour data/rvt_dagger --out runs/rvt_dagger_control --recipe training/finetune_rvt_dagger_control.yaml
name: finetune_rvt_dagger_control
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true
  language_film: true
  rotation_crop_px: 16
  train:
    steps: 2000
    lr: 0.0003
    warmup_steps: 50
    checkpoint_every: 400
instruction_field: none
transitions: [expert]
balance_tasks: true
validation_fraction: 0.1
validate_every: 1000
validation_samples: 48
torch_threads: 2
seed: 0
