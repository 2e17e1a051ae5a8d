# supervisor_help_double with five times the scene layouts: its store (data/aug240help, 120 demo
# scenes) plus 480 expert-only demos of new scenes at two other record seeds, 5 epochs instead of 7
# so that the run takes about as many optimiser steps. supervisor_help_double scores as well with shuffled
# images as with its own (docs/training.md, "Does the supervisor look?"); the hypothesis tested here: its
# 108 training layouts are too few for a from-scratch vision tower to learn where things are.
#   python -m racer_real.record_demo --sim --task all --demos 60 --perturbations 0 --seed 21 --out data/scenes_s21
#   python -m racer_real.record_demo --sim --task all --demos 60 --perturbations 0 --seed 22 --out data/scenes_s22
#   python -m racer_real.annotate data/scenes_s21 && python -m racer_real.annotate data/scenes_s22
#   cp -a data/aug240help data/aug240scenes
#   python -m racer_real.dataset merge data/scenes_s21 --into data/aug240scenes
#   python -m racer_real.dataset merge data/scenes_s22 --into data/aug240scenes
#   python -m racer_real.train data/aug240scenes --out runs/sup_help_scenes \
#       --recipe training/supervisor_help_scenes.yaml --part supervisor
#   python -m racer_real.training.heldout runs/sup_help_scenes data/calib_mix --split all --images own|shuffled
# Measured (docs/training.md): 67 min on the 2-core VM; it still does not use the image (shuffled, the
# calibration store loses 0.3 points) and agrees 77.9% there against supervisor_help_double's 79.0%.
name: supervisor_help_scenes
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens: ~0.5 s per step of 8 on two threads
  train:
    epochs: 5
    batch_size: 8
    lr: 1.0e-3
    warmup_steps: 50
    checkpoint_every: 200
    torch_threads: 2
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
supervisor_help_repeats: 6
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
