# The actor alone at CPU size in under an hour on the whole 2-core VM (two torch threads, nothing
# else running), conditioned on the annotated rich instructions as given (issue 5's protocol):
#   python -m racer_real.train data/aug60v2 --out runs/actor_film --recipe training/actor_only_hour.yaml
#   python -m racer_real.evaluate --checkpoint runs/actor_film --instructions oracle --episodes 20
# Against racer_tiny_hour's actor: language in the per-view layers (FiLM) and 2.3x the steps,
# which the second core buys when the supervisor is not trained next to it.
name: actor_only_hour
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true   # RVT-2's rotation features at the gripper's pixels
  language_film: true             # the goal's object reaches the per-view layers (actor/config.py)
  train:
    steps: 7400          # two threads: 0.6 s/step while the language cache fills, then 0.41 (measured): ~54 min
    warmup_steps: 200
    checkpoint_every: 400
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
validation_fraction: 0.1
validate_every: 1850
validation_samples: 48
torch_threads: 2
seed: 0
