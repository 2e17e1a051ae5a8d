# RACER at CPU size with about an hour per part: the recipe of the measured actor (issue 5) and
# supervisor (issue 6). Train the two parts at once, one per core, into the same folder:
#   python -m racer_real.train data/aug60 --out runs/racer60 --recipe training/racer_tiny_long.yaml --part actor &
#   python -m racer_real.train data/aug60 --out runs/racer60 --recipe training/racer_tiny_long.yaml --part supervisor
# The folder is servable (backend.yaml) once both are done.
name: racer_tiny_long
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
actor_overrides:
  train:
    steps: 3600
    warmup_steps: 200
    checkpoint_every: 400
supervisor_overrides:
  tiny:
    image_size: 112   # 49 image tokens instead of 196: ~2x faster steps on CPU
  train:
    epochs: 4
    batch_size: 8
    torch_threads: 1
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 400
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 1
seed: 0
