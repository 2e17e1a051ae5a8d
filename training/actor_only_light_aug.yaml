# The actor alone at CPU size, in one run of under an hour on one core, with RVT's SE(3)
# augmentation narrowed: the twin's camera and table do not move between episodes, and the
# measured actors (actor_only_tiny + actor_only_continue) underfit (train loss = validation loss),
# so the +/-45 deg, +/-12.5% range spent capacity on poses the evaluation never shows.
#   python -m racer_real.train data/aug60 --out runs/actor_light --recipe training/actor_only_light_aug.yaml
# Evaluate it with `python -m racer_real.evaluate --instructions oracle` (docs/evaluation.md).
name: actor_only_light_aug
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  train:
    steps: 4600
    warmup_steps: 200
    checkpoint_every: 920
    augment_xyz_fraction: 0.04   # +/- 2.8 cm on the 0.7 m axes
    augment_yaw_deg: 10.0
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 920
validation_samples: 48
torch_threads: 1
seed: 0
