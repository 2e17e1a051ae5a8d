# Few-shot fine-tuning at the paper's size (RACER's real-world recipe): the actor in full, 15
# epochs, lr 1.5e-3, batch 24, LAMB; the supervisor with LoRA r 128 / alpha 256, 2 epochs, lr 1e-5,
# batch 32. Sizes come from the sim checkpoint (racer_paper.yaml).
#   python -m racer_real.finetune --from-sim runs/racer_paper data/real --out runs/racer_real \
#     --recipe training/finetune_paper.yaml
# --scratch fine-tunes the base LLaVA-NeXT (set supervisor_overrides.pretrained_dir) and a random actor.
name: finetune_paper
actor_config: actor_paper.yaml
supervisor_config: supervisor_paper.yaml
actor_overrides:
  train:
    batch_size: 24
    optimizer: lamb
    lr: 0.0015
    warmup_steps: 100
    checkpoint_every: 500
supervisor_overrides:
  lora: {enabled: true, r: 128, alpha: 256}
  train:
    epochs: 2
    batch_size: 32
    lr: 1.0e-5
scratch_overrides:
  supervisor:
    pretrained_dir: ""         # required for --scratch: the base LLaVA-NeXT folder
actor_epochs: 15
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 200
validation_samples: 64
supervisor_validation_samples: 32
supervisor_image_px: 0
torch_threads: 0
seed: 0
