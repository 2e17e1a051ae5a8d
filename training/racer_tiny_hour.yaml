# RACER at CPU size, each part in under an hour on one core of the 2-core VM: train the two parts
# at once into one folder (servable once both are done):
#   python -m racer_real.train data/aug60v2 --out runs/racer_hour --recipe training/racer_tiny_hour.yaml --part actor &
#   python -m racer_real.train data/aug60v2 --out runs/racer_hour --recipe training/racer_tiny_hour.yaml --part supervisor
# The actor alone: python -m racer_real.evaluate --checkpoint runs/racer_hour --instructions oracle.
name: racer_tiny_hour
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
actor_overrides:
  local_rotation_features: true   # RVT-2's rotation features at the gripper's pixels (actor/config.py)
  train:
    steps: 3200          # 1.06 s/step on one core next to the supervisor (measured): ~57 min
    warmup_steps: 200
    checkpoint_every: 400
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens instead of 196: ~2x faster steps on CPU
  train:
    epochs: 6            # 1.73 s/step at batch 8 (measured): ~56 min on 2576 samples
    batch_size: 8
    torch_threads: 1
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 1
seed: 0
