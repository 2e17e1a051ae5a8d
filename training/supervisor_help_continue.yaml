# Three more epochs for supervisor_help_scratch's supervisor at a third of its learning rate, the
# catastrophic samples still 4 times per epoch: from scratch in one run it agrees with 81.7% of the
# held-out instructions, short of 85%, and more epochs are what lifted supervisor_help. Same split.
#   python -m racer_real.finetune --from-sim runs/sup_help_scratch data/aug120help --out runs/sup_help_more \
#       --recipe training/supervisor_help_continue.yaml --part supervisor
# (finetune wants an actor/ beside the supervisor: link any, e.g. checkpoints/racer_sim_tiny/actor.)
# Measured worse (docs/training.md): 80.1% agreement, help on 7 of 16 held-out catastrophic steps.
name: supervisor_help_continue
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  lora: {enabled: false}
  train:
    epochs: 3
    batch_size: 8
    lr: 3.0e-4
    warmup_steps: 20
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
