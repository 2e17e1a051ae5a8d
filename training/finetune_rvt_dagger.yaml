# DAgger for the RVT baseline: fine-tune rvt_hour on its demos plus the recoveries from its own
# misses (`augment --mistakes-from`), against the same fine-tune on the expert steps alone
# (finetune_rvt_dagger_control.yaml: the same store, the same steps), so the two differ only in the
# recovery samples. Goal-only language, as the RVT baseline.
#   python -m racer_real.augment data/demos120 --out data/dagger120 --candidates 0 --keep 0 --mistakes-from runs/rvt_tta
#   (data/rvt_dagger = data/demos120 + data/dagger120, `dataset merge`)
#   python -m racer_real.finetune --from-sim runs/rvt_hour data/rvt_dagger --out runs/rvt_dagger --recipe training/finetune_rvt_dagger.yaml
name: finetune_rvt_dagger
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
transitions: [expert, intermediate, recovery]
balance_tasks: true
validation_fraction: 0.1
validate_every: 1000
validation_samples: 48
torch_threads: 2
seed: 0
