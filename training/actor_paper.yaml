# The actor at the paper's size (RVT's MVT), for GPUs: python -m torch.distributed.run
# --nproc-per-node 8 <your script calling racer_real.actor.train_actor>; DDP needs no code change.
# RACER swaps RVT's CLIP for T5-11B: set language_encoder: t5 and language_model_path to a local
# folder holding a T5 encoder checkpoint with its tokenizer (nothing is downloaded at run time).
name: paper
views: [top, front, back, left, right]   # RVT's 5 views
image_size_px: 220                       # RVT
patch_size_px: 11                        # RVT: 20 x 20 tokens per view
width: 512                               # RVT attn_dim
heads: 8                                 # RVT attn_heads
per_view_layers: 4                       # RVT: depth 8, first half within each view
joint_layers: 4
mlp_ratio: 4.0
dropout: 0.1                             # RVT attn_dropout
decoder_channels: 64                     # RVT im_channels / final_dim
point_radius_px: 1                       # 4 mm pixels are finer than the 5 mm voxels
rotation_bins: 72
rotation_bins_centred: true  # 0 and +-180 degrees at bin centres (decode.py)
heatmap_sigma_px: 1.5
language_encoder: minilm
language_model_path: ""
max_language_tokens: 77                  # RVT lang_len
max_points: 16384
voxel_m: 0.005
bounds_lower: [0.15, -0.45, -0.02]
bounds_upper: [0.85, 0.45, 0.68]
train:
  steps: 100000
  batch_size: 6                          # per GPU: 6 x 8 GPUs = RACER's batch 48
  optimizer: lamb                        # RACER
  lr: 0.0015                             # RACER
  weight_decay: 0.0001
  warmup_steps: 2000
  min_lr_ratio: 0.01
  grad_clip_norm: 1.0
  augment: true
  augment_xyz_fraction: 0.125
  augment_yaw_deg: 45.0
  checkpoint_every: 2000
  seed: 0
