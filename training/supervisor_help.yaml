# Teach a trained tiny supervisor to ask for help: sup120's (training/supervisor_only_hour.yaml)
# trained in full for 3 more epochs on data/aug120 merged with the ask-for-help episodes of the
# same demos (augmentation/ask_for_help.yaml: pushes through the scene, catastrophes stored), at a
# lower learning rate. Same episode families, validation_fraction and seed as the pretraining,
# so the held-out episodes stay unseen. Two torch threads: for an otherwise idle 2-core machine.
#   python -m racer_real.finetune --from-sim runs/racer_crop data/aug120help --out runs/sup_help \
#       --recipe training/supervisor_help.yaml --part supervisor
#   python -m racer_real.training.heldout runs/sup_help data/aug120help
name: supervisor_help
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
validation_fraction: 0.1
validate_every: 800
validation_samples: 48
supervisor_validation_samples: 160
supervisor_image_px: 112
torch_threads: 2
seed: 0
