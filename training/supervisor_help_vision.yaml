# supervisor_help_double with a first stage for the vision tower (racer_real/supervisor/vision_pretrain.py):
# trained jointly from random weights the tiny supervisor ignored its image (docs/training.md, "Can it be
# made to look?"); here the tower first learns to name the next instruction's directions and gripper action
# from the mean of its patch features, the epoch that reads held-out families best is kept, and it trains on
# with the language model.
#   python -m racer_real.train data/aug240help --out runs/sup_vision \
#       --recipe training/supervisor_help_vision.yaml --part supervisor
#   python -m racer_real.training.heldout runs/sup_vision data/aug360help \
#       --recipe training/supervisor_help_two_seeds.yaml
# Measured (docs/training.md): 68.7 min on the 2-core VM; the stage kept epoch 9 (57.5% of held-out families'
# directions from the image alone); held out (1239) 79.1% agreement, 93.2% assessment, help on 18 of 31 at
# bias 0 (25 of 31 at the calibration-chosen 4), against sup_help_double's 84.5% / 94.7% / 25 of 31: it reads
# the image (57.3% with shuffled images) but the tower is a worse reader than the text. Off in every other recipe.
name: supervisor_help_vision
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens: ~0.5 s per step of 8 on two threads
  vision_pretrain:
    epochs: 16           # ~17 s each on 8184 images; the best on held-out families is kept
    batch_size: 32
    lr: 1.0e-3
    validation_fraction: 0.1
    freeze: false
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
