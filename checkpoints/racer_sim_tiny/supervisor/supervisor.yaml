architecture: tiny_llava
pretrained_dir: ''
tiny:
  image_size: 224
  patch_size: 16
  vision_hidden: 128
  vision_layers: 2
  vision_heads: 4
  text_hidden: 256
  text_layers: 4
  text_heads: 4
  text_intermediate: 688
  max_positions: 1024
  vocab_size: 1024
lora:
  enabled: false
  r: 128
  alpha: 256
  dropout: 0.05
  target_regex: .*language_model.*\.(q_proj|k_proj|v_proj|o_proj|gate_proj|up_proj|down_proj)
  train_projector: true
  merge_on_save: true
train:
  variant: rich
  epochs: 1
  max_steps: 0
  batch_size: 8
  lr: 0.001
  weight_decay: 0.0
  warmup_steps: 50
  grad_clip: 1.0
  checkpoint_every: 200
  keep_checkpoints: 2
  seed: 0
  max_new_tokens: 96
  torch_threads: 1
system_prompt: ''
torch_dtype: float32
