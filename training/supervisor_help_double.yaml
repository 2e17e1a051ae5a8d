# supervisor_help_scratch with twice the regular recoveries: a second regular augmentation of the
# same 120 demos at another seed (other perturbations of the same keyframes, so the same demo
# families and held-out split) merged in; 7 epochs, and every catastrophic sample 6 times per epoch
# so that their share of an epoch stays where it was (about a tenth).
#   python -m racer_real.augment data/demos120 --out data/aug120s1 --candidates 3 --keep 1 --seed 1
#   python -m racer_real.annotate data/aug120s1
#   cp -a data/aug120help data/aug240help && python -m racer_real.dataset merge data/aug120s1 --into data/aug240help
#   python -m racer_real.train data/aug240help --out runs/sup_help_double \
#       --recipe training/supervisor_help_double.yaml --part supervisor
#   python -m racer_real.training.heldout runs/sup_help_double data/aug240help
# Measured (docs/training.md): 64.1 min on the 2-core VM; held out at the help bias the calibration store
# chose (4): 84.5% agreement, 94.4% assessment, help on 13 of 16 catastrophic steps, 2.5% false help.
name: supervisor_help_double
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
supervisor_help_repeats: 6
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
