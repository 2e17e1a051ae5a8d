# supervisor_help_double with a first stage that teaches the vision tower one thing only: whether the
# scene is beyond recovery (racer_real/supervisor/vision_pretrain.py, targets [ruin]), the one answer
# the prompt's text cannot give; the tower then stays frozen, so the language model keeps reading the
# directions from the text (where the blind supervisor was best) and can read the wreck from the image.
#   bash tools/supervisor_help.sh --recipe supervisor_help_ruin   # the stores, this run and its scores
# or, with the stores built:
#   python -m racer_real.train data/aug240help --out runs/supervisor_help_ruin \
#       --recipe training/supervisor_help_ruin.yaml --part supervisor
#   python -m racer_real.training.heldout runs/supervisor_help_ruin data/aug240help [--images shuffled]
# Measured (docs/training.md): 61 min on the 2-core VM; the stage kept epoch 1 (13 of 20 held-out families'
# wrecks at 15% false alarms); held out (910) 82.6% agreement, 93.6% assessment, help on 10 of 16 at bias 0
# and 2 of 16 with shuffled images (help is read from the image, directions from the text); 12 of 16 at
# the calibration-chosen 4 (82.0%): below sup_help_double's 85.0% / 94.4% / 12 of 16.
name: supervisor_help_ruin
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
supervisor_overrides:
  tiny:
    image_size: 112      # 49 image tokens: ~0.5 s per step of 8 on two threads
  vision_pretrain:
    epochs: 8            # ~35 s each (half of every batch a wreck); the epoch that tells held-out
                         # families' wrecks apart best is kept
    batch_size: 32
    lr: 1.0e-3
    validation_fraction: 0.1
    targets: [ruin]
    freeze: true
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
