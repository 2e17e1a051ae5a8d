# The README main job's fine-tune (python -m racer_real.quickstart): finetune_tiny with 8 actor
# epochs, because the quickstart records only 3 demos per task (+1 perturbation each), ~170
# keyframes: 8 epochs at batch 8 is ~170 steps, ~3 min on 2 cores.
name: finetune_quickstart
actor_config: actor_tiny.yaml
supervisor_config: supervisor_tiny.yaml
actor_overrides:
  train:
    batch_size: 8
    optimizer: lamb
    lr: 0.0015
    warmup_steps: 20
    checkpoint_every: 100
supervisor_overrides:
  lora:
    enabled: true
    r: 16
    alpha: 32
    merge_on_save: true
  train:
    epochs: 2
    batch_size: 8
    lr: 5.0e-4
    warmup_steps: 10
    torch_threads: 1
scratch_overrides:             # --scratch: nothing pretrained to put LoRA on, so the tiny supervisor trains in full
  supervisor:
    lora: {enabled: false}
    train: {lr: 1.0e-3}
actor_epochs: 8
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 100
validation_samples: 32
supervisor_validation_samples: 16
supervisor_image_px: 224
torch_threads: 1
seed: 0
