# actor_crop_hour's model and steps on many expert demos instead of few demos and their
# augmentation: does the actor's miss on unseen scenes shrink with the number of scenes?
# 800 demos (200 scenes per task) in two stores recorded side by side, then annotated and merged:
#   python -m racer_real.record_demo --sim --task all --demos 100 --perturbations 0 --seed 0 --out data/demos400_s0
#   python -m racer_real.record_demo --sim --task all --demos 100 --perturbations 0 --seed 1 --out data/demos400_s1
#   python -m racer_real.annotate data/demos400_s0; python -m racer_real.annotate data/demos400_s1
#   python -m racer_real.dataset merge data/demos400_s1 --into data/demos400_s0; mv data/demos400_s0 data/demos800
#   python -m racer_real.train data/demos800 --out runs/actor_demos800 --recipe training/actor_demos_hour.yaml
name: actor_demos_hour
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
instruction_field: rich
transitions: [expert]
balance_tasks: true
validation_fraction: 0.1
validate_every: 1750
validation_samples: 48
torch_threads: 2
seed: 0
