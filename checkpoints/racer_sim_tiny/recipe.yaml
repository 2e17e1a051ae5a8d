name: racer_tiny
actor_config: /work/main/training/actor_tiny.yaml
supervisor_config: /work/main/training/supervisor_tiny.yaml
actor_overrides:
  train:
    steps: 1500
    checkpoint_every: 250
    seed: 0
supervisor_overrides:
  train:
    epochs: 1
    batch_size: 8
    torch_threads: 1
    seed: 0
scratch_overrides: {}
tasks:
- open_drawer
- pick_and_place_fruit
- push_buttons
- put_item_on_shelf
instruction_field: rich
transitions:
- expert
- intermediate
- recovery
actor_epochs: 0.0
validation_fraction: 0.1
validate_every: 250
validation_samples: 48
supervisor_validation_samples: 16
supervisor_image_px: 224
torch_threads: 1
seed: 0
