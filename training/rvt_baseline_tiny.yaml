# The RVT baseline at CPU size: the same actor trained on expert steps only, with the task goal as
# its only language and no supervisor (the paper's RVT row). Same step budget as racer_tiny.yaml.
name: rvt_baseline_tiny
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  train:
    steps: 2400
    checkpoint_every: 300
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: none
transitions: [expert]
validation_fraction: 0.1
validate_every: 300
validation_samples: 48
torch_threads: 1
seed: 0
