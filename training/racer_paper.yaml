# RACER at the paper's size, for GPUs: RVT-size actor (actor_paper.yaml) and LLaVA-NeXT-8B with
# LoRA r 128, alpha 256, 2 epochs at lr 2e-5 (supervisor_paper.yaml). Point the supervisor at a
# local checkpoint (nothing is downloaded):
#   torchrun --nproc-per-node 8 -m racer_real.train data/sim_aug --out runs/racer_paper \
#     --recipe training/racer_paper.yaml
# after setting supervisor_overrides.pretrained_dir below (e.g. /models/llama3-llava-next-8b).
# The actor trains with DDP on every rank; the supervisor then trains on rank 0.
name: racer_paper
actor_config: actor_paper.yaml
supervisor_config: supervisor_paper.yaml
actor_overrides: {}
supervisor_overrides:
  pretrained_dir: ""          # required: a local LLaVA-NeXT folder written by save_pretrained
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.05
validate_every: 5000
validation_samples: 256
supervisor_validation_samples: 64
supervisor_image_px: 0        # keep the 848 x 480 frames: LLaVA-NeXT tiles them itself (anyres)
torch_threads: 0              # torch's default on a GPU box
seed: 0
