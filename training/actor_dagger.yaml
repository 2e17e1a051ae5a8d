# actor_demos_far_long on the 800 demos plus the recoveries from approach_yaw2's own misses
# (DAgger-style: `augment --mistakes-from`), each correction imitated three times per epoch.
# The oracle-instructed actor's retries reach their keyframe 6% of the time: a correction starts
# from where this actor misses (a few centimetres, 10-30 degrees off), which the expert demos never
# show and the augmentation's sampled mistakes (1-10 cm, 18-60 degrees) rarely do.
#   python -m racer_real.augment data/dg_src --out data/dagger --candidates 0 --keep 0 \
#       --mistakes-from runs/ay2_pose --workers 2        # dg_src: symlinks to 540 of demos800's demos
#   python -m racer_real.annotate data/dagger
#   cp -al data/demos800 data/dg800 && python -m racer_real.dataset merge data/dagger --into data/dg800
#   python -m racer_real.train data/dg800 --out runs/dagger --recipe training/actor_dagger.yaml --part actor
# Its second stage is approach_yaw2's (trained on crops around the demos' labels, independent of
# stage one): cp -r runs/dagger runs/dagger_two, then train data/cv1320 --out runs/dagger_two
# --recipe training/actor_approach_yaw.yaml --part actor (docs/training.md).
# Measured (2-core AMD EPYC VM): rollouts 25.3 min (556 recoveries), stage one 46.7 min, stage two
# 7.1 min; served as ay2_pose, oracle-instructed, 40 per task: 40/24/22/32 = 73.8% (docs/training.md).
name: actor_dagger
actor_config: actor_tiny.yaml
supervisor_config: ""
actor_overrides:
  local_rotation_features: true
  language_film: true
  rotation_crop_px: 16
  train:
    steps: 9500
    warmup_steps: 200
    checkpoint_every: 400
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert, intermediate, recovery]
expert_steps_once: true
recovery_repeats: 3
balance_tasks: true
far_target_repeats: 3
far_target_m: 0.08
validation_fraction: 0.1
validate_every: 1750
validation_samples: 48
torch_threads: 2
seed: 0
