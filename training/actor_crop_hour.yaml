# actor_only_hour plus rotation from a window of each view around the target (`rotation_crop_px`)
# and every task's samples equally often (`balance_tasks`), in under an hour on the 2-core VM:
#   python -m racer_real.train data/aug120 --out runs/actor_crop --recipe training/actor_crop_hour.yaml
#   python -m racer_real.evaluate --checkpoint runs/actor_crop --instructions oracle --episodes 20
# The crop costs 5% per step (measured), so 7000 steps instead of 7400.
name: actor_crop_hour
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true   # RVT-2's rotation features at the gripper's pixels
  language_film: true             # the goal's object reaches the per-view layers (actor/config.py)
  rotation_crop_px: 16            # 22 cm around the target: a banana's or a shelf tier's outline
  train:
    steps: 7000
    warmup_steps: 200
    checkpoint_every: 400
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
balance_tasks: true
validation_fraction: 0.1
validate_every: 1750
validation_samples: 48
torch_threads: 2
seed: 0
