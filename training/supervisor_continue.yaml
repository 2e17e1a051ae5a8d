# More epochs for a trained tiny supervisor (e.g. racer_tiny_hour's) on the same store, through the
# fine-tuning path: its weights in full (no LoRA), a fresh optimizer and a lower learning rate.
# The validation split is the pretraining's (same store, validation_fraction and seed), so the held-out
# episodes stay unseen. Two torch threads: meant for an otherwise idle 2-core machine.
#   python -m racer_real.finetune --from-sim runs/racer_hour data/aug60v2 --out runs/sup_more \
#       --recipe training/supervisor_continue.yaml --part supervisor
name: supervisor_continue
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  lora: {enabled: false}
  train:
    epochs: 4
    batch_size: 8
    lr: 3.0e-4
    warmup_steps: 20
    checkpoint_every: 200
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
