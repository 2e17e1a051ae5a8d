# Few-shot fine-tuning at CPU size (python -m racer_real.finetune --from-sim DIR STORE --out DIR).
# The paper: actor 15 epochs lr 1.5e-3 batch 24 LAMB; supervisor LoRA 2 epochs lr 1e-5 batch 32.
# Scaled for 2 CPU cores: 4 epochs at batch 8 (60 demos x ~12 keyframes -> ~360 steps, ~8 min at
# 1.4 s/step) so the README's main job (record, fine-tune, serve, closed loop) fits in 30 min. The
# tiny supervisor's LoRA is r 16 / alpha 32 (its text width is 256, not 4096) at a rate its size needs.
# The model sizes come from the sim checkpoint; actor_config/supervisor_config size --scratch runs.
name: finetune_tiny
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
actor_epochs: 4
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 100
validation_samples: 32
supervisor_validation_samples: 16
supervisor_image_px: 224
torch_threads: 1
seed: 0
