# The default supervisor: a tiny LlavaForConditionalGeneration trained from scratch on CPU.
# CLIP vision 128 x 2 layers, Llama text 256 x 4 layers, byte-level BPE on our instruction corpus.
architecture: tiny_llava
tiny:
  image_size: 224
  patch_size: 16
  vision_hidden: 128
  vision_layers: 2
  text_hidden: 256
  text_layers: 4
  vocab_size: 1024
train:
  variant: rich
  epochs: 20
  batch_size: 8
  lr: 1.0e-3
  warmup_steps: 50
  checkpoint_every: 200
  seed: 0
  max_new_tokens: 96
