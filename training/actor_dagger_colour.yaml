# actor_dagger with colour jitter (actor.augment.jitter_colours) on every training sample: the clean twin
# shows each object in one colour under one light, so a sim actor learns those colours; a real camera
# and room (the twin's real domain: hue +/-12 deg, saturation x0.7-0.95, brightness x0.75-1, a warm
# key light) show others. The ranges cover those shifts; the geometry and every other key are actor_dagger's.
# Same data as actor_dagger (data/dg800), then the colour-jittered stage two on data/cv1320:
#   python -m racer_real.train data/dg800 --out runs/dagger_colour \
#       --recipe training/actor_dagger_colour.yaml --part actor
#   cp -r runs/dagger_colour runs/dagger_colour_two
#   python -m racer_real.train data/cv1320 --out runs/dagger_colour_two \
#       --recipe training/actor_approach_yaw_colour.yaml --part actor
name: actor_dagger_colour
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
    colour_brightness: 0.25             # each sample's colours x U(0.75, 1.25): the room's light
    colour_saturation: 0.3              # saturation x U(0.7, 1.3): the camera's colour processing
    colour_hue_deg: 15.0                # hue turned by up to 15 degrees
    colour_channel_gain: 0.1            # R, G, B each x U(0.9, 1.1): a white-balance cast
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
