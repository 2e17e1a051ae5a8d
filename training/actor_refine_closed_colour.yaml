# actor_approach_yaw_colour's second stage refining the closed gripper's moves too
# (`refine_closed_moves`): the carries to the tray or shelf and the button presses, their position
# only, at stage two's 5 mm. In the closed-loop logs of the fine-tuned actor (runs/ft_s2lr, real
# domain) 22 of the 33 failures stall at such a move, 1-3 cm off, where stage one alone answers.
# Stage one's config is actor_dagger_colour's, so a copy of that checkpoint trains only stage two:
#   cp -r runs/dagger_colour_two runs/dgc_closed && rm -rf runs/dgc_closed/actor/stage_two
#   python -m racer_real.train data/cv1320 --out runs/dgc_closed --recipe training/actor_refine_closed_colour.yaml \
#       --part actor
name: actor_refine_closed_colour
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
  stage_two:
    name: tiny_approach_yaw
    views: [top, front, left]
    image_size_px: 48                     # 5 mm pixels over the 24 cm cube
    bounds_lower: [-0.12, -0.12, -0.12]   # relative to stage one's position
    bounds_upper: [0.12, 0.12, 0.12]
    voxel_m: 0.005
    max_points: 8000
    rotation_bins_centred: true
    local_rotation_features: true
    language_film: true
    rotation_crop_px: 32                  # 16 cm of every view around the target
    refine_open_approaches_m: 0.08        # = far_target_m: an open gripper's approaches only
    refine_max_tilt_deg: 30               # ... to a top-down grasp (not the drawer handle's side grasp)
    refine_closed_moves: true             # and a closed gripper's moves pointing down: carries, presses
    train:
      steps: 4000                         # about 4 times the crops of actor_approach_yaw_colour
      warmup_steps: 100
      checkpoint_every: 400
      augment_xyz_fraction: 0.1           # +/- 2.4 cm around the label: stands in for stage one's error
      augment_yaw_deg: 45.0
      colour_brightness: 0.25             # each sample's colours x U(0.75, 1.25): the room's light
      colour_saturation: 0.3              # saturation x U(0.7, 1.3): the camera's colour processing
      colour_hue_deg: 15.0                # hue turned by up to 15 degrees
      colour_channel_gain: 0.1            # R, G, B each x U(0.9, 1.1): a white-balance cast
tasks: [open_drawer, pick_and_place_fruit, push_buttons, put_item_on_shelf]
instruction_field: rich
transitions: [expert]
balance_tasks: true
far_target_repeats: 3
far_target_m: 0.08
validation_fraction: 0.1
validate_every: 1750
validation_samples: 48
torch_threads: 2
seed: 0
