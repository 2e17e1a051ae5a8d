# The ask-for-help supervisor in one run from random weights (the tiny config at 112 px, both
# cores): the regular augmentation of 120 demos merged with the ask-for-help augmentation of the
# same demos (augmentation/ask_for_help.yaml), every catastrophic sample 4 times per epoch from
# the start, where supervisor_help and supervisor_help_repeat taught it after the fact.
#   python -m racer_real.augment data/demos120 --out data/help120 --config augmentation/ask_for_help.yaml \
#       --candidates 5 --keep 1
#   python -m racer_real.augment data/demos120 --out data/aug120 --candidates 3 --keep 1
#   python -m racer_real.annotate data/help120 && python -m racer_real.annotate data/aug120
#   cp -a data/aug120 data/aug120help && python -m racer_real.dataset merge data/help120 --into data/aug120help
#   python -m racer_real.train data/aug120help --out runs/sup_help_scratch \
#       --recipe training/supervisor_help_scratch.yaml --part supervisor
#   python -m racer_real.training.heldout runs/sup_help_scratch data/aug120help
# Measured (docs/training.md): 42.4 min on the 2-core VM; held out 81.7% agreement, 93.4% assessment,
# help on 11 of 16 catastrophic steps, 1.8% false help.
name: supervisor_help_scratch
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens: ~0.5 s per step of 8 on two threads
  train:
    epochs: 6
    batch_size: 8
    lr: 1.0e-3
    warmup_steps: 50
    checkpoint_every: 200
    torch_threads: 2
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
supervisor_help_repeats: 4
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
