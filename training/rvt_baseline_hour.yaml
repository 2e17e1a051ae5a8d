# The RVT baseline at the size of RACER's hour actor (actor_crop_hour.yaml): the same model and
# steps, trained on expert steps only, with the task goal as its only language and no supervisor
# (the paper's RVT row). Expert demos are all it needs (no augment, no annotate):
#   python -m racer_real.record_demo --sim --task all --demos 30 --perturbations 0 --out data/demos120
#   python -m racer_real.train data/demos120 --out runs/rvt_hour --recipe training/rvt_baseline_hour.yaml
# Served like RACER's actor (backend.yaml: actor_augmentations 16 and actor_least_turn, as RACER's row).
name: rvt_baseline_hour
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true
  language_film: true
  rotation_crop_px: 16
  train:
    steps: 7000
    warmup_steps: 200
    checkpoint_every: 400
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: none
transitions: [expert]
balance_tasks: true
validation_fraction: 0.1
validate_every: 1750
validation_samples: 48
torch_threads: 2
seed: 0
