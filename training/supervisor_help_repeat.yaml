# One more epoch for supervisor_help's supervisor with every catastrophic sample 8 times per epoch
# (139 of 8312 training samples otherwise), at half its learning rate: supervisor_help learned to
# ask for help on some catastrophic scenes only. Same split as the pretraining.
#   python -m racer_real.finetune --from-sim runs/racer_help data/aug120help --out runs/sup_help8 \
#       --recipe training/supervisor_help_repeat.yaml --part supervisor
name: supervisor_help_repeat
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  lora: {enabled: false}
  train:
    epochs: 1
    batch_size: 8
    lr: 1.5e-4
    warmup_steps: 20
    checkpoint_every: 200
    torch_threads: 2
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
supervisor_help_repeats: 8
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
