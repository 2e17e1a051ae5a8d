name: tiny
views:
- top
- front
- left
image_size_px: 64
patch_size_px: 8
width: 128
heads: 4
per_view_layers: 2
joint_layers: 2
mlp_ratio: 4.0
dropout: 0.0
decoder_channels: 16
point_radius_px: 0
rotation_bins: 72
heatmap_sigma_px: 1.5
language_encoder: minilm
language_model_path: ''
max_language_tokens: 77
max_points: 6000
voxel_m: 0.01
bounds_lower:
- 0.15
- -0.45
- -0.02
bounds_upper:
- 0.85
- 0.45
- 0.68
train:
  steps: 1500
  batch_size: 8
  optimizer: adamw
  lr: 0.001
  weight_decay: 0.0001
  warmup_steps: 100
  min_lr_ratio: 0.01
  grad_clip_norm: 1.0
  augment: true
  augment_xyz_fraction: 0.125
  augment_yaw_deg: 45.0
  checkpoint_every: 250
  seed: 0
