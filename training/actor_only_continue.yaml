# More training for an actor-only checkpoint (e.g. runs/actor_only of actor_only_tiny.yaml) on
# another store, through the fine-tuning path: the weights of --from-sim, a fresh optimizer and
# schedule. Two torch threads: meant for an otherwise idle 2-core machine.
#   python -m racer_real.finetune --from-sim runs/actor_only data/aug60 --out runs/actor_only_more \
#       --recipe training/actor_only_continue.yaml
name: actor_only_continue
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  train:
    steps: 4000
    optimizer: adamw
    lr: 0.0005
    warmup_steps: 100
    checkpoint_every: 500
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 500
validation_samples: 48
torch_threads: 2
seed: 0
