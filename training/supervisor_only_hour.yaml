# The supervisor alone from random weights on both cores of the 2-core VM (the actor trained
# elsewhere, e.g. with actor_crop_hour.yaml into its own folder):
#   python -m racer_real.train data/aug120 --out runs/sup120 --recipe training/supervisor_only_hour.yaml --part supervisor
# racer_tiny_hour's supervisor (112 px, batch 8), 4 epochs: data/aug120 has twice data/aug60v2's samples.
name: supervisor_only_hour
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens instead of 196: ~2x faster steps on CPU
  train:
    epochs: 4            # 0.86 s/step at batch 8 on two threads (measured with supervisor_continue)
    batch_size: 8
    torch_threads: 2
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
