# supervisor_help_double with twice the catastrophic scenes: a second ask-for-help augmentation of
# the same 120 demos at another seed merged in (same demo families, so the same held-out split), and
# every catastrophic sample 3 times per epoch instead of 6, so that their share of an epoch stays
# where it was (about a tenth) and only the number of distinct scenes changes.
#   python -m racer_real.augment data/demos120 --out data/help120s1 --config augmentation/ask_for_help.yaml \
#       --candidates 5 --keep 1 --seed 1
#   python -m racer_real.annotate data/help120s1
#   cp -a data/aug240help data/aug360help && python -m racer_real.dataset merge data/help120s1 --into data/aug360help
#   python -m racer_real.train data/aug360help --out runs/sup_help_two_seeds \
#       --recipe training/supervisor_help_two_seeds.yaml --part supervisor
#   python -m racer_real.training.heldout runs/sup_help_two_seeds data/aug360help
# Measured (docs/training.md): 105 min on the 2-core VM; worse than supervisor_help_double on the same
# held-out samples at the chosen help bias 4 (79.7% against 83.6% agreement, help on 23 against 27 of 31).
name: supervisor_help_two_seeds
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens: ~0.5 s per step of 8 on two threads
  train:
    epochs: 7
    batch_size: 8
    lr: 1.0e-3
    warmup_steps: 50
    checkpoint_every: 200
    torch_threads: 2
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
supervisor_help_repeats: 3
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
