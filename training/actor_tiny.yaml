# The actor at CPU size: trains on 2 cores. Same code and keys as actor_paper.yaml.
# Load with racer_real.actor.load_actor_config("training/actor_tiny.yaml").
name: tiny
views: [top, front, left]     # 3 virtual orthographic views (RVT-2 also uses 3)
image_size_px: 64             # 0.9 m cube / 64 px = 1.4 cm pixels and translation voxels
patch_size_px: 8              # 8 x 8 = 64 tokens per view
width: 128
heads: 4
per_view_layers: 2
joint_layers: 2
mlp_ratio: 4.0
dropout: 0.0
decoder_channels: 16
point_radius_px: 0            # 1 cm voxels already fill 1.4 cm pixels
rotation_bins: 72             # 5 degrees per bin, as RVT
rotation_bins_centred: true   # 0 and +-180 degrees at bin centres (decode.py)
heatmap_sigma_px: 1.5
language_encoder: minilm      # packaged all-MiniLM-L6-v2, frozen
language_model_path: ""
max_language_tokens: 77
max_points: 6000
voxel_m: 0.01
bounds_lower: [0.15, -0.45, -0.02]
bounds_upper: [0.85, 0.45, 0.68]
train:
  steps: 3000
  batch_size: 8
  optimizer: adamw
  lr: 0.001
  weight_decay: 0.0001
  warmup_steps: 100
  min_lr_ratio: 0.01
  grad_clip_norm: 1.0
  augment: true
  augment_xyz_fraction: 0.125   # RVT
  augment_yaw_deg: 45.0         # RVT
  checkpoint_every: 500
  seed: 0
