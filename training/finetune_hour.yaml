# Few-shot fine-tuning of a racer_tiny_hour checkpoint (finetune_tiny.yaml's recipe); --scratch
# trains the same actor architecture (RVT-2 rotation features) from random weights, so that the
# from-sim vs scratch comparison differs in the pretraining only.
#   python -m racer_real.finetune --from-sim runs/racer_hour data/real15 --out runs/ft_hour --recipe training/finetune_hour.yaml
#   python -m racer_real.finetune --scratch data/real15 --out runs/scratch_hour --recipe training/finetune_hour.yaml
name: finetune_hour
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
  actor:
    local_rotation_features: true
  supervisor:
    tiny: {image_size: 112}
    lora: {enabled: false}
    train: {lr: 1.0e-3}
actor_epochs: 4
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 100
validation_samples: 32
supervisor_validation_samples: 16
supervisor_image_px: 112
torch_threads: 1
seed: 0
