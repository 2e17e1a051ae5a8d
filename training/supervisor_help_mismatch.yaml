# supervisor_help_vision with modality dropout: half the training samples are shown another sample's
# image of the same task (train.image_mismatch_fraction). supervisor_help_vision read its image and lost by
# trusting it where the text was surer (expert and first steps); its tower names only 57.5% of held-out
# families' directions, so on new scenes its image is right about half the time, and here training sees it
# right about half the time too.
#   python -m racer_real.train data/aug240help --out runs/sup_mismatch \
#       --recipe training/supervisor_help_mismatch.yaml --part supervisor
#   python -m racer_real.training.heldout runs/sup_mismatch data/aug240help
# Measured (docs/training.md): 76.2 min on the 2-core VM; it stopped looking (the same scores with shuffled
# images) and scored below supervisor_help_double on the held-out 910: 81.4% agreement, 94.0% assessment, help
# on 11 of 16 at the calibration-chosen bias 4 (84.5% / 94.4% / 13 of 16). Off in every other recipe.
name: supervisor_help_mismatch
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
    image_mismatch_fraction: 0.5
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
