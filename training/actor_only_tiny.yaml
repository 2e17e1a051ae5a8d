# The actor alone at CPU size, conditioned on the annotated rich instructions as given (no
# supervisor): how good the actor is when its language is right. Evaluate it with
# `python -m racer_real.evaluate --instructions oracle`, which feeds it the template annotator's
# rich instruction for the scripted expert's next keyframe at every step.
#   python -m racer_real.train data/sim_aug --out runs/actor_only --recipe training/actor_only_tiny.yaml
name: actor_only_tiny
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  train:
    steps: 3600
    warmup_steps: 200
    checkpoint_every: 400
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 400
validation_samples: 48
torch_threads: 1
seed: 0
