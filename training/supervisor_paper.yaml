# The paper's supervisor: LLaVA-NeXT (llama3-llava-next-8b) fine-tuned with LoRA r 128, alpha 256,
# 2 epochs at lr 2e-5 (real-world fine-tune: 1e-5, batch 32). Needs a GPU and a local checkpoint:
# set pretrained_dir here or override it on the command line.
architecture: llava_next
pretrained_dir: ""
torch_dtype: bfloat16
system_prompt: >-
  You watch a robot arm through a camera and guide it through its task one step at a time. Say
  whether the arm carried out the previous instruction or failed, and how; then give the next
  instruction, a corrective one after a failure. If the scene can no longer be recovered, ask a
  human for help.
lora:
  enabled: true
  r: 128
  alpha: 256
  dropout: 0.05
train:
  variant: rich
  epochs: 2
  batch_size: 32
  lr: 2.0e-5
  warmup_steps: 30
  checkpoint_every: 500
  max_new_tokens: 128
